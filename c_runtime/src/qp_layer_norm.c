/* qp_layer_norm.c - ONNX LayerNormalization over rows of n floats, no libm.
 *
 * In a fixed order, per row: the mean as a compensated sum (two-sum, index order) kept as a
 * float pair m_hi + m_lo, so d = (x - m_hi) - m_lo does not cancel; the variance as a
 * compensated sum of exact squares (two-prod); y = d / sqrt(v + eps) with the correctly
 * rounded qp_sqrtf; then gamma y + beta rounded once (qp_mul_add). export/reference_kernels.py
 * layer_norm() is the same sequence. y may equal x. */
#include "qp_kernels.h"
#include "qp_math.h"

void qp_layer_norm(const float *x, float *y, size_t rows, size_t n, const float *gamma,
                   const float *beta, float eps)
{
    const float nf = (float)n;
    size_t r, i;
    for (r = 0; r < rows; ++r, x += n, y += n) {
        float s = 0.0f, c = 0.0f, q = 0.0f, qc = 0.0f, e, pe, m_hi, m_lo, p, sd;
        for (i = 0; i < n; ++i) {
            s = qp_two_sum(s, x[i], &e);
            c = c + e;
        }
        m_hi = (s + c) / nf;
        p = qp_two_prod(m_hi, nf, &pe);
        m_lo = (((s - p) - pe) + c) / nf;
        for (i = 0; i < n; ++i) {
            const float d = (x[i] - m_hi) - m_lo;
            float sq_err;
            const float sq = qp_two_prod(d, d, &sq_err);
            q = qp_two_sum(q, sq, &e);
            qc = qc + (e + sq_err);
        }
        sd = qp_sqrtf((q + qc) / nf + eps);
        for (i = 0; i < n; ++i) {
            const float d = (x[i] - m_hi) - m_lo;
            y[i] = qp_mul_add(gamma[i], d / sd, beta == NULL ? 0.0f : beta[i]);
        }
    }
}
