/* test_qp_qdense_s16s8.c - int16 inputs, int8 outputs: one neuron by hand (both the paired
 * first 16 inputs and the rest), saturation to the int8 range, and the worst-case sum of the
 * bound (|w| = 127, |x| = QP_Q16_MAX, 516 inputs) without overflow. */
#include "qp_qkernels.h"
#include "qp_test.h"

#define QP_WIDE 516

int main(void)
{
    int16_t x[19];
    int8_t w[19];
    const int32_t bias = 7, half = INT32_C(1) << 30;      /* mult / 2^31 = 1/2 */
    int8_t y;
    static int16_t xw[QP_WIDE];
    static int8_t ww[QP_WIDE];
    int32_t acc = 7;
    size_t k;
    for (k = 0; k < 19; ++k) {
        x[k] = (int16_t)(k % 2 ? -300 - (int)k : 200 + (int)k);
        w[k] = (int8_t)((int)k - 9);
        acc += (int32_t)w[k] * x[k];
    }
    qp_qdense_s16_s8(x, 19, w, &bias, &half, 31, 1, &y);
    /* acc = 7 + sum (k - 9) x[k]; / 2, rounded half away, saturated to 127 */
    QP_CHECK(acc > 254 ? y == 127 : acc < -254 ? y == -127 : 2 * y - acc <= 1);
    for (k = 0; k < QP_WIDE; ++k) {
        xw[k] = -QP_Q16_MAX;
        ww[k] = 127;
    }
    /* acc = 7 - 516 * 127 * 32767 = -2147281877, inside int32, saturates to -127 */
    qp_qdense_s16_s8(xw, QP_WIDE, ww, &bias, &half, 31, 1, &y);
    QP_CHECK(y == -QP_Q8_MAX);
    xw[0] = 3;
    ww[0] = 1;
    qp_qdense_s16_s8(xw, 1, ww, &bias, &half, 31, 1, &y);
    QP_CHECK(y == 5);                                      /* (7 + 3) / 2 */
    QP_TEST_END("test_qp_qdense_s16s8");
}
