/* qp_qdense_s8_dsp.c - qp_qdense_s8 (the specification, qp_qdense.c) on Cortex-M with the DSP
 * extension (Cortex-M4, M7, M33): weights packed at export (qp_qkernels.h, "Packed layouts",
 * QP_QPACK == 3), four neurons at a time sharing each input load, two of them per halfword.
 * A weight halfword holds v = 256 w_hi + w_lo for two neurons at one input; SMLAD of the raw
 * word with two inputs adds 256 (w_hi x) + w_lo x, SMLAD of its SXTB16 (the sign-extended low
 * bytes) adds w_lo x: 4 products per weight word in one SXTB16 and two SMLADs. So 256 (bias
 * + sum_hi) = raw - low exactly, and an arithmetic shift by 8 gives the high neuron's sum.
 * Exact: the generator packs a layer only where 256 (|bias| + sum |w_hi| 127) <= INT32_MAX
 * for every high neuron (the low ones keep the usual bound), so the raw sum is 256 sum_hi +
 * sum_lo modulo 2^32 (SMLAD wraps; only the difference is read, and it fits int32).
 * Integer addition is associative, so the order of the products is free. The input is
 * sign-extended to halfword pairs once per layer (x[4i], x[4i+2] and x[4i+1], x[4i+3]: the
 * layout pairs the weights to match). The activation is applied on the way: per output one
 * SMMLA, one shift, USAT and the table load (QP_PK_REQUANT4, qp_qpack_dsp.h).
 *
 * The whole kernel is one assembly function: GCC 12 keeps neither the four accumulators nor
 * the pointers in registers here (measured 25 instructions per 16 products at -O2, spills at
 * -Os), and with the loop alone in assembly the requantisation around it still reloaded its
 * constants from the stack (79 instructions a group of four, 40 here). All 14 registers
 * hold the loop; the rest lives in a frame at sp (QP_PK_* offsets below). Per input quad 16
 * products in 14 instructions, four quads a loop pass (a group enters it n_in / 4 mod 4 quads
 * before the end of the first pass). */
#include "qp_numerics.h"

#include "qp_qkernels.h"
#include "qp_qpack_dsp.h"

#if QP_QPACK == 3
/* Frame (qp_qpack_dsp.h): the shared words, at [sp, 28] the loop's entry, then the spread
 * input xs[QP_QPACK_MAX_IN / 2]; above it the 9 saved registers and the stack arguments. */
#define QP_PK_XS "32"
#define QP_PK_FRAME "160" /* 32 + 4 QP_QPACK_MAX_IN / 2 */
#define QP_PK_ARGS "196"  /* frame + 9 saved registers */

/* The four neurons of pair A (r3 low, r4 raw) and pair B (r5 low, r6 raw) at one input quad:
 * r7, r8 the spread inputs, r9..r12 the words A0, A1, B0, B1. */
#define QP_S8_QUAD                                                                         \
    "ldrd r7, r8, [r0], #8\n\t"                                                            \
    "ldmia r1!, {r9, r10, r11, r12}\n\t"                                                   \
    "smlad r4, r9, r7, r4\n\t"                                                             \
    "sxtb16 r9, r9\n\t"                                                                    \
    "smlad r3, r9, r7, r3\n\t"                                                             \
    "smlad r4, r10, r8, r4\n\t"                                                            \
    "sxtb16 r10, r10\n\t"                                                                  \
    "smlad r3, r10, r8, r3\n\t"                                                            \
    "smlad r6, r11, r7, r6\n\t"                                                            \
    "sxtb16 r11, r11\n\t"                                                                  \
    "smlad r5, r11, r7, r5\n\t"                                                            \
    "smlad r6, r12, r8, r6\n\t"                                                            \
    "sxtb16 r12, r12\n\t"                                                                  \
    "smlad r5, r12, r8, r5\n\t"

__attribute__((naked)) void qp_qdense_s8_pk(QP_ARG const int8_t *x, QP_ARG size_t n_in,
                                            QP_ARG const uint32_t *w, QP_ARG const int32_t *bias,
                                            QP_ARG const int32_t *mult, QP_ARG unsigned shift,
                                            QP_ARG size_t n_out, QP_ARG const int8_t *table,
                                            QP_ARG int8_t *y)
{
    __asm__(
        QP_PK_ENTER(QP_PK_FRAME, QP_PK_ARGS)
        /* spread: xs[2i] = sxtb16(x4), xs[2i+1] = sxtb16(x4 ror 8), an odd quad first */
        "add r4, sp, #" QP_PK_XS "\n\t"
        "lsrs r5, r1, #2\n\t"
        "add r2, r4, r5, lsl #3\n\t"               /* r2: the end of xs from here on */
        /* [sp, 28]: where a group enters the loop of four quads, (-nq mod 4) bodies of 56
         * bytes in, with the Thumb bit (LDR PC branches to it) */
        "rsb r6, r5, #0\n\t"
        "and r6, r6, #3\n\t"
        "lsl r7, r6, #6\n\t"
        "sub r6, r7, r6, lsl #3\n\t"
        ".Lqp_s8_here:\n\t"                      /* MOV reads PC as its address + 4, */
        "mov r7, pc\n\t"                          /* not word-aligned as ADR would */
        "add r6, r6, r7\n\t"
        "add r6, r6, #(.Lqp_s8_quads - .Lqp_s8_here - 4)\n\t"
        "orr r6, r6, #1\n\t"
        "str r6, [sp, #28]\n\t"
        "ands r5, r5, #1\n\t"
        "beq 2f\n\t"
        "ldr r7, [r0], #4\n\t"
        "sxtb16 r6, r7\n\t"
        "sxtb16 r7, r7, ror #8\n\t"
        "strd r6, r7, [r4], #8\n\t"
        "2:\n\t"
        "cmp r4, r2\n\t"
        "beq 4f\n\t"
        "3:\n\t"
        "ldr r7, [r0], #4\n\t"                     /* LDR: x need not be word-aligned */
        "ldr r9, [r0], #4\n\t"
        "sxtb16 r6, r7\n\t"
        "sxtb16 r7, r7, ror #8\n\t"
        "sxtb16 r8, r9\n\t"
        "sxtb16 r9, r9, ror #8\n\t"
        "stmia r4!, {r6, r7, r8, r9}\n\t"
        "cmp r4, r2\n\t"
        "bne 3b\n\t"
        "4:\n\t"
        "mov r1, r11\n\t"                          /* r1: the weights from here on */
        /* a group of four: the raw sums start at bias_lo + 256 bias_hi */
        "5:\n\t"
        "ldr lr, [sp, #16]\n\t"
        "ldmia lr!, {r3, r4, r5, r6}\n\t"
        "str lr, [sp, #16]\n\t"
        "add r4, r3, r4, lsl #8\n\t"
        "add r6, r5, r6, lsl #8\n\t"
        "add r0, sp, #" QP_PK_XS "\n\t"
        "ldr pc, [sp, #28]\n\t"
        ".Lqp_s8_quads:\n\t"
        QP_S8_QUAD
        ".Lqp_s8_quad1:\n\t"
        QP_S8_QUAD
        QP_S8_QUAD
        QP_S8_QUAD
        ".if .Lqp_s8_quad1 - .Lqp_s8_quads != 56\n\t"  /* the entry arithmetic above */
        ".error \"qp_qdense_s8_pk: a quad body is not 56 bytes\"\n\t"
        ".endif\n\t"
        "cmp r0, r2\n\t"
        "bne .Lqp_s8_quads\n\t"
        "sub r4, r4, r3\n\t"                       /* 256 (bias + sum) of the high neurons */
        "sub r6, r6, r5\n\t"
        "asr r4, r4, #8\n\t"
        "asr r6, r6, #8\n\t"
        QP_PK_REQUANT4
        "bne 5b\n\t"
        QP_PK_RETURN(QP_PK_FRAME));
}
#else
typedef int qp_qdense_s8_dsp_unused; /* ISO C: a translation unit declares something */
#endif
