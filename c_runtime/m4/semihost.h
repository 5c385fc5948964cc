/* semihost.h - the few ARM semihosting calls the Cortex-M4 harness needs (bkpt 0xab). */
#ifndef QP_SEMIHOST_H
#define QP_SEMIHOST_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define QP_SH_MODE_READ_BINARY 1
#define QP_SH_MODE_WRITE_BINARY 5

/* A host file handle, or -1. */
int qp_semihost_open(const char *path, int mode);
/* Bytes transferred. */
size_t qp_semihost_read(int handle, void *buf, size_t len);
size_t qp_semihost_write(int handle, const void *buf, size_t len);
void qp_semihost_close(int handle);
/* Writes a NUL-terminated text on the host's debug console (qemu: its stderr). */
void qp_semihost_write0(const char *text);
/* Seconds since 1970 on the host's clock. */
unsigned long qp_semihost_time(void);
/* The program's command line (qemu: -semihosting-config arg=...) into buf, NUL-terminated.
 * Returns 0, or -1 when it does not fit or there is none. */
int qp_semihost_cmdline(char *buf, size_t len);
/* Ends the emulation: status 0 is success, anything else a failure. */
void qp_semihost_exit(int status) __attribute__((noreturn));

#ifdef __cplusplus
}
#endif

#endif /* QP_SEMIHOST_H */
