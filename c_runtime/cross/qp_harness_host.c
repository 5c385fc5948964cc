/* qp_harness_host.c - bit-exactness harness for hosted targets (native, qemu-user):
 * qp_harness INPUTS OUTPUTS. */
#include <stdio.h>

#include "qp_harness_core.h"

int main(int argc, char **argv)
{
    static float obs[QP_CHUNK_ROWS * QP_OBS_DIM];
    static unsigned char out[QP_CHUNK_ROWS * QP_RECORD_BYTES];
    FILE *in, *res;
    size_t rows;
    int ok = 1;
    if (argc != 3) {
        fprintf(stderr, "usage: %s INPUTS OUTPUTS\n", argv[0]);
        return 2;
    }
    in = fopen(argv[1], "rb");
    res = fopen(argv[2], "wb");
    if (in == NULL || res == NULL) {
        fprintf(stderr, "%s: cannot open the input or output file\n", argv[0]);
        return 2;
    }
    while ((rows = fread(obs, QP_ROW_BYTES, QP_CHUNK_ROWS, in)) > 0) {
        qp_run_rows(obs, rows, out);
        ok &= fwrite(out, QP_RECORD_BYTES, rows, res) == rows;
    }
    ok &= fclose(res) == 0;
    fclose(in);
    return ok ? 0 : 1;
}
