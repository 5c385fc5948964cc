/* qp_batch.c - batch entry for the ctypes binding (c_runtime/ctypes_policy.py): one call runs
 * quadpilot_policy over n rows, so Python pays the foreign-call cost once per batch. */
#include <stddef.h>

#include "policy.h"

int qp_policy_batch(const float *obs, float *pwm, int *status, size_t n);

int qp_policy_batch(const float *obs, float *pwm, int *status, size_t n)
{
    size_t i;
    int worst = QP_STATUS_OK;
    for (i = 0; i < n; ++i) {
        status[i] = quadpilot_policy(obs + i * QP_OBS_DIM, pwm + i * QP_ACT_DIM);
        worst = status[i] > worst ? status[i] : worst;
    }
    return worst;
}
