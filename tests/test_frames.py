"""firmware_sim.frames: sim ENU/FLU state <-> MAVLink ODOMETRY NED/FRD fields."""

from __future__ import annotations

import numpy as np
import pytest

from quadpilot.firmware_sim import frames
from quadpilot.firmware_sim.link import MavEndpoint
from quadpilot.firmware_sim.sitl import odometry_msg
from quadpilot.sim.observation import quaternion_to_rotation
from quadpilot.sim.vec_env import VecQuadEnv
from quadpilot.sim.scenarios import scenario_task


def decoded_state(msg) -> tuple[int, frames.OdometryFields]:
    """The float32 fields of a decoded ODOMETRY message, as the firmware reads them."""
    def f(*xs):
        return np.array(xs, dtype=np.float32)
    return msg.time_usec, frames.OdometryFields(
        f(msg.x, msg.y, msg.z), f(*msg.q), f(msg.vx, msg.vy, msg.vz),
        f(msg.rollspeed, msg.pitchspeed, msg.yawspeed))


def _random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = rng.normal(size=4)
        yield (rng.normal(0, 2, 3), q / np.linalg.norm(q), rng.normal(0, 1, 3), rng.normal(0, 3, 3))


def test_identity_attitude_faces_east_in_ned():
    # Sim body x forward = east, y left = north, z up. In FRD/NED that is a +90 deg yaw.
    o = frames.sim_state_to_odometry([1.0, 2.0, 3.0], [0, 0, 0, 1], [1.0, 0, 0], [0, 0, 1.0])
    np.testing.assert_array_equal(o.pos_ned, np.float32([2.0, 1.0, -3.0]))
    h = np.float32(np.sqrt(0.5))
    np.testing.assert_allclose(o.q_wxyz, [h, 0, 0, h], atol=1e-7)
    np.testing.assert_allclose(o.vel_frd, [1.0, 0, 0], atol=1e-7)    # flying forward
    np.testing.assert_allclose(o.rates_frd, [0, 0, -1.0], atol=1e-7)  # CCW from above = -yaw FRD


def test_facing_north_is_zero_yaw_and_roll_right_is_positive():
    yaw90 = [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)]  # ENU: turned to face north
    o = frames.sim_state_to_odometry([0, 0, 0], yaw90, [0, 0, 0], [0, 0, 0])
    np.testing.assert_allclose(o.q_wxyz, [1, 0, 0, 0], atol=1e-7)
    # Rolled right (right wing down): +a about the forward axis, in FLU as in FRD.
    a = 0.3
    roll_right = [np.sin(a / 2), 0, 0, np.cos(a / 2)]
    o = frames.sim_state_to_odometry([0, 0, 0], roll_right, [0, 0, 0], [0, 0, 0])
    w, x, y, z = o.q_wxyz.astype(np.float64)
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    assert roll == pytest.approx(a, abs=1e-6)


def test_matrix_matches_fixed_frame_change():
    for pos, q, v, w in _random_states(20):
        r_enu = quaternion_to_rotation(q[None])[0].reshape(3, 3)
        r_ned = frames.quat_to_matrix_wxyz(frames.quat_sim_to_ned_frd(q))
        np.testing.assert_allclose(r_ned, frames.ENU_TO_NED @ r_enu @ frames.FLU_TO_FRD, atol=1e-12)


def test_round_trip_within_float32():
    for pos, q, v, w in _random_states(50, seed=1):
        o = frames.sim_state_to_odometry(pos, q, v, w)
        for a in (o.pos_ned, o.q_wxyz, o.vel_frd, o.rates_frd):
            assert a.dtype == np.float32
        p2, q2, v2, w2 = frames.odometry_to_sim_state(o)
        np.testing.assert_allclose(p2, pos, atol=1e-6 * (1 + np.abs(pos).max()))
        assert abs(abs(np.dot(q2, q)) - 1.0) < 1e-6  # same rotation (q and -q)
        np.testing.assert_allclose(v2, v, atol=1e-5)
        np.testing.assert_allclose(w2, w, atol=1e-5)


def test_target_enu_to_ned():
    np.testing.assert_array_equal(frames.target_enu_to_ned([0.5, -1.0, 1.7]),
                                  np.float32([-1.0, 0.5, -1.7]))


def test_what_is_sent_is_what_was_simulated():
    """The ODOMETRY on the wire decodes to the frames of the simulated state, bit for bit."""
    env = VecQuadEnv(1, scenario_task("recovery90"), seed=0, autoreset=False)
    ep = MavEndpoint(1)
    try:
        env.reset(seed=0)
        for k in range(5):
            w = env.world
            o = frames.sim_state_to_odometry(w.position[0], w.quaternion[0], w.lin_vel[0],
                                             w.ang_vel[0])
            t, got = decoded_state(ep.decode(ep.encode(odometry_msg(k + 1, o)))[0])
            assert t == k + 1
            for a, b in ((got.pos_ned, o.pos_ned), (got.q_wxyz, o.q_wxyz),
                         (got.vel_frd, o.vel_frd), (got.rates_frd, o.rates_frd)):
                np.testing.assert_array_equal(a.view(np.uint32), b.view(np.uint32))
            env.step_pwm(np.full((1, 4), 40.0, np.float32))
        assert np.any(got.rates_frd != 0)  # the state moved: not a constant being sent
    finally:
        ep.close()
        env.close()


def test_observation_from_message_equals_sim_observation():
    from quadpilot.export.reference_observation import build_observation_from_state
    for scenario in ("recovery90", "step", "sine"):
        env = VecQuadEnv(1, scenario_task(scenario, 1.5), seed=0, autoreset=False)
        try:
            obs = env.reset(seed=0)
            for _ in range(15):
                w = env.world
                o = frames.sim_state_to_odometry(w.position[0], w.quaternion[0], w.lin_vel[0],
                                                 w.ang_vel[0])
                got = build_observation_from_state(o.pos_ned, o.q_wxyz, o.vel_frd, o.rates_frd,
                                                   frames.target_enu_to_ned(env.target[0]))
                assert got.dtype == np.float32 and got.shape == (18,)
                np.testing.assert_allclose(got, obs[0], rtol=2e-6, atol=2e-6)
                obs, *_ = env.step_pwm(np.float32([[52.0, 48.0, 52.0, 48.0]]))
        finally:
            env.close()
