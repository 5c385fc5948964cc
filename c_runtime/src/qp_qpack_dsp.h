/* qp_qpack_dsp.h - the assembly shared by the DSP packed dense kernels (qp_qdense_s8_dsp.c,
 * qp_qdense_s16s8_dsp.c; QP_QPACK == 3): their frame at sp and the requantisation of a group
 * of four outputs. Both kernels are naked functions (AAPCS: x, n_in, w, bias in r0..r3,
 * mult, shift, n_out, table, y on the stack) whose loops take all 14 registers, so what the
 * loops do not touch lives in this frame:
 *   [sp] C = 2^(t-1) + 128 2^t, [sp, 4] t = shift - 32, [sp, 8] table, [sp, 12] y (the next
 *   group's outputs), [sp, 16] bias, [sp, 20] mult (the next group's), [sp, 24] y + n_out,
 *   [sp, 28..] the kernel's own.
 *
 * Requantisation and table, per output: index = (C + floor(acc mult / 2^32)) >> t (one
 * SMMLA, one shift), table[USAT(index, 8)]. Nested floor divisions compose, so index =
 * floor((acc mult + 2^(s-1)) / 2^s) + 128 with s = 32 + t: round half up of acc mult / 2^s,
 * plus 128. Half away from zero (qp_round_shift, the specification) differs from it only
 * at a tie, acc mult = (k + 1/2) 2^s with acc < 0, which needs 2^(31+t-v) to divide acc, v
 * the number of trailing zero bits of mult: the generator packs a layer for these kernels
 * only where 2^(31+t-v) exceeds every neuron's bound on |acc| (export/codegen/qpack.py,
 * ties_unreachable), so no tie is reachable and the two agree. |floor(acc mult / 2^32)| <
 * 2^30 and C < 2^23 (t <= 15), so the sum cannot wrap. */
#ifndef QP_QPACK_DSP_H
#define QP_QPACK_DSP_H

/* The parameters of a naked function are read by its assembly, never by name. */
#define QP_ARG __attribute__((unused))

/* Entry: saves r4..r11 and lr, makes the frame (frame: its size, args: the stack arguments'
 * offset from sp then, frame + 36; strings) and fills its first seven words from the
 * arguments. Keeps r0, r1, r3 (bias, stored) and w in r11; uses r4..r10. */
#define QP_PK_ENTER(frame, args)                                                           \
    "push {r4, r5, r6, r7, r8, r9, r10, r11, lr}\n\t"                                      \
    "sub sp, sp, #" frame "\n\t"                                                           \
    "mov r11, r2\n\t"                                                                      \
    "add r9, sp, #" args "\n\t"                                                            \
    "ldmia r9, {r4, r5, r6, r7, r8}\n\t"  /* mult, shift, n_out, table, y */               \
    "sub r5, r5, #32\n\t"                                                                  \
    "sub r9, r5, #1\n\t"                                                                   \
    "mov r10, #257\n\t"                                                                    \
    "lsl r10, r10, r9\n\t"                                                                 \
    "add r6, r6, r8\n\t"                                                                   \
    "strd r10, r5, [sp]\n\t"                                                               \
    "strd r7, r8, [sp, #8]\n\t"                                                            \
    "strd r3, r4, [sp, #16]\n\t"                                                           \
    "str r6, [sp, #24]\n\t"

#define QP_PK_RETURN(frame)                                                                \
    "add sp, sp, #" frame "\n\t"                                                           \
    "pop {r4, r5, r6, r7, r8, r9, r10, r11, pc}"

/* The sums of outputs 4g .. 4g+3 in r3 .. r6 -> y[4g .. 4g+3]; then compares y with its end
 * (the caller branches back while they differ). Keeps r1 and r2; uses r0, r3 .. r12, lr. */
#define QP_PK_REQUANT4                                                                     \
    "ldr lr, [sp, #20]\n\t"                                                                \
    "ldmia lr!, {r9, r10, r11, r12}\n\t"                                                   \
    "str lr, [sp, #20]\n\t"                                                                \
    "ldmia sp, {r0, r7, r8, lr}\n\t"      /* C, t, table, y */                             \
    "smmla r3, r3, r9, r0\n\t"                                                             \
    "smmla r4, r4, r10, r0\n\t"                                                            \
    "smmla r5, r5, r11, r0\n\t"                                                            \
    "smmla r6, r6, r12, r0\n\t"                                                            \
    "asr r3, r3, r7\n\t"                                                                   \
    "asr r4, r4, r7\n\t"                                                                   \
    "asr r5, r5, r7\n\t"                                                                   \
    "asr r6, r6, r7\n\t"                                                                   \
    "usat r3, #8, r3\n\t"                                                                  \
    "usat r4, #8, r4\n\t"                                                                  \
    "usat r5, #8, r5\n\t"                                                                  \
    "usat r6, #8, r6\n\t"                                                                  \
    "ldrsb r3, [r8, r3]\n\t"                                                               \
    "ldrsb r4, [r8, r4]\n\t"                                                               \
    "ldrsb r5, [r8, r5]\n\t"                                                               \
    "ldrsb r6, [r8, r6]\n\t"                                                               \
    "strb r3, [lr], #1\n\t"                                                                \
    "strb r4, [lr], #1\n\t"                                                                \
    "strb r5, [lr], #1\n\t"                                                                \
    "strb r6, [lr], #1\n\t"                                                                \
    "str lr, [sp, #12]\n\t"                                                                \
    "ldr r0, [sp, #24]\n\t"                                                                \
    "cmp lr, r0\n\t"

#endif /* QP_QPACK_DSP_H */
