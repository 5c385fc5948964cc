/* qp_kernels.h - the float32 kernels that generated policies (quadpilot export c) call.
 *
 * Manual: every kernel reads `n` floats and writes `n` floats; the caller owns all memory and
 * all sizes are passed explicitly. Elementwise kernels allow y == x (in place). Results are
 * deterministic: the same IEEE-754 float32 operations in the same order on every target, and
 * equal bit for bit to the numpy reference export/reference_kernels.py, provided the runtime
 * is compiled with -ffp-contract=off and without -ffast-math. No libm, no malloc, no globals.
 */
#ifndef QP_KERNELS_H
#define QP_KERNELS_H

#include <float.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Binary elementwise operations, in the operand order of the ONNX node. */
typedef enum { QP_ADD, QP_SUB, QP_MUL, QP_DIV } qp_binop;

/* Pass as threshold to qp_softplus for the plain ONNX Softplus (no finite x exceeds it). */
#define QP_SOFTPLUS_NO_THRESHOLD FLT_MAX

/* y[j] = (sum_{k=0}^{n_in-1} x[k] * w_t[k * ld + j], accumulated from k = 0 up, starting
 * at 0) + bias[j], j < n_out; bias may be NULL. w_t is the weight matrix transposed,
 * [n_in][ld] with ld >= n_out (ld > n_out selects a block of columns), so the inner loop
 * runs across neurons and each neuron keeps the reference summation order.
 * y must not overlap x or w_t. */
void qp_dense(const float *x, size_t n_in, const float *w_t, size_t ld, const float *bias,
              size_t n_out, float *y);

/* y[j] = y[j] + x[0] w_t[j] + x[1] w_t[ld + j] + ..., added one term at a time in that
 * order: continues a qp_dense sum over the next n_in inputs (streamed hidden layers). */
void qp_dense_acc(const float *x, size_t n_in, const float *w_t, size_t ld, size_t n_out,
                  float *y);

/* y[i] = a[i * a_step] op b[i * b_step]; a step of 0 broadcasts a scalar. */
void qp_binary(qp_binop op, const float *a, size_t a_step, const float *b, size_t b_step,
               float *y, size_t n);

void qp_tanh(const float *x, float *y, size_t n);
void qp_sigmoid(const float *x, float *y, size_t n);
void qp_exp(const float *x, float *y, size_t n);
void qp_relu(const float *x, float *y, size_t n);
/* log(1 + e^x); x > threshold gives x (torch's softplus threshold). */
void qp_softplus(const float *x, float *y, size_t n, float threshold);
/* y = x < lo ? lo : (x > hi ? hi : x) */
void qp_clip(const float *x, float *y, size_t n, float lo, float hi);
/* Correctly rounded square root of a finite x >= 0 (equal to any IEEE sqrt). */
float qp_sqrtf(float x);
/* 1 when all n values are finite, else 0. */
int qp_all_finite(const float *x, size_t n);

/* Kernels of foreign actors (quadpilot export c on any feed-forward ONNX graph). */
void qp_leaky_relu(const float *x, float *y, size_t n, float alpha);
/* x > 0 ? x : alpha (e^x - 1) */
void qp_elu(const float *x, float *y, size_t n, float alpha);
/* x > 0 ? gamma x : (gamma alpha) (e^x - 1) */
void qp_selu(const float *x, float *y, size_t n, float alpha, float gamma);
/* max(0, min(1, alpha x + beta)), alpha x + beta rounded once */
void qp_hard_sigmoid(const float *x, float *y, size_t n, float alpha, float beta);
float qp_hard_sigmoidf(float x, float alpha, float beta);
/* x hard_sigmoid(x) with alpha = float32(1/6), beta = 0.5 */
void qp_hard_swish(const float *x, float *y, size_t n);
void qp_neg(const float *x, float *y, size_t n);
void qp_abs(const float *x, float *y, size_t n);
/* y[i] = min / max(a[i * a_step], b[i * b_step]) */
void qp_min(const float *a, size_t a_step, const float *b, size_t b_step, float *y, size_t n);
void qp_max(const float *a, size_t a_step, const float *b, size_t b_step, float *y, size_t n);
/* y[i] = x[i * stride]; y must not overlap x. */
void qp_copy(const float *x, ptrdiff_t stride, float *y, size_t n);
/* Each of `rows` rows of n floats: (x - mean) / sqrt(var + eps) * gamma + beta (beta may be
 * NULL); statistics as compensated sums in index order (see qp_layer_norm.c). */
void qp_layer_norm(const float *x, float *y, size_t rows, size_t n, const float *gamma,
                   const float *beta, float eps);

#ifdef __cplusplus
}
#endif

#endif /* QP_KERNELS_H */
