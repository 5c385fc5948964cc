/* test_qp_qaffine.c - the affine output boundary: float bits built exactly below 2^24,
 * rounded half away from zero above (the tie both ways), the sign, int16 inputs. */
#include "qp_qkernels.h"
#include "qp_test.h"

int main(void)
{
    const int8_t q[4] = {-3, 0, 1, 127};
    const int16_t q16[2] = {-32767, 32767};
    /* v = q * 3 + 1, exp 2: y = v / 4 */
    const qp_qaffine a = {3, 1, 2}, tie = {(1 << 24) + 1, 0, 0}, tie3 = {(1 << 24) + 3, 0, 0};
    const qp_qaffine neg = {-((1 << 24) + 1), 0, 0};
    float y[4];
    qp_qaffine_s8(q, &a, y, 4);
    QP_CHECK(y[0] == -2.0f && y[1] == 0.25f && y[2] == 1.0f && y[3] == 382.0f / 4.0f);
    qp_qaffine_s8(q + 2, &tie, y, 1);  /* 2^24 + 1: a tie, away from zero: 2^24 + 2 */
    QP_CHECK(y[0] == 16777218.0f);
    qp_qaffine_s8(q + 2, &tie3, y, 1); /* 2^24 + 3: a tie, away: 2^24 + 4 */
    QP_CHECK(y[0] == 16777220.0f);
    qp_qaffine_s8(q + 2, &neg, y, 1);
    QP_CHECK(y[0] == -16777218.0f);
    qp_qaffine_s16(q16, &a, y, 2);
    QP_CHECK(y[0] == -98300.0f / 4.0f && y[1] == 98302.0f / 4.0f);
    QP_TEST_END("test_qp_qaffine");
}
