/* test_qp_quantize.c - the integer input boundary: ties away from zero, values just below a
 * tie, saturation, infinities, -0, subnormals, an offset. */
#include "qp_qkernels.h"
#include "qp_test.h"

int main(void)
{
    /* mult 2^31 with shift frac + 31: q = round_half_away(x) */
    const qp_qin id = {0, 0x80000000u}, off = {3 << 5, 0x80000000u};
    const float x[12] = {2.5f, -2.5f, 0x1.ffcp-2f, -0x1.ffcp-2f, 200.0f, -200.0f,
                         INFINITY, -INFINITY, -0.0f, 0x1p-149f, 1e30f, 0.5f};
    const int8_t frac20[12] = {20, 20, 20, 20, 20, 20, 20, 20, 20, 20, 20, 20};
    const int8_t frac10[2] = {10, 10}, frac5[2] = {5, 5};
    qp_qin p[12];
    int8_t q[12];
    int16_t q16[2];
    const float big[2] = {40000.0f, 32766.5f};
    int i;
    for (i = 0; i < 12; ++i) {
        p[i] = id;
    }
    qp_quantize_s8(x, p, frac20, 51, q, 12);
    QP_CHECK(q[0] == 3 && q[1] == -3 && q[2] == 0 && q[3] == 0);
    QP_CHECK(q[4] == 127 && q[5] == -127 && q[6] == 127 && q[7] == -127);
    QP_CHECK(q[8] == 0 && q[9] == 0 && q[10] == 127 && q[11] == 1);
    qp_quantize_s16(big, p, frac10, 41, q16, 2);
    QP_CHECK(q16[0] == 32767 && q16[1] == 32767);
    p[0] = off; /* x - 3, 5 fraction bits */
    p[1] = off;
    qp_quantize_s8((const float[2]){5.5f, 0.5f}, p, frac5, 36, q, 2);
    QP_CHECK(q[0] == 3 && q[1] == -3); /* 2.5 and -2.5: ties, away from zero */
    qp_quantize_s8((const float[2]){1.0f, 0x1.4p1f}, p, frac5, 36, q, 2);
    QP_CHECK(q[0] == -2 && q[1] == -1); /* -2 exactly; -0.5: a tie, away from zero */
    QP_TEST_END("test_qp_quantize");
}
