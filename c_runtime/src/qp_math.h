/* qp_math.h - internal float32 building blocks shared by the activation kernels.
 *
 * These are `static inline` so that each kernel's loop can be vectorised by the compiler
 * (a call into another translation unit would block that). Every operation is mirrored, in
 * the same order, by export/reference_kernels.py; change both together. The constants are
 * hexadecimal literals so no digit is lost. Compile with -ffp-contract=off: a fused
 * multiply-add rounds once where the reference rounds twice.
 */
#ifndef QP_MATH_H
#define QP_MATH_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define QP_EXP_MIN (-0x1.ap+6f)        /* -104: e^x rounds to 0 below */
#define QP_EXP_MAX 0x1.64p+6f          /* 89: e^x overflows to +inf above */
#define QP_LOG2E 0x1.715476p+0f
#define QP_ROUND_SHIFT 0x1.8p+23f      /* x + 1.5 * 2^23 rounds x to an integer */
#define QP_LN2_HI 0x1.62e4p-1f         /* 15 significant bits: k * QP_LN2_HI is exact */
#define QP_LN2_LO 0x1.7f7d1cp-20f
#define QP_EXP_BIAS_OFFSET 300         /* makes the exponent non-negative before halving */
#define QP_FLOAT_EXP_BIAS 127
#define QP_FLOAT_MANT_BITS 23
#define QP_SQRT2 0x1.6a09e6p+0f
#define QP_SIGN_MASK 0x80000000u

/* Type punning through a union (defined in C99 TC3, 6.5.2.3): unlike memcpy it never
 * becomes a library call, even at -Os on a bare-metal target. */
typedef union {
    float f;
    uint32_t u;
} qp_bits;

static inline uint32_t qp_f2u(float f)
{
    qp_bits b;
    b.f = f;
    return b.u;
}

static inline float qp_u2f(uint32_t u)
{
    qp_bits b;
    b.u = u;
    return b.f;
}

static inline float qp_absf(float x)
{
    return qp_u2f(qp_f2u(x) & ~QP_SIGN_MASK);
}

/* cond ? a : b. Vector targets: as a bit mask, both values computed first, so the compiler
 * cannot move a possibly trapping operation (a division) into a branch, which would block
 * vectorisation. Scalar targets (microcontrollers) have no vector loop to keep: a plain
 * conditional, the same bits (a VFP move or a core-register copy changes none), fewer
 * instructions and bytes (Cortex-M4F -Os: a conditional VMOV where the mask took 6). */
#if defined(__SSE2__) || defined(__ARM_NEON__) || defined(__aarch64__)
static inline float qp_select(int cond, float a, float b)
{
    const uint32_t mask = (uint32_t)0 - (uint32_t)(cond != 0);
    return qp_u2f((qp_f2u(a) & mask) | (qp_f2u(b) & ~mask));
}
#else
static inline float qp_select(int cond, float a, float b)
{
    return cond ? a : b;
}
#endif

/* 2^k for k in [-126, 127], built from its exponent field. */
static inline float qp_pow2i(int32_t k)
{
    return qp_u2f((uint32_t)(k + QP_FLOAT_EXP_BIAS) << QP_FLOAT_MANT_BITS);
}

/* P(r) of e^r = 1 + r + r^2 P(r), |r| <= ln2/2, evaluated in this order by the exp and expm1
 * kernels (and by export/reference_kernels.py). */
static inline float qp_exp_p(float r)
{
    float p = 0x1.6c37f2p-10f;
    p = 0x1.120b2ap-7f + r * p;
    p = 0x1.5555eap-5f + r * p;
    p = 0x1.5554dep-3f + r * p;
    return 0x1p-1f + r * p;
}

/* e^r for |r| <= ln2/2: degree-6 polynomial. */
static inline float qp_exp_poly(float r)
{
    return 1.0f + (r + (r * r) * qp_exp_p(r));
}

/* e^x, finite x: x = k ln2 + r with |r| <= ln2/2, e^r = 1 + r + r^2 P(r); the scale 2^k is
 * applied as two factors so that subnormal results are rounded once and k = 128 works. */
static inline float qp_expf(float x)
{
    float kf, r, p;
    int32_t k, k1;
    x = qp_select(x < QP_EXP_MIN, QP_EXP_MIN, x);
    x = qp_select(x > QP_EXP_MAX, QP_EXP_MAX, x);
    kf = (x * QP_LOG2E + QP_ROUND_SHIFT) - QP_ROUND_SHIFT;
    r = (x - kf * QP_LN2_HI) - kf * QP_LN2_LO;
    p = qp_exp_poly(r);
    k = (int32_t)kf;
    k1 = ((k + QP_EXP_BIAS_OFFSET) >> 1) - QP_EXP_BIAS_OFFSET / 2;
    return (p * qp_pow2i(k1)) * qp_pow2i(k - k1);
}

/* e^x for x in [0, 2 QP_LN2 * 126]: no clamping and a single 2^k factor (the caller
 * guarantees the range), so the tanh loop stays short. Same bits as qp_expf there. */
static inline float qp_expf_nonneg(float x)
{
    const float kf = (x * QP_LOG2E + QP_ROUND_SHIFT) - QP_ROUND_SHIFT;
    const float r = (x - kf * QP_LN2_HI) - kf * QP_LN2_LO;
    return qp_exp_poly(r) * qp_pow2i((int32_t)kf);
}

/* Size-optimised builds (-Os, microcontrollers) share one out-of-line copy of e^x (in
 * qp_exp.c) instead of inlining it into every kernel; the operations are the same. */
float qp_expf_shared(float x);
#if defined(__OPTIMIZE_SIZE__)
#define QP_EXPF qp_expf_shared
#define QP_EXPF_NONNEG qp_expf_shared /* same bits in its range: the clamps are inactive */
#else
#define QP_EXPF qp_expf
#define QP_EXPF_NONNEG qp_expf_nonneg
#endif

/* log(1 + u), u in [0, 1]: y = 1 + u = 2^k m with m in [sqrt(1/2), sqrt(2)], f = m - 1,
 * s = f / (2 + f), log(1 + f) = f - (f^2/2 - s (f^2/2 + R(s^2))); the rounding error of
 * 1 + u is added back as (u - (y - 1)) / y so tiny u keep full relative accuracy. */
static inline float qp_log1pf(float u)
{
    const float y = 1.0f + u;
    const float corr = (u - (y - 1.0f)) / y;
    const int big = y > QP_SQRT2;
    const float m = qp_select(big, y * 0.5f, y);
    const float k = qp_select(big, 1.0f, 0.0f);
    const float f = m - 1.0f;
    const float s = f / (2.0f + f);
    const float z = s * s;
    float r, hfsq, lg;
    r = 0x1.ddd0bcp-3f;
    r = 0x1.245c38p-2f + z * r;
    r = 0x1.9999ecp-2f + z * r;
    r = 0x1.555556p-1f + z * r;
    r = z * r;
    hfsq = 0.5f * (f * f);
    lg = f - (hfsq - s * (hfsq + r));
    return k * QP_LN2_HI + (lg + (k * QP_LN2_LO + corr));
}

/* e^x - 1 without cancellation near 0: x = k ln2 + r, 2^k (r + r^2 P(r)) + (2^k - 1) with
 * exp's polynomial P (e^r - 1 = r + r^2 P(r)); x clamped to [-32, 88] (e^x - 1 rounds to -1
 * below; the kernels use only x <= 0). */
static inline float qp_expm1f(float x)
{
    float kf, r, s;
    x = qp_select(x < -0x1p+5f, -0x1p+5f, x);
    x = qp_select(x > 0x1.6p+6f, 0x1.6p+6f, x);
    kf = (x * QP_LOG2E + QP_ROUND_SHIFT) - QP_ROUND_SHIFT;
    r = (x - kf * QP_LN2_HI) - kf * QP_LN2_LO;
    s = qp_pow2i((int32_t)kf);
    return s * (r + (r * r) * qp_exp_p(r)) + (s - 1.0f);
}

/* Veltkamp split: a = hi + lo exactly, each with at most 12 significant bits. */
static inline void qp_split(float a, float *hi, float *lo)
{
    const float c = 0x1.002p+12f * a;
    *hi = c - (c - a);
    *lo = a - *hi;
}

/* a * b = p + e exactly (Dekker; no FMA, which -ffp-contract=off rules out anyway). */
static inline float qp_two_prod(float a, float b, float *e)
{
    const float p = a * b;
    float ah, al, bh, bl;
    qp_split(a, &ah, &al);
    qp_split(b, &bh, &bl);
    *e = (((ah * bh - p) + ah * bl) + al * bh) + al * bl;
    return p;
}

/* a + b = s + e exactly (Knuth's two-sum). */
static inline float qp_two_sum(float a, float b, float *e)
{
    const float s = a + b;
    const float bb = s - a;
    *e = (a - (s - bb)) + (b - bb);
    return s;
}

/* a x + b rounded almost once: exact product and sum, then s + (t + e). No cancellation
 * error where a x is close to -b (hard sigmoid's knee, layer norm's bias). |x| is clamped
 * to 2^100 so that the split cannot overflow. */
static inline float qp_mul_add(float a, float x, float b)
{
    float e, t, p, s;
    x = qp_select(x > 0x1p+100f, 0x1p+100f, x);
    x = qp_select(x < -0x1p+100f, -0x1p+100f, x);
    p = qp_two_prod(a, x, &e);
    s = qp_two_sum(p, b, &t);
    return s + (t + e);
}

#ifdef __cplusplus
}
#endif

#endif /* QP_MATH_H */
