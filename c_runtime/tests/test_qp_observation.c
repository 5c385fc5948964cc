/* test_qp_observation.c - frames (NED/FRD -> ENU/FLU), saturation, guard on non-finite input. */
#include "qp_observation.h"
#include "qp_test.h"

int main(void)
{
    /* Level, nose north (identity FRD -> NED), 1 m north and 2 m east of the target's
     * projection, moving forward at 1 m/s, yawing right (FRD z down) at 0.5 rad/s. */
    qp_state s = {{1.0f, 2.0f, -1.0f}, {1.0f, 0.0f, 0.0f, 0.0f}, {1.0f, 0.0f, 0.0f},
                  {0.0f, 0.0f, 0.5f}};
    const float target[3] = {0.0f, 0.0f, -2.0f};
    /* R_ENU<-FLU for nose north: body x -> north (ENU y), body y (left) -> west (-x). */
    const float rot[9] = {0.0f, -1.0f, 0.0f, 1.0f, 0.0f, 0.0f, 0.0f, 0.0f, 1.0f};
    float obs[QP_OBSERVATION_DIM], before;
    int i;
    QP_CHECK(qp_build_observation(&s, target, obs) == QP_OBS_OK);
    QP_CHECK(obs[0] == -2.0f && obs[1] == -1.0f && obs[2] == 1.0f); /* ENU error */
    for (i = 0; i < 9; ++i) {
        QP_CHECK(obs[3 + i] == rot[i]);
    }
    QP_CHECK(obs[12] == 0.0f && obs[13] == 1.0f && obs[14] == 0.0f); /* north = ENU y */
    QP_CHECK(obs[17] == -0.5f);                                        /* yaw right: -z ENU */
    s.pos_ned[0] = 10.0f; /* 10 m off: scaled onto the saturation sphere */
    QP_CHECK(qp_build_observation(&s, target, obs) == QP_OBS_OK);
    QP_CHECK(fabs(sqrt((double)obs[0] * obs[0] + (double)obs[1] * obs[1] +
                       (double)obs[2] * obs[2]) - QP_POSITION_SATURATION_M) < 1e-6);
    before = obs[5];
    s.q_wxyz[2] = (float)NAN;
    QP_CHECK(qp_build_observation(&s, target, obs) == QP_OBS_NONFINITE_INPUT);
    QP_CHECK(obs[5] == before); /* untouched */
    s.q_wxyz[2] = 0.0f;
    s.vel_frd[0] = 3e38f;
    s.vel_frd[1] = 3e38f;
    s.q_wxyz[3] = 0.5f; /* rotation mixes the huge components: overflow */
    QP_CHECK(qp_build_observation(&s, target, obs) == QP_OBS_NONFINITE_RESULT);
    QP_TEST_END("test_qp_observation");
}
