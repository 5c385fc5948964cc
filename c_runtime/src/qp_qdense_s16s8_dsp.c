/* qp_qdense_s16s8_dsp.c - qp_qdense_s16_s8 (the specification, qp_qdense_s16s8.c: int16
 * inputs, int8 weights and outputs) on Cortex-M with the DSP extension: weights packed at
 * export (qp_qkernels.h, "Packed layouts", QP_QPACK 1) so that SXTB16 and SXTB16 ROR #8 of a
 * weight word give the halfword pairs w[k], w[k+1] and w[k+2], w[k+3] that match the input
 * words x[k], x[k+1] and x[k+2], x[k+3] as they lie in memory: no re-packing at run time.
 * Four neurons at a time share each input load; 4 products per weight word, two SXTB16 and two
 * SMLADs. The generator's bound |bias| + sum |w| QP_Q16_MAX <= INT32_MAX holds for every
 * partial sum in any order, so the result equals the plain loop's. The activation is
 * applied on the way (QP_PK_REQUANT4, qp_qpack_dsp.h).
 *
 * One assembly function, as qp_qdense_s8_dsp.c and for the same reason (GCC 12 kept neither
 * the accumulators nor the pointers in registers: 4,036 instructions for this 18-input layer
 * of 64 neurons at -O2, 4,866 at -Os; with the loop alone in assembly 2,774, the
 * requantisation reloading its constants from the stack). Per input quad 16 products in 21
 * instructions (LDR for the inputs: they may be only halfword-aligned, which LDRD and LDM do
 * not allow). */
#include "qp_numerics.h"

#include "qp_qkernels.h"
#include "qp_qpack_dsp.h"

#if QP_QPACK == 1
/* Frame (qp_qpack_dsp.h): the shared words, [sp, 28] x, [sp, 32] n_in & 3. */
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
        "push {r4, r5, r6, r7, r8, r9, r10, r11, lr}\n\t"
        "sub sp, sp, #" QP_PK_FRAME "\n\t"
        "mov r11, r2\n\t"                          /* w */
        QP_PK_FRAME_SETUP(QP_PK_ARGS)
        "str r0, [sp, #28]\n\t"
        "bic r2, r1, #3\n\t"
        "add r2, r0, r2, lsl #1\n\t"               /* r2: the end of the input quads */
        "and r4, r1, #3\n\t"
        "str r4, [sp, #32]\n\t"
        "mov r1, r11\n\t"                          /* r1: the weights */
        /* a group of four neurons, sums in r3 .. r6 from the bias */
        "5:\n\t"
        "ldr lr, [sp, #16]\n\t"
        "ldmia lr!, {r3, r4, r5, r6}\n\t"
        "str lr, [sp, #16]\n\t"
        "ldr r0, [sp, #28]\n\t"
        "cmp r0, r2\n\t"
        "beq 7f\n\t"
        "6:\n\t"                                   /* r7 = x[k], x[k+1]; r8 = x[k+2], x[k+3] */
        "ldr r7, [r0], #4\n\t"
        "ldr r8, [r0], #4\n\t"
        "ldmia r1!, {r9, r10, r11, r12}\n\t"
        "sxtb16 lr, r9, ror #8\n\t"
        "smlad r3, lr, r8, r3\n\t"
        "sxtb16 r9, r9\n\t"
        "smlad r3, r9, r7, r3\n\t"
        "sxtb16 lr, r10, ror #8\n\t"
        "smlad r4, lr, r8, r4\n\t"
        "sxtb16 r10, r10\n\t"
        "smlad r4, r10, r7, r4\n\t"
        "sxtb16 lr, r11, ror #8\n\t"
        "smlad r5, lr, r8, r5\n\t"
        "sxtb16 r11, r11\n\t"
        "smlad r5, r11, r7, r5\n\t"
        "sxtb16 lr, r12, ror #8\n\t"
        "smlad r6, lr, r8, r6\n\t"
        "sxtb16 r12, r12\n\t"
        "smlad r6, r12, r7, r6\n\t"
        "cmp r0, r2\n\t"
        "bne 6b\n\t"
        "7:\n\t"                                   /* C: two more inputs; N: one more */
        "ldr r7, [sp, #32]\n\t"
        "lsls r7, r7, #31\n\t"
        "bcc 8f\n\t"
        "ldr r8, [r0], #4\n\t"
        "ldmia r1!, {r9, r10}\n\t"
        "sxtb16 r11, r9, ror #8\n\t"
        "sxtb16 r9, r9\n\t"
        "smlad r3, r9, r8, r3\n\t"
        "smlad r4, r11, r8, r4\n\t"
        "sxtb16 r11, r10, ror #8\n\t"
        "sxtb16 r10, r10\n\t"
        "smlad r5, r10, r8, r5\n\t"
        "smlad r6, r11, r8, r6\n\t"
        "8:\n\t"
        "bpl 9f\n\t"
        "ldrsh r8, [r0]\n\t"
        "ldr r9, [r1], #4\n\t"
        "sxtb r10, r9\n\t"
        "mla r3, r10, r8, r3\n\t"
        "sxtb r10, r9, ror #8\n\t"
        "mla r4, r10, r8, r4\n\t"
        "sxtb r10, r9, ror #16\n\t"
        "mla r5, r10, r8, r5\n\t"
        "sxtb r10, r9, ror #24\n\t"
        "mla r6, r10, r8, r6\n\t"
        "9:\n\t"
        QP_PK_REQUANT4
        "bne 5b\n\t"
        "add sp, sp, #" QP_PK_FRAME "\n\t"
        "pop {r4, r5, r6, r7, r8, r9, r10, r11, pc}");
}
#else
typedef int qp_qdense_s16s8_dsp_unused; /* ISO C: a translation unit declares something */
#endif
