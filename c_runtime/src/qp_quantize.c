/* qp_quantize.c - the two float boundaries of a quantised policy: the normalised observation
 * to integers, the last integer tensors back to float. Exact by construction: one float32
 * multiply each (correctly rounded on every IEEE target, hardware or soft float), and the
 * rounding below uses only exact steps (truncation of a value < 2^15, and a - trunc(a),
 * which Sterbenz's lemma makes exact). */
#include "qp_qkernels.h"

static int32_t qp_quantize_one(float x, float inv_scale, float qmax)
{
    float v = x * inv_scale, a;
    int32_t t;
    if (!(v >= -qmax)) { /* also NaN */
        v = -qmax;
    }
    if (v > qmax) {
        v = qmax;
    }
    a = v < 0.0f ? -v : v;
    t = (int32_t)a;
    t += (a - (float)t) >= 0.5f ? 1 : 0;
    return v < 0.0f ? -t : t;
}

void qp_quantize_s8(const float *x, const float *inv_scale, int8_t *q, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        q[i] = (int8_t)qp_quantize_one(x[i], inv_scale[i], (float)QP_Q8_MAX);
    }
}

void qp_quantize_s16(const float *x, const float *inv_scale, int16_t *q, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        q[i] = (int16_t)qp_quantize_one(x[i], inv_scale[i], (float)QP_Q16_MAX);
    }
}

void qp_dequantize_s8(const int8_t *q, float scale, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = (float)q[i] * scale;
    }
}

void qp_dequantize_s16(const int16_t *q, float scale, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = (float)q[i] * scale;
    }
}
