/* test_qp_qratio.c - the Beta mean's output boundary: the 16-bit quotient rounded half up,
 * its gain and exponent, int8 and int16 inputs. */
#include "qp_qkernels.h"
#include "qp_test.h"

int main(void)
{
    /* a = 2^7 (qa + 1), b likewise, gain 100: y = round(2^16 a / (a + b)) 100 / 2^17 */
    const qp_qratio r = {128, 128, 128, 128, 100, 17};
    float y[3];
    qp_qratio_s8((const int8_t[3]){0, 1, 2}, (const int8_t[3]){0, 0, 0}, &r, y, 3);
    /* 1/2, 2/3 (43690.67 rounds up to 43691 / 2^16), 3/4 of 100, halved */
    QP_CHECK(y[0] == 25.0f && y[1] == 43691.0f * 100.0f / 131072.0f && y[2] == 37.5f);
    qp_qratio_s16((const int16_t[1]){1}, (const int16_t[1]){2}, &r, y, 1);
    QP_CHECK(y[0] == 26214.0f * 100.0f / 131072.0f); /* 2/5: 26214.4 rounds down */
    QP_TEST_END("test_qp_qratio");
}
