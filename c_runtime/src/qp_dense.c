/* qp_dense.c - fully connected layer (ONNX Gemm / MatMul), fixed summation order.
 *
 * The loop nest runs inputs outermost and neurons innermost: every y[j] is accumulated in
 * the reference order (k = 0, 1, ...), yet the inner loop is a plain vector update across
 * neurons that the compiler vectorises without reassociating any sum. Neurons are taken in
 * blocks of QP_DENSE_BLOCK whose accumulators are a fixed-size local array, so they stay in
 * vector registers for the whole k loop instead of going through memory. */
#include "qp_kernels.h"

/* Enough independent accumulators to hide the add latency without spilling registers:
 * 8 AVX registers, 8 SSE/NEON registers, or a few scalars (no float SIMD, e.g. Cortex-M4,
 * where a large block would only cost stack). The block changes speed, never results. */
#if defined(__AVX__)
#define QP_DENSE_BLOCK 64
#elif defined(__SSE2__) || defined(__ARM_NEON__) || defined(__aarch64__)
#define QP_DENSE_BLOCK 32
#else
#define QP_DENSE_BLOCK 4
#endif

/* Neurons [j0, j0 + QP_DENSE_BLOCK): the common case, with register accumulators. */
static void qp_dense_block(const float *x, size_t n_in, const float *w_t, size_t n_out,
                           size_t j0, float *y)
{
    float acc[QP_DENSE_BLOCK];
    size_t j, k;
    for (j = 0; j < QP_DENSE_BLOCK; ++j) {
        acc[j] = 0.0f;
    }
    for (k = 0; k < n_in; ++k) {
        const float xk = x[k];
        const float *row = w_t + k * n_out + j0;
        for (j = 0; j < QP_DENSE_BLOCK; ++j) {
            acc[j] = acc[j] + xk * row[j];
        }
    }
    for (j = 0; j < QP_DENSE_BLOCK; ++j) {
        y[j0 + j] = acc[j];
    }
}

/* Neurons [j0, n_out): the remainder, same order of operations. */
static void qp_dense_tail(const float *x, size_t n_in, const float *w_t, size_t n_out,
                          size_t j0, float *y)
{
    size_t j, k;
    for (j = j0; j < n_out; ++j) {
        y[j] = 0.0f;
    }
    for (k = 0; k < n_in; ++k) {
        const float xk = x[k];
        const float *row = w_t + k * n_out;
        for (j = j0; j < n_out; ++j) {
            y[j] = y[j] + xk * row[j];
        }
    }
}

void qp_dense(const float *x, size_t n_in, const float *w_t, const float *bias, size_t n_out,
              float *y)
{
    size_t j0, j;
    for (j0 = 0; j0 + QP_DENSE_BLOCK <= n_out; j0 += QP_DENSE_BLOCK) {
        qp_dense_block(x, n_in, w_t, n_out, j0, y);
    }
    qp_dense_tail(x, n_in, w_t, n_out, j0, y);
    if (bias != NULL) {
        for (j = 0; j < n_out; ++j) {
            y[j] = y[j] + bias[j];
        }
    }
}
