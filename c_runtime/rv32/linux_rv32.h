/* linux_rv32.h - the few Linux system calls the RV32 harness needs, for qemu-riscv32 (user
 * mode): picolibc has no Linux back end, so the harness makes them itself (ecall). */
#ifndef QP_LINUX_RV32_H
#define QP_LINUX_RV32_H

#include <stddef.h>

#define QP_AT_FDCWD (-100)
#define QP_O_RDONLY 0
#define QP_O_WRONLY_CREAT_TRUNC 01101

long qp_sys_openat(const char *path, int flags, int mode);
long qp_sys_read(long fd, void *buf, size_t len);
long qp_sys_write(long fd, const void *buf, size_t len);
void qp_sys_exit(int status) __attribute__((noreturn));

#endif /* QP_LINUX_RV32_H */
