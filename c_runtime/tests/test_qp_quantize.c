/* test_qp_quantize.c - the input boundary: ties away from zero, the value just below a tie,
 * saturation, infinities and NaN, -0; the output boundary: exact products. */
#include "qp_qkernels.h"
#include "qp_test.h"

int main(void)
{
    const float x[10] = {2.5f, -2.5f, 0x1.fffffep-2f, -0x1.fffffep-2f, 200.0f, -200.0f,
                         INFINITY, -INFINITY, NAN, -0.0f};
    const float one[10] = {1, 1, 1, 1, 1, 1, 1, 1, 1, 1};
    int8_t q[10];
    int16_t q16[2];
    float y[2];
    const float big[2] = {40000.0f, 32766.5f};
    qp_quantize_s8(x, one, q, 10);
    QP_CHECK(q[0] == 3 && q[1] == -3 && q[2] == 0 && q[3] == 0);
    QP_CHECK(q[4] == 127 && q[5] == -127 && q[6] == 127 && q[7] == -127);
    QP_CHECK(q[8] == -127 && q[9] == 0);
    qp_quantize_s16(big, one, q16, 2);
    QP_CHECK(q16[0] == 32767 && q16[1] == 32767);
    qp_dequantize_s16(q16, 0.5f, y, 2);
    QP_CHECK(y[0] == 16383.5f && y[1] == 16383.5f);
    qp_dequantize_s8(q, 0x1p-7f, y, 2);
    QP_CHECK(y[0] == 3.0f / 128.0f && y[1] == -3.0f / 128.0f);
    QP_TEST_END("test_qp_quantize");
}
