/* qp_numerics.h - IEEE-754 float32 semantics as the reference assumes them, whatever the flags.
 *
 * Every c_runtime source and every generated policy .c includes this header first. The C
 * output equals the numpy reference bit for bit only if each float operation is rounded as
 * written: no fused multiply-add (contraction), no reassociation, no x / y -> x * (1 / y),
 * no -0 -> +0, no excess precision. Firmware builds pass flags that allow exactly those
 * (GCC's GNU modes default to -ffp-contract=fast; PX4 adds -freciprocal-math
 * -fno-signed-zeros -fno-trapping-math; see c_runtime/README.md, "Numerics guard"), so the
 * sources do not rely on the command line:
 *
 * - GCC (and arm-none-eabi-gcc, riscv-gcc): `#pragma GCC optimize` switches contraction and
 *   every value-changing math option off for the rest of the file. It overrides the command
 *   line (checked at -O0/-O2/-O3/-Os on GCC 12); GCC then withdraws the macros it defines
 *   for those options, which the checks below verify, so a GCC that ignored the pragma stops
 *   with an #error naming the flag.
 * - Clang: `#pragma float_control(precise, on)` clears reassociation, reciprocal, signed-zero
 *   and finite-math relaxations (it leaves contraction "on"), then `fp contract(off)`. Not
 *   guarded: clang's -ffp-contract=fast (unlike =on and =fast-honor-pragmas) fuses in the back
 *   end past every pragma (clang 14) and no macro reveals it, so on a target with FMA (x86
 *   with -mfma or -march=native, AArch64, RISC-V F) that one flag still changes bits. Cortex-M
 *   clang does not fuse under it (checked for -mcpu=cortex-m4).
 * - -ffast-math (-Ofast) is an #error on both: it also links start-up code that flushes
 *   subnormals to zero, which no pragma undoes.
 * - Excess precision (x87 without -mfpmath=sse) is an #error: every operation would be
 *   rounded to a wider format first.
 * - Any other compiler is an #error: it cannot be guarded from here. If you have checked
 *   its flags yourself (make -C c_runtime cross, or tests/test_numerics_guard.py), define
 *   QP_NUMERICS_UNGUARDED_COMPILER to build anyway.
 *
 * Not guarded (run-time state, not compile-time): the FPU's flush-to-zero and rounding mode
 * (Cortex-M FPSCR.FZ/RMode, x86 MXCSR) must be at their reset values, round to nearest with
 * subnormals.
 */
#ifndef QP_NUMERICS_H
#define QP_NUMERICS_H

#if defined(__FAST_MATH__)
#error "quadpilot: -ffast-math (or -Ofast) changes float results; drop it for these files"
#endif

#if defined(__FLT_EVAL_METHOD__) && __FLT_EVAL_METHOD__ != 0
#error "quadpilot: excess precision (FLT_EVAL_METHOD != 0, x87): use -msse2 -mfpmath=sse"
#endif

#if defined(__clang__)
#if __clang_major__ < 11
#error "quadpilot: clang < 11 lacks #pragma float_control: float semantics unguarded"
#endif
#pragma float_control(precise, on)
#pragma clang fp contract(off)

#elif defined(__GNUC__) && !defined(__INTEL_COMPILER) && !defined(__ARMCC_VERSION)
#if __GNUC__ < 5
#error "quadpilot: GCC < 5 is not checked: float semantics unguarded"
#endif
/* One pragma: a second one re-defines the macros checked below from the command line (GCC
 * 12), although the code it compiles keeps the options of the first. */
#pragma GCC optimize("fp-contract=off", "no-unsafe-math-optimizations", "no-associative-math", \
                     "no-reciprocal-math", "signed-zeros", "trapping-math", "no-finite-math-only")
#if defined(__RECIPROCAL_MATH__)
#error "quadpilot: -freciprocal-math survived #pragma GCC optimize"
#endif
#if defined(__NO_SIGNED_ZEROS__)
#error "quadpilot: -fno-signed-zeros survived #pragma GCC optimize"
#endif
#if defined(__NO_TRAPPING_MATH__)
#error "quadpilot: -fno-trapping-math survived #pragma GCC optimize"
#endif
#if defined(__ASSOCIATIVE_MATH__)
#error "quadpilot: -fassociative-math survived #pragma GCC optimize"
#endif
#if defined(__FINITE_MATH_ONLY__) && __FINITE_MATH_ONLY__
#error "quadpilot: -ffinite-math-only survived #pragma GCC optimize"
#endif

#elif !defined(QP_NUMERICS_UNGUARDED_COMPILER)
#error "quadpilot: unknown compiler, contraction and fast-math not ruled out (README)"
#endif

#endif /* QP_NUMERICS_H */
