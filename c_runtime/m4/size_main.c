/* size_main.c - footprint probe for `make size`. Linked three times: with neither, with the
 * policy (QP_SIZE_POLICY) and also with the observation builder (QP_SIZE_OBSERVATION); the
 * differences are what the firmware pays for each, start-up and probe excluded. A quantised
 * policy's integer core is also linked alone (QP_SIZE_POLICY_Q). */
#include "policy.h"
#include "qp_observation.h"

int main(void)
{
    float obs_in[QP_OBS_DIM] = {0.0f};
    int status = (int)obs_in[0];
#if defined(QP_SIZE_POLICY) || defined(QP_SIZE_OBSERVATION)
    float pwm[QP_ACT_DIM];
    status |= quadpilot_policy(obs_in, pwm);
#endif
#if defined(QP_SIZE_POLICY_Q) /* a quantised policy's integer core alone */
    {
        const qp_q_in_t q_in[QP_Q_IN_DIM] = {0};
        qp_q_t q_out[QP_Q_OUT_DIM];
        status |= quadpilot_policy_q(q_in, q_out);
    }
#endif
#if defined(QP_SIZE_OBSERVATION)
    {
        static const qp_state state = {{0.0f, 0.0f, -1.0f}, {1.0f, 0.0f, 0.0f, 0.0f},
                                       {0.0f, 0.0f, 0.0f}, {0.0f, 0.0f, 0.0f}};
        static const float target[3] = {0.0f, 0.0f, -1.0f};
        float obs[QP_OBSERVATION_DIM];
        status |= qp_build_observation(&state, target, obs);
    }
#endif
    return status;
}
