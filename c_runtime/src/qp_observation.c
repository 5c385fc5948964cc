/* qp_observation.c - MAVLink-style state (NED / body FRD) -> policy observation (ENU / FLU).
 *
 * The one place on the C side where frames are converted. With P the NED -> ENU permutation
 * (swap x and y, negate z) and F = diag(1, -1, -1) the FLU -> FRD flip:
 *   pos_error = saturate(P target_ned - P pos_ned)
 *   rotation  = P R F, R = R_NED<-FRD from the quaternion (rows 0/1 swapped, row 2 and
 *               columns 1, 2 negated: sign flips and moves only, so no rounding)
 *   lin_vel   = P (R vel_frd),  ang_vel = P (R rates_frd)  (= (P R F)(F v), same bits)
 * The quaternion is used as given (no renormalisation), with the standard formula. The
 * operation order is mirrored by export/reference_observation.py. */
#include "qp_numerics.h"
#include "qp_kernels.h"
#include "qp_observation.h"


static int qp_state_finite(const qp_state *s, const float target_ned[3])
{
    return qp_all_finite(s->pos_ned, 3) & qp_all_finite(s->q_wxyz, 4) &
           qp_all_finite(s->vel_frd, 3) & qp_all_finite(s->rates_frd, 3) &
           qp_all_finite(target_ned, 3);
}

/* R_NED<-FRD, row-major, from (w, x, y, z). */
static void qp_quat_to_matrix(const float q[4], float r[9])
{
    const float w = q[0], x = q[1], y = q[2], z = q[3];
    const float xx = x * x, yy = y * y, zz = z * z;
    const float xy = x * y, xz = x * z, yz = y * z;
    const float wx = w * x, wy = w * y, wz = w * z;
    r[0] = 1.0f - 2.0f * (yy + zz);
    r[1] = 2.0f * (xy - wz);
    r[2] = 2.0f * (xz + wy);
    r[3] = 2.0f * (xy + wz);
    r[4] = 1.0f - 2.0f * (xx + zz);
    r[5] = 2.0f * (yz - wx);
    r[6] = 2.0f * (xz - wy);
    r[7] = 2.0f * (yz + wx);
    r[8] = 1.0f - 2.0f * (xx + yy);
}

/* out_enu = P (r v): the NED product, then the axis permutation. */
static void qp_rotate_to_enu(const float r[9], const float v[3], float out_enu[3])
{
    float ned[3];
    int i;
    for (i = 0; i < 3; ++i) {
        ned[i] = (r[3 * i] * v[0] + r[3 * i + 1] * v[1]) + r[3 * i + 2] * v[2];
    }
    out_enu[0] = ned[1];
    out_enu[1] = ned[0];
    out_enu[2] = -ned[2];
}

/* Scale e onto the saturation sphere when longer (sim/observation.saturate_error). */
static void qp_saturate(float e[3])
{
    const float sq = (e[0] * e[0] + e[1] * e[1]) + e[2] * e[2];
    const float norm = qp_sqrtf(sq);
    if (norm > QP_POSITION_SATURATION_M) {
        const float scale = QP_POSITION_SATURATION_M / norm;
        e[0] *= scale;
        e[1] *= scale;
        e[2] *= scale;
    }
}

int qp_build_observation(const qp_state *state, const float target_ned[3],
                         float obs[QP_OBSERVATION_DIM])
{
    /* Row of R_NED<-FRD feeding each ENU row, and the sign of each ENU row / FLU column. */
    static const int qp_ned_row[3] = {1, 0, 2};
    static const float qp_row_sign[3] = {1.0f, 1.0f, -1.0f};
    static const float qp_col_sign[3] = {1.0f, -1.0f, -1.0f};
    float r[9], out[QP_OBSERVATION_DIM];
    float *const e = out + QP_FIELD_POS_ERROR_OFFSET;
    float *const rot = out + QP_FIELD_ROTATION_OFFSET;
    int i, j;
    if (!qp_state_finite(state, target_ned)) {
        return QP_OBS_NONFINITE_INPUT;
    }
    e[0] = target_ned[1] - state->pos_ned[1];
    e[1] = target_ned[0] - state->pos_ned[0];
    e[2] = (-target_ned[2]) - (-state->pos_ned[2]);
    qp_saturate(e);
    qp_quat_to_matrix(state->q_wxyz, r);
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            rot[3 * i + j] = qp_row_sign[i] * qp_col_sign[j] * r[3 * qp_ned_row[i] + j];
        }
    }
    qp_rotate_to_enu(r, state->vel_frd, out + QP_FIELD_LIN_VEL_OFFSET);
    qp_rotate_to_enu(r, state->rates_frd, out + QP_FIELD_ANG_VEL_OFFSET);
    if (!qp_all_finite(out, QP_OBSERVATION_DIM)) {
        return QP_OBS_NONFINITE_RESULT;
    }
    for (i = 0; i < QP_OBSERVATION_DIM; ++i) {
        obs[i] = out[i];
    }
    return QP_OBS_OK;
}
