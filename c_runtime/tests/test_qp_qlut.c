/* test_qp_qlut.c - int8 lookup at both ends and in place; int16 interpolation exact at the
 * nodes, halfway ties rounded away from zero on rising and falling segments, x = 32767. */
#include "qp_qkernels.h"
#include "qp_test.h"

int main(void)
{
    static int8_t t8[QP_QLUT8_SIZE];
    static int16_t t16[QP_QLUT16_SIZE];
    int8_t x8[3] = {-128, 0, 127};
    int16_t x16[6] = {-32768, -32768 + 64, -32768 + 128 + 64, 0, 32767, 1};
    size_t i;
    for (i = 0; i < QP_QLUT8_SIZE; ++i) {
        t8[i] = (int8_t)((int)i / 2 - 64);
    }
    qp_qlut_s8(x8, x8, 3, t8);
    QP_CHECK(x8[0] == -64 && x8[1] == 0 && x8[2] == 63);
    for (i = 0; i < QP_QLUT16_SIZE; ++i) {
        t16[i] = (int16_t)(i % 2 == 0 ? 0 : 1); /* rises by 1, falls by 1 */
    }
    t16[QP_QLUT16_SIZE - 1] = 1000;
    qp_qlut_s16(x16, x16, 6, t16);
    QP_CHECK(x16[0] == 0);   /* node 0 */
    QP_CHECK(x16[1] == 1);   /* 0.5 rising -> 1 */
    QP_CHECK(x16[2] == 0);   /* 1 - 0.5 falling: the step -0.5 rounds to -1 */
    QP_CHECK(x16[3] == 0);   /* node 256 */
    QP_CHECK(x16[4] == 1 + (int16_t)((999 * 127 + 64) / 128)); /* last segment */
    QP_CHECK(x16[5] == 0);   /* 1/128 of a unit rounds to 0 */
    QP_TEST_END("test_qp_qlut");
}
