/* count_main.c - QP_COUNT_RUNS inferences of the policy on one hover observation (target
 * 10 cm above, level, at rest; a foreign model without those fields gets obs[i] = 0.1 i),
 * for the instruction count of cross/count_insns.sh: the difference between two run counts
 * is what the inferences alone execute. */
#include "policy.h"

#ifndef QP_COUNT_RUNS
#error "define QP_COUNT_RUNS"
#endif

int main(void)
{
    float obs[QP_OBS_DIM] = {0.0f};
    float pwm[QP_ACT_DIM];
    int status = 0, i;
#if defined(QP_OBS_POS_ERROR) && defined(QP_OBS_ROTATION)
    obs[QP_OBS_POS_ERROR + 2] = 0.1f;
    obs[QP_OBS_ROTATION + 0] = 1.0f;
    obs[QP_OBS_ROTATION + 4] = 1.0f;
    obs[QP_OBS_ROTATION + 8] = 1.0f;
#else
    for (i = 0; i < QP_OBS_DIM; ++i) {
        obs[i] = 0.1f * (float)i;
    }
#endif
    for (i = 0; i < QP_COUNT_RUNS; ++i) {
        status |= quadpilot_policy(obs, pwm);
    }
    return status;
}
