/* qp_layer_norm.c - ONNX LayerNormalization over rows of n floats, no libm.
 *
 * In a fixed order, per row, with float pairs (hi + lo) where a rounding would cancel:
 *   mean m = m_hi + m_lo: a compensated sum (two-sum, index order), divided by n with the
 *     remainder of the division recovered by an exact product;
 *   d = x - m as a pair (two-sums), so neither the variance nor y sees its rounding;
 *   variance v + eps as a pair: compensated sum of exact squares (two-prod), / n as above;
 *   s = sqrt(v + eps) as a pair: the correctly rounded qp_sqrtf plus one Newton correction;
 *   y = gamma d / s + beta: quotient plus its exact remainder, then the bias by two-sum.
 * Each output is rounded about once, so y stays within 2 ULP of the exact value for any
 * offset of the row. c_runtime/mirror/kernels.py layer_norm() is the same sequence. */
#include "qp_numerics.h"
#include "qp_kernels.h"
#include "qp_math.h"

/* (hi + lo) / nf as a pair: q + the remainder (hi - q nf + lo) / nf. */
static float qp_div_pair(float hi, float lo, float nf, float *q_lo)
{
    float pe;
    const float q = (hi + lo) / nf;
    const float p = qp_two_prod(q, nf, &pe);
    *q_lo = (((hi - p) - pe) + lo) / nf;
    return q;
}

/* x - (m_hi + m_lo) as a pair d + *d_lo (exact but for the tiny e - m_lo rounding). */
static float qp_centred(float x, float m_hi, float m_lo, float *d_lo)
{
    float e;
    const float d0 = qp_two_sum(x, -m_hi, &e);
    return qp_two_sum(d0, e - m_lo, d_lo);
}

void qp_layer_norm(const float *x, float *y, size_t rows, size_t n, const float *gamma,
                   const float *beta, float eps)
{
    const float nf = (float)n;
    size_t r, i;
    for (r = 0; r < rows; ++r, x += n, y += n) {
        float s = 0.0f, c = 0.0f, q = 0.0f, qc = 0.0f, e, m_hi, m_lo, v_hi, v_lo, w, w_lo;
        float sd, sd_lo, ss, ss_e;
        for (i = 0; i < n; ++i) {
            s = qp_two_sum(s, x[i], &e);
            c = c + e;
        }
        m_hi = qp_div_pair(s, c, nf, &m_lo);
        for (i = 0; i < n; ++i) {
            float d_lo, sq_err;
            const float d = qp_centred(x[i], m_hi, m_lo, &d_lo);
            const float sq = qp_two_prod(d, d, &sq_err);
            q = qp_two_sum(q, sq, &e);
            qc = qc + (e + (sq_err + (d * d_lo + d * d_lo)));
        }
        v_hi = qp_div_pair(q, qc, nf, &v_lo);
        w = qp_two_sum(v_hi, eps, &e);
        w_lo = e + v_lo;
        sd = qp_sqrtf(w);
        ss = qp_two_prod(sd, sd, &ss_e);
        sd_lo = (((w - ss) - ss_e) + w_lo) / (sd + sd);
        for (i = 0; i < n; ++i) {
            float d_lo, pe, qs_e, t;
            const float d = qp_centred(x[i], m_hi, m_lo, &d_lo);
            const float p = qp_two_prod(gamma[i], d, &pe);
            const float quot = p / sd;
            const float qs = qp_two_prod(quot, sd, &qs_e);
            const float rem = ((((p - qs) - qs_e) + (pe + gamma[i] * d_lo)) - quot * sd_lo) / sd;
            const float z = qp_two_sum(quot, beta == NULL ? 0.0f : beta[i], &t);
            y[i] = z + (t + rem);
        }
    }
}
