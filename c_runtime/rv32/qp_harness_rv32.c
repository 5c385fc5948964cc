/* qp_harness_rv32.c - the bit-exactness harness on RV32IMC under qemu-riscv32: reads
 * QP_INPUT_PATH, writes QP_OUTPUT_PATH (host files, through Linux system calls). */
#include "linux_rv32.h"
#include "qp_harness_core.h"

#ifndef QP_INPUT_PATH
#error "define QP_INPUT_PATH and QP_OUTPUT_PATH (host file names)"
#endif

static size_t qp_read_full(long fd, unsigned char *buf, size_t len)
{
    size_t got = 0;
    while (got < len) {
        const long n = qp_sys_read(fd, buf + got, len - got);
        if (n <= 0) {
            break;
        }
        got += (size_t)n;
    }
    return got;
}

int main(void)
{
    static float obs[QP_CHUNK_ROWS * QP_OBS_DIM];
    static unsigned char out[QP_CHUNK_ROWS * QP_RECORD_BYTES];
    const long in = qp_sys_openat(QP_INPUT_PATH, QP_O_RDONLY, 0);
    const long res = qp_sys_openat(QP_OUTPUT_PATH, QP_O_WRONLY_CREAT_TRUNC, 0644);
    size_t bytes;
    int ok = 1;
    if (in < 0 || res < 0) {
        return 2;
    }
    while ((bytes = qp_read_full(in, (unsigned char *)obs, sizeof obs)) > 0) {
        const size_t rows = bytes / QP_ROW_BYTES;
        qp_run_rows(obs, rows, out);
        ok &= qp_sys_write(res, out, rows * QP_RECORD_BYTES) == (long)(rows * QP_RECORD_BYTES);
    }
    return ok ? 0 : 1;
}
