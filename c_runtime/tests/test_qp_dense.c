/* test_qp_dense.c - exact small product, the fixed summation order, NULL bias, sizes around
 * the neuron block (any size works and keeps the order), column blocks (ld) and streamed
 * accumulation (qp_dense_acc continues the same sum). */
#include "qp_kernels.h"
#include "qp_test.h"

#define N_OUT 70

int main(void)
{
    /* y = x W^T with W = [[1, 2, 3], [4, 5, 6]], stored transposed [in][out]. */
    const float x[3] = {1.0f, -1.0f, 2.0f};
    const float w_t[6] = {1.0f, 4.0f, 2.0f, 5.0f, 3.0f, 6.0f};
    const float bias[2] = {0.5f, -0.5f};
    /* ((0 + 1e8) + 1) - 1e8 = 0 in float32; any other order could give 1. */
    const float xo[3] = {1e8f, 1.0f, -1e8f};
    static float w_big[3 * N_OUT], y_big[N_OUT];
    float y[2];
    int j;
    qp_dense(x, 3, w_t, 2, bias, 2, y);
    QP_CHECK(y[0] == 5.5f && y[1] == 10.5f);
    qp_dense(x, 3, w_t, 2, NULL, 2, y);
    QP_CHECK(y[0] == 5.0f && y[1] == 11.0f);
    for (j = 0; j < 3 * N_OUT; ++j) {
        w_big[j] = 1.0f;
    }
    qp_dense(xo, 3, w_big, N_OUT, NULL, N_OUT, y_big);
    for (j = 0; j < N_OUT; ++j) {
        QP_CHECK(y_big[j] == 0.0f);
    }
    qp_dense(xo, 3, w_big, 5, NULL, 5, y_big); /* below one block */
    QP_CHECK(y_big[4] == 0.0f);
    /* Column 1 alone (ld = 2), then the sum split over inputs {0} and {1, 2}. */
    qp_dense(x, 3, w_t + 1, 2, NULL, 1, y);
    QP_CHECK(y[0] == 11.0f);
    qp_dense(xo, 1, w_big, N_OUT, NULL, N_OUT, y_big);
    qp_dense_acc(xo + 1, 2, w_big + N_OUT, N_OUT, N_OUT, y_big);
    for (j = 0; j < N_OUT; ++j) {
        QP_CHECK(y_big[j] == 0.0f);
    }
    QP_TEST_END("test_qp_dense");
}
