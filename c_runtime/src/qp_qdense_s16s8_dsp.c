/* qp_qdense_s16s8_dsp.c - qp_qdense_s16_s8 (the specification, qp_qdense_s16s8.c: int16
 * inputs, int8 weights and outputs) on Cortex-M with the DSP extension: weights packed at
 * export as int16 pairs (qp_qkernels.h, "Packed layouts", QP_QPACK 3): per group of four
 * neurons and input pair k, k+1 one word a neuron, w[k] in the low half, w[k+1] in the high,
 * so one SMLAD of it with the input word x[k], x[k+1] as it lies in memory adds two products:
 * 16 products in 12 instructions, where int8 weights need an SXTB16 for every two (21). The
 * price is flash: twice the weight bytes of this layer (18 x 64: 1,152 B more; c_runtime/
 * README.md). An odd last input: two words a group, neurons 0 and 1 (2 and 3) in the halves,
 * SMLABB / SMLATB with the input's low half. The generator's bound |bias| + sum |w|
 * QP_Q16_MAX <= INT32_MAX holds for every partial sum in any order, so the result equals the
 * plain loop's. The activation is applied on the way (QP_PK_REQUANT4, qp_qpack_dsp.h).
 *
 * One assembly function, as qp_qdense_s8_dsp.c and for the same reason (GCC 12 kept neither
 * the accumulators nor the pointers in registers: 4,036 instructions for this 18-input layer
 * of 64 neurons at -O2, 4,866 at -Os; with the loop alone in assembly and int8 weights 2,774,
 * the requantisation reloading its constants from the stack). The inputs are read with LDR:
 * they may be only halfword-aligned, which LDRD and LDM do not allow. */
#include "qp_numerics.h"

#include "qp_qkernels.h"
#include "qp_qpack_dsp.h"

#if QP_QPACK == 3
/* Frame (qp_qpack_dsp.h): the shared words, [sp, 28] x, [sp, 32] (n_in / 2) & 1,
 * [sp, 36] n_in & 1. */
#define QP_PK_FRAME "40"
#define QP_PK_ARGS "76" /* frame + 9 saved registers */

__attribute__((naked)) void qp_qdense_s16_s8_pk(QP_ARG const int16_t *x, QP_ARG size_t n_in,
                                                QP_ARG const uint32_t *w,
                                                QP_ARG const int32_t *bias,
                                                QP_ARG const int32_t *mult, QP_ARG unsigned shift,
                                                QP_ARG size_t n_out, QP_ARG const int8_t *table,
                                                QP_ARG int8_t *y)
{
    __asm__(
        QP_PK_ENTER(QP_PK_FRAME, QP_PK_ARGS)
        "str r0, [sp, #28]\n\t"
        "lsrs r4, r1, #1\n\t"
        "add r2, r0, r4, lsl #2\n\t"               /* r2: the end of the input pairs */
        "and r5, r4, #1\n\t"
        "and r6, r1, #1\n\t"
        "strd r5, r6, [sp, #32]\n\t"               /* odd number of pairs; odd n_in */
        "mov r1, r11\n\t"                          /* r1: the weights */
        /* a group of four neurons, sums in r3 .. r6 from the bias */
        "5:\n\t"
        "ldr lr, [sp, #16]\n\t"
        "ldmia lr!, {r3, r4, r5, r6}\n\t"
        "str lr, [sp, #16]\n\t"
        "ldr r0, [sp, #28]\n\t"
        "ldr r7, [sp, #32]\n\t"
        "cbnz r7, 7f\n\t"                          /* an odd pair first */
        "cmp r0, r2\n\t"
        "beq 8f\n\t"
        "6:\n\t"                                   /* per pair x[k], x[k+1]: one word a neuron */
        "ldr r7, [r0], #4\n\t"
        "ldmia r1!, {r9, r10, r11, r12}\n\t"
        "smlad r3, r9, r7, r3\n\t"
        "smlad r4, r10, r7, r4\n\t"
        "smlad r5, r11, r7, r5\n\t"
        "smlad r6, r12, r7, r6\n\t"
        "7:\n\t"
        "ldr r8, [r0], #4\n\t"
        "ldmia r1!, {r9, r10, r11, r12}\n\t"
        "smlad r3, r9, r8, r3\n\t"
        "smlad r4, r10, r8, r4\n\t"
        "smlad r5, r11, r8, r5\n\t"
        "smlad r6, r12, r8, r6\n\t"
        "cmp r0, r2\n\t"
        "bne 6b\n\t"
        "8:\n\t"                                   /* the last input of an odd n_in */
        "ldr r7, [sp, #36]\n\t"
        "cbz r7, 9f\n\t"
        "ldrh r8, [r0]\n\t"
        "ldmia r1!, {r9, r10}\n\t"
        "smlabb r3, r9, r8, r3\n\t"
        "smlatb r4, r9, r8, r4\n\t"
        "smlabb r5, r10, r8, r5\n\t"
        "smlatb r6, r10, r8, r6\n\t"
        "9:\n\t"
        QP_PK_REQUANT4
        "bne 5b\n\t"
        QP_PK_RETURN(QP_PK_FRAME));
}
#else
typedef int qp_qdense_s16s8_dsp_unused; /* ISO C: a translation unit declares something */
#endif
