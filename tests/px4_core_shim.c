/* px4_core_shim.c - flat entry points into the generated PX4 module's C for ctypes (tests only).
 * One core instance per loaded library: the tests drive one flight at a time. */
#include <string.h>

#include "qp_px4_core.h"

static qp_px4_core shim_core;

static void shim_state(const float s[13], qp_px4_state *out)
{
    memcpy(out->pos_ned, s, sizeof(out->pos_ned));
    memcpy(out->vel_ned, s + 3, sizeof(out->vel_ned));
    memcpy(out->q_wxyz, s + 6, sizeof(out->q_wxyz));
    memcpy(out->rates_frd, s + 10, sizeof(out->rates_frd));
}

int shim_observation(const float s[13], const float target[3], float obs[QP_OBSERVATION_DIM])
{
    qp_px4_state st;
    shim_state(s, &st);
    return qp_px4_observation(&st, target, obs);
}

void shim_motors(const float act[QP_PX4_MOTORS], float control[QP_PX4_MOTORS])
{
    qp_px4_motors(act, control);
}

void shim_enter(unsigned long long now_us, unsigned failsafe_ms, unsigned setpoint_timeout_ms)
{
    qp_px4_core_enter(&shim_core, now_us, failsafe_ms, setpoint_timeout_ms);
}

int shim_step(const float s[13], unsigned long long state_us, int valid, const float target[3],
              unsigned long long target_us, unsigned long long now_us, float obs[QP_OBS_DIM],
              float act[QP_ACT_DIM], float control[QP_PX4_MOTORS], int *armed)
{
    qp_px4_input in;
    qp_px4_step out;
    memset(&in, 0, sizeof(in));
    shim_state(s, &in.state);
    in.state_us = state_us;
    in.estimate_valid = valid;
    memcpy(in.target_ned, target, sizeof(in.target_ned));
    in.target_us = target_us;
    qp_px4_core_step(&shim_core, &in, now_us, &out);
    memcpy(obs, out.obs, sizeof(out.obs));
    memcpy(act, out.act, sizeof(out.act));
    memcpy(control, out.control, sizeof(out.control));
    *armed = out.armed;
    return out.status;
}
