/* test_qp_layer_norm.c - <= 2 ULP against a double computation on rows with a large
 * common offset (the mean cancels), a constant row (0 + beta), in place. */
#include "qp_kernels.h"
#include "qp_test.h"

#define N 24
#define ROWS 2000

int main(void)
{
    static float x[ROWS * N], y[ROWS * N];
    float gamma[N], beta[N];
    double worst = 0.0;
    unsigned s = 12345u;
    int r, i;
    for (i = 0; i < N; ++i) {
        gamma[i] = 0.5f + (float)i / N;
        beta[i] = (float)(i % 5) - 2.0f;
    }
    for (r = 0; r < ROWS; ++r) {
        const float offset = (float)(r % 200) * 10.0f, scale = 1.0f + (float)(r % 7);
        for (i = 0; i < N; ++i) {
            s = s * 1103515245u + 12345u;
            x[r * N + i] = offset + scale * ((float)(s >> 8) / 16777216.0f - 0.5f);
        }
    }
    qp_layer_norm(x, y, ROWS, N, gamma, beta, 1e-5f);
    for (r = 0; r < ROWS; ++r) {
        double m = 0.0, v = 0.0;
        for (i = 0; i < N; ++i) m += x[r * N + i];
        m /= N;
        for (i = 0; i < N; ++i) v += (x[r * N + i] - m) * (x[r * N + i] - m);
        v = v / N + (double)1e-5f;
        for (i = 0; i < N; ++i) {
            const double t = (x[r * N + i] - m) / sqrt(v) * gamma[i] + beta[i];
            const double e = qp_test_ulp(y[r * N + i], t);
            worst = e > worst ? e : worst;
        }
    }
    QP_CHECK(worst <= 2.0);
    for (i = 0; i < N; ++i) x[i] = 7.0f;
    qp_layer_norm(x, x, 1, N, gamma, beta, 1e-5f);
    QP_CHECK(x[0] == beta[0] && x[N - 1] == beta[N - 1]);
    QP_TEST_END("test_qp_layer_norm");
}
