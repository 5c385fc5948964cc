/* qp_dense.c - fully connected layer (ONNX Gemm / MatMul), fixed summation order.
 *
 * The loop nest runs inputs outermost and neurons innermost: every y[j] is accumulated in
 * the reference order (k = 0, 1, ...), yet the inner loop is a plain vector update across
 * neurons that the compiler vectorises without reassociating any sum. Neurons are taken in
 * blocks whose accumulators are a fixed-size local array, so they stay in registers for the
 * whole k loop instead of going through memory. */
#include "qp_numerics.h"
#include "qp_kernels.h"
#include "qp_math.h"

#if defined(__SSE2__) || defined(__ARM_NEON__) || defined(__aarch64__)
/* Enough independent accumulators to hide the add latency: 64 neurons are 8 AVX or 16
 * SSE/NEON registers (measured fastest on x86-64 for both). The block changes speed, never
 * results. */
#define QP_DENSE_BLOCK 64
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
    if (n_out - j0 >= QP_DENSE_MID) {
        qp_dense_cols(x, n_in, w_t, ld, j0, QP_DENSE_MID, accumulate, y);
        j0 += QP_DENSE_MID;
    }
    if (n_out - j0 >= QP_DENSE_TAIL) {
        qp_dense_cols(x, n_in, w_t, ld, j0, QP_DENSE_TAIL, accumulate, y);
        j0 += QP_DENSE_TAIL;
    }
    if (j0 < n_out) {
        qp_dense_cols(x, n_in, w_t, ld, j0, n_out - j0, accumulate, y);
    }
}

#else
/* Scalar targets (Cortex-M4F/M7 with single-precision VFP, Cortex-M3, RV32): 16 and 8 (VFP)
 * or 4 neurons at a time, then one by one, in named accumulators, which the compiler keeps in
 * registers even at -Os (an array of them went through the stack: 7 instructions per
 * multiply-add on the M4F, 1.5 here). VFP targets have no 4-neuron block (120 B of flash; a
 * 4-output head then takes 863 more instructions). Each y[j] still adds its terms for
 * k = 0, 1, ... in order. */
/* A fresh layer's sums start from zeros written to y, then every block loads its
 * accumulators from y: one code path for qp_dense and qp_dense_acc (flash). The zero is
 * hidden from GCC, which would otherwise make the loop a call to memset (a library call in
 * the inference path, and a byte loop in some firmware's C library). */
static void qp_dense_zero(float *y, size_t n)
{
    uint32_t zero = 0u;
    size_t j;
#if defined(__GNUC__)
    __asm__("" : "+r"(zero));
#endif
    for (j = 0; j < n; ++j) {
        y[j] = qp_u2f(zero);
    }
}

#if defined(__ARM_FP) && (__ARM_FP & 4) && defined(__GNUC__) && !defined(__clang__)
#define QP_DENSE_VLDM 1
/* Single-precision VFP (Cortex-M4F, M7, M33): sixteen neurons per pass, their weights for one
 * input fetched eight at a time by one VLDM into s16-s23 (GCC does not merge VLDRs itself),
 * each sum in the reference order, y[j] = y[j] + x w_j with the product rounded. A load or
 * store is the only instruction written by hand; the arithmetic stays C. */
#define QP_VLDM8(p)                                                                          \
    __asm__("vldmia %8, {s16-s23}"                                                           \
            : "=t"(w0), "=t"(w1), "=t"(w2), "=t"(w3), "=t"(w4), "=t"(w5), "=t"(w6), "=t"(w7) \
            : "r"(p), "m"(*(const float(*)[8])(p)))

/* The weights of one input (w0..w7 in s16-s23, what QP_VLDM8 loads) and the first eight
 * accumulators (a0..a7 in s0-s7, what the block VLDM/VSTM move). */
#define QP_VFP_LOCALS                                                                        \
    register float w0 __asm__("s16"), w1 __asm__("s17"), w2 __asm__("s18");                  \
    register float w3 __asm__("s19"), w4 __asm__("s20"), w5 __asm__("s21");                  \
    register float w6 __asm__("s22"), w7 __asm__("s23");                                     \
    register float a0 __asm__("s0"), a1 __asm__("s1"), a2 __asm__("s2"), a3 __asm__("s3");   \
    register float a4 __asm__("s4"), a5 __asm__("s5"), a6 __asm__("s6"), a7 __asm__("s7")

/* b_i = b_i + x w_i for the eight weights just loaded into w0..w7 (s16-s23), in order. Size
 * builds (-Os) let GCC fuse each pair into one VMLA (ARMv7-M's VMLA is not fused: it rounds
 * the product, the same bits as VMUL then VADD): 8 instructions, 24 Cortex-M4 cycles. Speed
 * builds form the eight products first, in place, then the eight sums: 16 instructions, 16
 * cycles, and no add reads the product made just before it (the FPU's result stall). The
 * empty asm only keeps GCC from fusing the pairs back into VMLA. */
#if defined(__OPTIMIZE_SIZE__)
#define QP_MLA8(x, b0, b1, b2, b3, b4, b5, b6, b7)                                           \
    ((b0) = (b0) + (x) * w0, (b1) = (b1) + (x) * w1, (b2) = (b2) + (x) * w2,                \
     (b3) = (b3) + (x) * w3, (b4) = (b4) + (x) * w4, (b5) = (b5) + (x) * w5,                \
     (b6) = (b6) + (x) * w6, (b7) = (b7) + (x) * w7)
#else
#define QP_MLA8(x, b0, b1, b2, b3, b4, b5, b6, b7)                                           \
    do {                                                                                     \
        w0 = (x) * w0, w1 = (x) * w1, w2 = (x) * w2, w3 = (x) * w3;                          \
        w4 = (x) * w4, w5 = (x) * w5, w6 = (x) * w6, w7 = (x) * w7;                          \
        __asm__("" : "+t"(w0), "+t"(w1), "+t"(w2), "+t"(w3), "+t"(w4), "+t"(w5), "+t"(w6),   \
                "+t"(w7));                                                                   \
        (b0) = (b0) + w0, (b1) = (b1) + w1, (b2) = (b2) + w2, (b3) = (b3) + w3;              \
        (b4) = (b4) + w4, (b5) = (b5) + w5, (b6) = (b6) + w6, (b7) = (b7) + w7;              \
    } while (0)
#endif

static void qp_dense_16(const float *x, size_t n_in, const float *w, size_t ld, float *y)
{
    QP_VFP_LOCALS;
    register float a8 __asm__("s8"), a9 __asm__("s9"), a10 __asm__("s10");
    register float a11 __asm__("s11"), a12 __asm__("s12"), a13 __asm__("s13");
    register float a14 __asm__("s14"), a15 __asm__("s15");
    const float *end = x + n_in;
    __asm__("vldmia %16, {s0-s15}"
            : "=t"(a0), "=t"(a1), "=t"(a2), "=t"(a3), "=t"(a4), "=t"(a5), "=t"(a6), "=t"(a7),
              "=t"(a8), "=t"(a9), "=t"(a10), "=t"(a11), "=t"(a12), "=t"(a13), "=t"(a14),
              "=t"(a15)
            : "r"(y), "m"(*(const float(*)[16])y));
    while (x != end) {
        const float xk = *x++;
        QP_VLDM8(w);
        QP_MLA8(xk, a0, a1, a2, a3, a4, a5, a6, a7);
        QP_VLDM8(w + 8);
        QP_MLA8(xk, a8, a9, a10, a11, a12, a13, a14, a15);
        w += ld;
    }
    __asm__("vstmia %17, {s0-s15}"
            : "=m"(*(float(*)[16])y)
            : "t"(a0), "t"(a1), "t"(a2), "t"(a3), "t"(a4), "t"(a5), "t"(a6), "t"(a7), "t"(a8),
              "t"(a9), "t"(a10), "t"(a11), "t"(a12), "t"(a13), "t"(a14), "t"(a15), "r"(y));
}

static void qp_dense_8(const float *x, size_t n_in, const float *w, size_t ld, float *y)
{
    QP_VFP_LOCALS;
    const float *end = x + n_in;
    __asm__("vldmia %8, {s0-s7}"
            : "=t"(a0), "=t"(a1), "=t"(a2), "=t"(a3), "=t"(a4), "=t"(a5), "=t"(a6), "=t"(a7)
            : "r"(y), "m"(*(const float(*)[8])y));
    while (x != end) {
        const float xk = *x++;
        QP_VLDM8(w);
        QP_MLA8(xk, a0, a1, a2, a3, a4, a5, a6, a7);
        w += ld;
    }
    __asm__("vstmia %9, {s0-s7}"
            : "=m"(*(float(*)[8])y)
            : "t"(a0), "t"(a1), "t"(a2), "t"(a3), "t"(a4), "t"(a5), "t"(a6), "t"(a7), "r"(y));
}
#endif

#ifndef QP_DENSE_VLDM
static void qp_dense_4(const float *x, size_t n_in, const float *w, size_t ld, float *y)
{
    float a0 = y[0], a1 = y[1], a2 = y[2], a3 = y[3];
    const float *end = x + n_in;
    while (x != end) {
        const float xk = *x++;
        a0 = a0 + xk * w[0];
        a1 = a1 + xk * w[1];
        a2 = a2 + xk * w[2];
        a3 = a3 + xk * w[3];
        w += ld;
    }
    y[0] = a0, y[1] = a1, y[2] = a2, y[3] = a3;
}
#endif

static void qp_dense_1(const float *x, size_t n_in, const float *w, size_t ld, float *y)
{
    float a0 = y[0];
    const float *end = x + n_in;
    while (x != end) {
        a0 = a0 + *x++ * w[0];
        w += ld;
    }
    y[0] = a0;
}

static void qp_dense_run(const float *x, size_t n_in, const float *w_t, size_t ld,
                         size_t n_out, int accumulate, float *y)
{
    size_t j = 0;
    if (!accumulate) {
        qp_dense_zero(y, n_out);
    }
#ifdef QP_DENSE_VLDM
    for (; n_out - j >= 16; j += 16) {
        qp_dense_16(x, n_in, w_t + j, ld, y + j);
    }
    if (n_out - j >= 8) {
        qp_dense_8(x, n_in, w_t + j, ld, y + j);
        j += 8;
    }
#else
    for (; n_out - j >= 4; j += 4) {
        qp_dense_4(x, n_in, w_t + j, ld, y + j);
    }
#endif
    for (; j < n_out; ++j) {
        qp_dense_1(x, n_in, w_t + j, ld, y + j);
    }
}
#endif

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
