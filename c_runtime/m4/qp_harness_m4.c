/* qp_harness_m4.c - the bit-exactness harness on the emulated Cortex-M4F board: reads
 * QP_INPUT_PATH and writes QP_OUTPUT_PATH on the host through semihosting. */
#include "qp_harness_core.h"
#include "semihost.h"

#ifndef QP_INPUT_PATH
#error "define QP_INPUT_PATH and QP_OUTPUT_PATH (host file names)"
#endif

int main(void)
{
    static float obs[QP_CHUNK_ROWS * QP_OBS_DIM];
    static unsigned char out[QP_CHUNK_ROWS * QP_RECORD_BYTES];
    const int in = qp_semihost_open(QP_INPUT_PATH, QP_SH_MODE_READ_BINARY);
    const int res = qp_semihost_open(QP_OUTPUT_PATH, QP_SH_MODE_WRITE_BINARY);
    size_t bytes;
    int ok = 1;
    if (in < 0 || res < 0) {
        return 2;
    }
    while ((bytes = qp_semihost_read(in, obs, sizeof obs)) > 0) {
        const size_t rows = bytes / QP_ROW_BYTES;
        qp_run_rows(obs, rows, out);
        ok &= qp_semihost_write(res, out, rows * QP_RECORD_BYTES) == rows * QP_RECORD_BYTES;
    }
    qp_semihost_close(in);
    qp_semihost_close(res);
    return ok ? 0 : 1;
}
