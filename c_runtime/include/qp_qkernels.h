/* qp_qkernels.h - the integer kernels of quantised policies (quadpilot export c --quantize).
 *
 * Manual: activations are symmetric signed integers (zero point 0) in [-QP_Q8_MAX, QP_Q8_MAX]
 * (int8 mode) or [-QP_Q16_MAX, QP_Q16_MAX] (int16x8 mode); weights are int8 in [-127, 127],
 * one scale per output neuron; sums are int32. The generator proves for every neuron that
 * |bias| + sum_k |w[k]| * QMAX <= INT32_MAX, so no partial sum can overflow (see
 * export/quantize/qprogram.py). Requantisation multiplies by a Q31 multiplier and divides by
 * 2^shift, rounding half away from zero (qp_qmath.h). Only the two boundary kernels,
 * qp_quantize_* and qp_dequantize_*, touch floats. Each kernel is mirrored operation for
 * operation in export/quantize/qkernels.py; results are equal bit for bit on every target.
 * The caller owns all memory; sizes are passed explicitly. No libm, no malloc, no globals.
 */
#ifndef QP_QKERNELS_H
#define QP_QKERNELS_H

#include <stddef.h>
#include <stdint.h>

#define QP_Q8_MAX 127
#define QP_Q16_MAX 32767
#define QP_QLUT8_SIZE 256     /* indexed by x + 128 */
#define QP_QLUT16_SIZE 513    /* node i at x = 128 i - 32768; linear between nodes */

/* Requantise one int32 sum: round_half_away(acc * mult / 2^shift) saturated to
 * [-qmax, qmax]; 0 <= mult < 2^31, 1 <= shift <= 62. */
int32_t qp_requant(int32_t acc, int32_t mult, unsigned shift, int32_t qmax);

/* y[j] = requant(bias[j] + sum_{k=0}^{n_in-1} w[j * n_in + k] * x[k], mult[j], shift),
 * j < n_out; w is row-major [n_out][n_in] (one row per neuron), int8; one shift per layer.
 * y must not overlap x. */
void qp_qdense_s8(const int8_t *x, size_t n_in, const int8_t *w, const int32_t *bias,
                  const int32_t *mult, unsigned shift, size_t n_out, int8_t *y);
void qp_qdense_s16(const int16_t *x, size_t n_in, const int8_t *w, const int32_t *bias,
                   const int32_t *mult, unsigned shift, size_t n_out, int16_t *y);

/* Activation tables (tanh, sigmoid, softplus, relu, clip), y == x allowed.
 * int8: y = table[x + 128]. int16: y = t[i] + round_half_away((t[i+1] - t[i]) * f / 128)
 * with i = (x + 32768) >> 7 and f = (x + 32768) & 127. */
void qp_qlut_s8(const int8_t *x, int8_t *y, size_t n, const int8_t table[QP_QLUT8_SIZE]);
void qp_qlut_s16(const int16_t *x, int16_t *y, size_t n, const int16_t table[QP_QLUT16_SIZE]);

/* Input boundary: q[i] = round_half_away(clamp(x[i] * inv_scale[i], -QMAX, QMAX)), float32
 * multiply, NaN clamped to -QMAX; every step is exact but the one multiply. */
void qp_quantize_s8(const float *x, const float *inv_scale, int8_t *q, size_t n);
void qp_quantize_s16(const float *x, const float *inv_scale, int16_t *q, size_t n);

/* Output boundary: y[i] = (float)q[i] * scale (one float32 multiply). */
void qp_dequantize_s8(const int8_t *q, float scale, float *y, size_t n);
void qp_dequantize_s16(const int16_t *q, float scale, float *y, size_t n);

#endif /* QP_QKERNELS_H */
