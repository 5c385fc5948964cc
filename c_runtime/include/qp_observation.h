/* qp_observation.h - build the policy's observation from a MAVLink-style vehicle state.
 *
 * The contract (sim/contract.py) defines the QP_OBSERVATION_DIM observations in the simulator's frames:
 * world ENU (x east, y north, z up) and body FLU (x forward, y left, z up). MAVLink carries
 * LOCAL_NED positions and body-FRD attitude, velocity and rates (ODOMETRY, #331). This file is
 * the one place on the C side where those frames are converted.
 *
 * Every float operation here is mirrored, in the same order, by the numpy reference
 * (export/reference_observation.py), so C and Python agree bit for bit.
 */
#ifndef QP_OBSERVATION_H
#define QP_OBSERVATION_H

/* Dimensions, field offsets, saturation radius, integral band and clamp: generated. */
#include "qp_contract.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    float pos_ned[3];   /* position, LOCAL_NED, m (ODOMETRY x, y, z) */
    float q_wxyz[4];    /* attitude, body FRD -> LOCAL_NED, (w, x, y, z) (ODOMETRY q) */
    float vel_frd[3];   /* linear velocity, body FRD, m/s (ODOMETRY vx, vy, vz) */
    float rates_frd[3]; /* angular rates, body FRD, rad/s (ODOMETRY rollspeed, pitchspeed, yawspeed) */
} qp_state;

#define QP_OBS_OK 0
#define QP_OBS_NONFINITE_INPUT 1  /* a state or target value is inf or NaN */
#define QP_OBS_NONFINITE_RESULT 2 /* finite but so large that an observation overflowed */

/* Fills obs[] in contract order. Returns QP_OBS_OK, or a non-zero status (obs untouched)
 * when any input is non-finite or a result overflows. */
int qp_build_observation(const qp_state *state, const float target_ned[3],
                         float obs[QP_OBSERVATION_DIM]);

/* The "integral" observation layout appends the error integral (sim/contract.py
 * INTEGRAL_FIELD) at QP_FIELD_POS_ERROR_INTEGRAL_OFFSET. The caller keeps the integrator state
 * (zero at start) and advances it once per state acted on. Conditional integration: a
 * component far from the target (beyond QP_INTEGRAL_BAND_M) holds its integral, so a long
 * approach winds nothing up; sim/contract.py INTEGRAL_BAND_M says why. */

/* integral[i] = clamp(integral[i] + (|pos_error[i]| <= band ? pos_error[i] * dt : 0), -limit,
 * +limit), in that order (mirrored by sim.observation.integrate_error). */
void qp_integrate_error(float integral[QP_INTEGRAL_DIM], const float pos_error[QP_INTEGRAL_DIM],
                        float dt);

#ifdef __cplusplus
}
#endif

#endif /* QP_OBSERVATION_H */
