/* test_qp_tanh.c - accuracy (<= 2 ULP), odd symmetry, signed zero, saturation, in place. */
#include "qp_kernels.h"
#include "qp_test.h"

int main(void)
{
    float x[4] = {0.0f, -0.0f, 20.0f, -20.0f}, y[4];
    float v[64], w[64];
    int i;
    QP_CHECK(qp_test_sweep(qp_tanh, tanh, -12.0, 12.0) <= 2.0);
    QP_CHECK(qp_test_sweep(qp_tanh, tanh, -0.7, 0.7) <= 2.0);
    qp_tanh(x, y, 4);
    QP_CHECK(qp_test_bits(y[0]) == 0u && qp_test_bits(y[1]) == 0x80000000u);
    QP_CHECK(y[2] == 1.0f && y[3] == -1.0f);
    for (i = 0; i < 64; ++i) {
        v[i] = (float)(i - 32) * 0.1f;
        w[i] = -v[i];
    }
    qp_tanh(w, w, 64);
    qp_tanh(v, v, 64);
    for (i = 0; i < 64; ++i) {
        QP_CHECK(qp_test_bits(v[i]) == (qp_test_bits(w[i]) ^ 0x80000000u));
    }
    QP_TEST_END("test_qp_tanh");
}
