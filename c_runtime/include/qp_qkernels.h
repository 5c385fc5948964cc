/* qp_qkernels.h - the integer kernels of quantised policies (quadpilot export c --quantize).
 *
 * Manual: activations are symmetric signed integers (zero point 0) in [-QP_Q8_MAX, QP_Q8_MAX]
 * (int8 mode) or [-QP_Q16_MAX, QP_Q16_MAX] (int16x8 mode); weights are int8 in [-127, 127]
 * (an int16x8 policy's first layer: int16 in [-QP_QW16_MAX, QP_QW16_MAX]), one scale per
 * output neuron; sums are int32. The generator proves for every neuron that
 * |bias| + sum_k |w[k]| * QMAX <= INT32_MAX, so no partial sum can overflow (see
 * export/quantize/qprogram.py). Requantisation multiplies by a Q31 multiplier and divides by
 * 2^shift, rounding half away from zero (qp_qmath.h). No kernel does float arithmetic: the
 * two boundaries (qp_quantize_*; qp_qaffine_*, qp_qratio_*) read and write float bits.
 * Each kernel is mirrored operation for operation in export/quantize/qkernels.py; results
 * are equal bit for bit on every target.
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
/* The same with int16 inputs and int8 outputs: the first layer of an int8 policy, which
 * reads the observation quantised to int16 (qp_qdense_s16s8.c). */
void qp_qdense_s16_s8(const int16_t *x, size_t n_in, const int8_t *w, const int32_t *bias,
                      const int32_t *mult, unsigned shift, size_t n_out, int8_t *y);
/* The same with int16 inputs, int16 weights in [-QP_QW16_MAX, QP_QW16_MAX] and int16
 * outputs: the first layer of an int16x8 policy (qp_qdense_w16.c). */
#define QP_QW16_MAX 2047
void qp_qdense_s16_w16(const int16_t *x, size_t n_in, const int16_t *w, const int32_t *bias,
                       const int32_t *mult, unsigned shift, size_t n_out, int16_t *y);

/* Packed layouts: int8 dense layers followed by an int8 activation table, with the weights
 * re-ordered at export for the target's fastest exact multiply-accumulate (written by
 * export/codegen/qpack.py; policy.c holds the one its target reads, chosen by QP_QPACK, and
 * calls qp_qdense_*_pk instead of the row-major kernel and qp_qlut_s8, which stay the
 * specification). y[j] = table[out[j] + 128] for the layer's saturated output out[j]; the
 * table's entries 0 and 1 must be equal (the kernels clamp to -128, the specification to
 * -127). The generator packs a layer only where n_out % 4 == 0, 33 <= shift <= 47, and
 * for int8 inputs n_in % 4 == 0, n_in <= QP_QPACK_MAX_IN and the layout's own bound holds,
 * for QP_QPACK 3 also no rounding tie is reachable (export/codegen/qpack.py, qp_qpack_dsp.h);
 * else it calls the row-major kernels.
 * QP_QPACK 3 (Armv7E-M/Armv8-M DSP extension, SMLAD): neurons in groups of four, j = 4g ..
 * 4g+3; for input quad i the words A0, A1, B0, B1, where pair A is (4g, 4g+1), B (4g+2,
 * 4g+3), word P0 holds halfwords v(4i), v(4i+2) and P1 v(4i+1), v(4i+3), v = 256 w[hi][k] +
 * w[lo][k] (int16; hi the pair's second neuron).
 * QP_QPACK 2 (Armv7-M without DSP, Cortex-M3; SMLAL): groups of four, one word per input k
 * with bytes w[4g][k] + 128, w[4g+3][k], w[4g+2][k] + 128, w[4g+1][k] (low to high). */
#if defined(__ARM_FEATURE_DSP) && __ARM_FEATURE_DSP && defined(__ARM_ARCH_PROFILE) \
    && __ARM_ARCH_PROFILE == 'M' /* Thumb-2 only: the A profile may build in ARM state */
#define QP_QPACK 3 /* DSP; 1 was the layout before the SMMLA requantisation and int16 pairs,
                    * so a policy.c written for it takes its row-major branch here */
#elif defined(__ARM_ARCH_7M__) && __ARM_ARCH_7M__
#define QP_QPACK 2 /* V7M */
#else
#define QP_QPACK 0 /* row-major: qp_qdense_s8 */
#endif
#define QP_QPACK_MAX_IN 64
void qp_qdense_s8_pk(const int8_t *x, size_t n_in, const uint32_t *w, const int32_t *bias,
                     const int32_t *mult, unsigned shift, size_t n_out, const int8_t *table,
                     int8_t *y);
/* int16 inputs (any n_in). QP_QPACK 3 (int16 pairs, twice the weight bytes): per group and
 * input pair k, k+1 one word per neuron, halves w[k] (low), w[k+1]; for an odd last input
 * two words, halves w0[n-1], w1[n-1] and w2[n-1], w3[n-1]. QP_QPACK 2: per group and input
 * k one word, bytes w0[k] .. w3[k]. */
void qp_qdense_s16_s8_pk(const int16_t *x, size_t n_in, const uint32_t *w,
                         const int32_t *bias, const int32_t *mult, unsigned shift,
                         size_t n_out, const int8_t *table, int8_t *y);

/* Activation tables (tanh, sigmoid, softplus, relu, clip), y == x allowed.
 * int8: y = table[x + 128]. int16: y = t[i] + round_half_away((t[i+1] - t[i]) * f / 128)
 * with i = (x + 32768) >> 7 and f = (x + 32768) & 127. */
void qp_qlut_s8(const int8_t *x, int8_t *y, size_t n, const int8_t table[QP_QLUT8_SIZE]);
void qp_qlut_s16(const int16_t *x, int16_t *y, size_t n, const int16_t table[QP_QLUT16_SIZE]);

/* Input boundary, integers only: d = round_half_away(x * 2^frac[i]) from x's IEEE-754 bits,
 * saturated to [-2^30, 2^30] (infinities saturate), then q = clamp(round_half_away((d -
 * offset) * mult / 2^shift), -QMAX, QMAX). offset and mult per channel, one shift; the
 * generator keeps |offset| <= 2^29, mult < 2^32 and 33 <= shift <= 63. Returns 1 when every
 * x[i] is finite, else 0 (the policy's input check, on the same pass over the bits). */
typedef struct {
    int32_t offset;
    uint32_t mult;
} qp_qin;
int qp_quantize_s8(const float *x, const qp_qin *p, const int8_t *frac, unsigned shift,
                   int8_t *q, size_t n);
int qp_quantize_s16(const float *x, const qp_qin *p, const int8_t *frac, unsigned shift,
                    int16_t *q, size_t n);

/* Output boundaries, integers only, written as float bits: y = v * 2^-exp, exact when
 * |v| < 2^24, else rounded half away from zero to 24 bits (qp_qmath.h).
 * qaffine: v = q * mult + offset (the generator bounds |v| < 2^31).
 * qratio: v = r * gain, r = round_half_up(2^16 (a >> 7) / ((a + b) >> 7)), a = qa * mult_a +
 * offset_a, b likewise; the generator proves a, b >= 0, 2^7 <= a + b < 2^31 and
 * gain < 2^15 over every qa, qb (qp_qratio.c). */
typedef struct {
    int32_t mult, offset, exp;
} qp_qaffine;
typedef struct {
    int32_t mult_a, offset_a, mult_b, offset_b;
    uint32_t gain;
    int32_t exp;
} qp_qratio;
void qp_qaffine_s8(const int8_t *q, const qp_qaffine *p, float *y, size_t n);
void qp_qaffine_s16(const int16_t *q, const qp_qaffine *p, float *y, size_t n);
void qp_qratio_s8(const int8_t *qa, const int8_t *qb, const qp_qratio *p, float *y, size_t n);
void qp_qratio_s16(const int16_t *qa, const int16_t *qb, const qp_qratio *p, float *y,
                   size_t n);

#endif /* QP_QKERNELS_H */
