/* start.c - entry point and system calls of the RV32 harness under qemu-riscv32: the
 * loader maps .data at its run address, zeroes .bss and sets sp, so _start only calls main
 * and exits with its status. picolibc supplies headers and memcpy, nothing else. */
#include <stdint.h>

#include "linux_rv32.h"

#define QP_SYS_OPENAT 56
#define QP_SYS_READ 63
#define QP_SYS_WRITE 64
#define QP_SYS_EXIT 93

int main(void);
void _start(void) __attribute__((noreturn, used));

static long qp_syscall(long nr, long a0, long a1, long a2, long a3)
{
    register long r0 __asm("a0") = a0;
    register long r1 __asm("a1") = a1;
    register long r2 __asm("a2") = a2;
    register long r3 __asm("a3") = a3;
    register long r7 __asm("a7") = nr;
    __asm volatile("ecall" : "+r"(r0) : "r"(r1), "r"(r2), "r"(r3), "r"(r7) : "memory");
    return r0;
}

long qp_sys_openat(const char *path, int flags, int mode)
{
    return qp_syscall(QP_SYS_OPENAT, QP_AT_FDCWD, (long)(uintptr_t)path, flags, mode);
}

long qp_sys_read(long fd, void *buf, size_t len)
{
    return qp_syscall(QP_SYS_READ, fd, (long)(uintptr_t)buf, (long)len, 0);
}

long qp_sys_write(long fd, const void *buf, size_t len)
{
    return qp_syscall(QP_SYS_WRITE, fd, (long)(uintptr_t)buf, (long)len, 0);
}

void qp_sys_exit(int status)
{
    (void)qp_syscall(QP_SYS_EXIT, status, 0, 0, 0);
    for (;;) {
    }
}

void _start(void)
{
    qp_sys_exit(main());
}
