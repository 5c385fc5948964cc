/* qp_dense.c - fully connected layer (ONNX Gemm / MatMul), fixed summation order.
 *
 * The loop nest runs inputs outermost and neurons innermost: every y[j] is accumulated in
 * the reference order (k = 0, 1, ...), yet the inner loop is a plain vector update across
 * neurons that the compiler vectorises without reassociating any sum. Neurons are taken in
 * blocks whose accumulators are a fixed-size local array, so they stay in registers for the
 * whole k loop instead of going through memory. */
#include "qp_numerics.h"
#include "qp_kernels.h"

/* Enough independent accumulators to hide the add latency: 64 neurons are 8 AVX or 16
 * SSE/NEON registers (measured fastest on x86-64 for both), while targets without float
 * SIMD (e.g. Cortex-M4) take 4 scalars, where a large block would only cost stack. The
 * block changes speed, never results. */
#if defined(__SSE2__) || defined(__ARM_NEON__) || defined(__aarch64__)
#define QP_DENSE_BLOCK 64
#else
#define QP_DENSE_BLOCK 4
#endif
#define QP_DENSE_MID 8 /* e.g. two 4-output heads: two independent vector chains */
#define QP_DENSE_TAIL 4

/* Neurons [j0, j0 + width), starting from y (accumulate) or 0. Inlined with a constant width
 * so each block size gets its own unrolled loop with the accumulators in registers. */
static inline void qp_dense_cols(const float *x, size_t n_in, const float *w_t, size_t ld,
                                 size_t j0, size_t width, int accumulate, float *y)
{
    float acc[QP_DENSE_BLOCK];
    size_t j, k;
    for (j = 0; j < width; ++j) {
        acc[j] = accumulate ? y[j0 + j] : 0.0f;
    }
    for (k = 0; k < n_in; ++k) {
        const float xk = x[k];
        const float *row = w_t + k * ld + j0;
        for (j = 0; j < width; ++j) {
            acc[j] = acc[j] + xk * row[j];
        }
    }
    for (j = 0; j < width; ++j) {
        y[j0 + j] = acc[j];
    }
}

static void qp_dense_run(const float *x, size_t n_in, const float *w_t, size_t ld,
                         size_t n_out, int accumulate, float *y)
{
    size_t j0 = 0;
    while (n_out - j0 >= QP_DENSE_BLOCK) {
        qp_dense_cols(x, n_in, w_t, ld, j0, QP_DENSE_BLOCK, accumulate, y);
        j0 += QP_DENSE_BLOCK;
    }
#if QP_DENSE_BLOCK > QP_DENSE_MID
    if (n_out - j0 >= QP_DENSE_MID) {
        qp_dense_cols(x, n_in, w_t, ld, j0, QP_DENSE_MID, accumulate, y);
        j0 += QP_DENSE_MID;
    }
#endif
#if QP_DENSE_BLOCK > QP_DENSE_TAIL
    if (n_out - j0 >= QP_DENSE_TAIL) {
        qp_dense_cols(x, n_in, w_t, ld, j0, QP_DENSE_TAIL, accumulate, y);
        j0 += QP_DENSE_TAIL;
    }
#endif
    if (j0 < n_out) {
        qp_dense_cols(x, n_in, w_t, ld, j0, n_out - j0, accumulate, y);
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
