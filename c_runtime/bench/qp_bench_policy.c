/* qp_bench_policy.c - per-call latency of quadpilot_policy(), for bench/c_inference.py.
 *
 * Cycles through QP_BENCH_INPUTS fixed pseudo-random observations (so branch predictors and
 * caches see a realistic mix) and prints one JSON object: the median over QP_BENCH_RUNS runs
 * of the mean time per call, in nanoseconds. */
#define _POSIX_C_SOURCE 199309L
#include <stdint.h>
#include <stdio.h>
#include <time.h>

#include "policy.h"

#define QP_BENCH_INPUTS 256
#define QP_BENCH_CALLS 20000
#define QP_BENCH_RUNS 21
#define QP_LCG_MUL 1664525u
#define QP_LCG_ADD 1013904223u

static double qp_now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t); /* CPU time: excludes preemption by other jobs */
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

static void qp_sort(double *v, int n)
{
    int i, j;
    for (i = 1; i < n; ++i) {
        const double key = v[i];
        for (j = i - 1; j >= 0 && v[j] > key; --j) {
            v[j + 1] = v[j];
        }
        v[j + 1] = key;
    }
}

int main(void)
{
    static float obs[QP_BENCH_INPUTS][QP_OBS_DIM];
    float pwm[QP_ACT_DIM];
    double runs[QP_BENCH_RUNS];
    volatile float sink = 0.0f;
    uint32_t state = 1u;
    int i, j, r;
    for (i = 0; i < QP_BENCH_INPUTS; ++i) {
        for (j = 0; j < QP_OBS_DIM; ++j) {
            state = state * QP_LCG_MUL + QP_LCG_ADD;
            obs[i][j] = (float)(state >> 8) / 16777216.0f * 4.0f - 2.0f;
        }
    }
    for (r = 0; r < QP_BENCH_RUNS; ++r) {
        const double t0 = qp_now_ns();
        for (i = 0; i < QP_BENCH_CALLS; ++i) {
            (void)quadpilot_policy(obs[i % QP_BENCH_INPUTS], pwm);
            sink += pwm[0];
        }
        runs[r] = (qp_now_ns() - t0) / QP_BENCH_CALLS;
    }
    qp_sort(runs, QP_BENCH_RUNS);
    printf("{\"median_ns\": %.1f, \"min_ns\": %.1f, \"sink\": %g}\n", runs[QP_BENCH_RUNS / 2],
           runs[0], (double)sink);
    return 0;
}
