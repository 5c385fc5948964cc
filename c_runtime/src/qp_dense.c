/* qp_dense.c - fully connected layer (ONNX Gemm / MatMul), fixed summation order.
 *
 * The loop nest runs inputs outermost and neurons innermost: every y[j] is accumulated in
 * the reference order (k = 0, 1, ...), yet the inner loop is a plain vector update across
 * neurons that the compiler vectorises without reassociating any sum. Neurons are taken in
 * blocks whose accumulators are a fixed-size local array, so they stay in registers for the
 * whole k loop instead of going through memory. */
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
#define QP_DENSE_TAIL 4

/* Neurons [j0, j0 + width), width <= QP_DENSE_BLOCK; starts from y (accumulate) or 0. */
static void qp_dense_block(const float *x, size_t n_in, const float *w_t, size_t ld,
                           size_t j0, size_t width, int accumulate, float *y)
{
    float acc[QP_DENSE_BLOCK];
    size_t j, k;
    for (j = 0; j < QP_DENSE_BLOCK; ++j) {
        acc[j] = (accumulate && j < width) ? y[j0 + j] : 0.0f;
    }
    for (k = 0; k < n_in; ++k) {
        const float xk = x[k];
        const float *row = w_t + k * ld + j0;
        if (width == QP_DENSE_BLOCK) { /* fixed trip count: unrolled, in registers */
            for (j = 0; j < QP_DENSE_BLOCK; ++j) {
                acc[j] = acc[j] + xk * row[j];
            }
        } else {
            for (j = 0; j < width; ++j) {
                acc[j] = acc[j] + xk * row[j];
            }
        }
    }
    for (j = 0; j < width; ++j) {
        y[j0 + j] = acc[j];
    }
}

static void qp_dense_run(const float *x, size_t n_in, const float *w_t, size_t ld,
                         size_t n_out, int accumulate, float *y)
{
    size_t j0 = 0, width;
    for (; j0 < n_out; j0 += width) {
        const size_t left = n_out - j0;
        width = left >= QP_DENSE_BLOCK ? QP_DENSE_BLOCK : (left >= QP_DENSE_TAIL ? QP_DENSE_TAIL : left);
        qp_dense_block(x, n_in, w_t, ld, j0, width, accumulate, y);
    }
}

void qp_dense(const float *x, size_t n_in, const float *w_t, size_t ld, const float *bias,
              size_t n_out, float *y)
{
    size_t j;
    qp_dense_run(x, n_in, w_t, ld, n_out, 0, y);
    if (bias != NULL) {
        for (j = 0; j < n_out; ++j) {
            y[j] = y[j] + bias[j];
        }
    }
}

void qp_dense_acc(const float *x, size_t n_in, const float *w_t, size_t ld, size_t n_out,
                  float *y)
{
    qp_dense_run(x, n_in, w_t, ld, n_out, 1, y);
}
