/* semihost.c - ARM semihosting (r0 = operation, r1 = argument block, bkpt 0xab). */
#include <stdint.h>
#include <string.h>

#include "semihost.h"

#define QP_SYS_OPEN 0x01
#define QP_SYS_CLOSE 0x02
#define QP_SYS_WRITE0 0x04
#define QP_SYS_WRITE 0x05
#define QP_SYS_READ 0x06
#define QP_SYS_TIME 0x11
#define QP_SYS_GET_CMDLINE 0x15
#define QP_SYS_EXIT 0x18
#define QP_ADP_APPLICATION_EXIT 0x20026
#define QP_ADP_RUNTIME_ERROR 0x20023

static int qp_semihost_call(int op, void *args)
{
    register int r0 __asm("r0") = op;
    register void *r1 __asm("r1") = args;
    __asm volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

int qp_semihost_open(const char *path, int mode)
{
    uintptr_t args[3];
    args[0] = (uintptr_t)path;
    args[1] = (uintptr_t)mode;
    args[2] = (uintptr_t)strlen(path);
    return qp_semihost_call(QP_SYS_OPEN, args);
}

size_t qp_semihost_read(int handle, void *buf, size_t len)
{
    uintptr_t args[3];
    args[0] = (uintptr_t)handle;
    args[1] = (uintptr_t)buf;
    args[2] = (uintptr_t)len;
    return len - (size_t)qp_semihost_call(QP_SYS_READ, args); /* returns bytes NOT read */
}

size_t qp_semihost_write(int handle, const void *buf, size_t len)
{
    uintptr_t args[3];
    args[0] = (uintptr_t)handle;
    args[1] = (uintptr_t)buf;
    args[2] = (uintptr_t)len;
    return len - (size_t)qp_semihost_call(QP_SYS_WRITE, args);
}

void qp_semihost_close(int handle)
{
    uintptr_t arg = (uintptr_t)handle;
    (void)qp_semihost_call(QP_SYS_CLOSE, &arg);
}

void qp_semihost_write0(const char *text)
{
    (void)qp_semihost_call(QP_SYS_WRITE0, (void *)(uintptr_t)text);
}

unsigned long qp_semihost_time(void)
{
    return (unsigned long)qp_semihost_call(QP_SYS_TIME, NULL);
}

int qp_semihost_cmdline(char *buf, size_t len)
{
    uintptr_t args[2];
    args[0] = (uintptr_t)buf;
    args[1] = (uintptr_t)len;
    return qp_semihost_call(QP_SYS_GET_CMDLINE, args) == 0 ? 0 : -1;
}

void qp_semihost_exit(int status)
{
    (void)qp_semihost_call(QP_SYS_EXIT,
                           (void *)(uintptr_t)(status == 0 ? QP_ADP_APPLICATION_EXIT
                                                           : QP_ADP_RUNTIME_ERROR));
    for (;;) {
    }
}
