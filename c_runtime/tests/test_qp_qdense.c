/* test_qp_qdense.c - one neuron by hand (bias, sum, Q31 scale, rounding), the worst-case
 * sum of the bound (|w| = 127, |x| = QMAX, 516 int16 inputs) without overflow, and int8. */
#include "qp_qkernels.h"
#include "qp_test.h"

#define QP_WIDE 516

int main(void)
{
    const int8_t x8[3] = {10, -20, 127};
    const int8_t w[6] = {1, 2, 3, -1, -2, -3};
    const int32_t bias[2] = {5, -5};
    const int32_t mult[2] = {INT32_C(1) << 30, INT32_C(1) << 28}; /* 1/2 and 1/8 */
    int8_t y8[2];
    static int16_t x16[QP_WIDE];
    static int8_t w16[QP_WIDE];
    const int32_t b16 = -1000, m16 = INT32_C(1) << 30;
    int16_t y16;
    size_t k;
    qp_qdense_s8(x8, 3, w, bias, mult, 31, 2, y8);
    /* 5 + 10 - 40 + 381 = 356 -> 178; -5 - 356 = -361 -> /8 = -45.125 -> -45 */
    QP_CHECK(y8[0] == 127 && y8[1] == -45);
    for (k = 0; k < QP_WIDE; ++k) {
        x16[k] = -QP_Q16_MAX;
        w16[k] = 127;
    }
    /* acc = -1000 - 516 * 127 * 32767 = -2147282884, inside int32 */
    qp_qdense_s16(x16, QP_WIDE, w16, &b16, &m16, 31, 1, &y16);
    QP_CHECK(y16 == -QP_Q16_MAX);
    QP_TEST_END("test_qp_qdense");
}
