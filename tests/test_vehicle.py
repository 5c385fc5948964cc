"""Physics of the simulated AR.Drone: gravity, hover, yaw direction, force model, rates."""

from dataclasses import replace

import numpy as np
import pytest

from quadpilot.sim import constants as C
from quadpilot.sim.trajectories import euler_to_quaternion
from quadpilot.sim.vehicle import QuadrotorWorld, VehicleParams


def world(**kw):
    w = QuadrotorWorld(1, **kw)
    w.reset_vehicle(0, (0, 0, 10.0), (0, 0, 0, 1))
    return w


def test_free_fall_matches_g():
    w = world(params=VehicleParams(thrust_gain=0.0))
    for _ in range(20):  # 1 s
        w.step(np.zeros((1, 4)))
    assert w.lin_vel[0, 2] == pytest.approx(-C.GRAVITY * 1.0, rel=1e-6)
    # Semi-implicit Euler: z drops by g dt^2 n(n+1)/2 after n physics steps.
    n, dt = 240, 1 / 240
    assert w.position[0, 2] == pytest.approx(10.0 - C.GRAVITY * dt * dt * n * (n + 1) / 2, abs=1e-9)
    w.close()


def test_thrust_curve_and_hover_pwm():
    assert C.thrust_newtons(0.0) == pytest.approx(0.13894)
    assert C.thrust_newtons(100.0) == pytest.approx(1.5618 + 1.0395 + 0.13894)
    assert 48.5 < C.hover_pwm() < 50.0  # thesis: about 49 %
    assert 4 * C.thrust_newtons(C.hover_pwm()) == pytest.approx(C.MASS_KG * C.GRAVITY)


def test_hover_pwm_holds_altitude_within_1cm_for_2s():
    w = world()
    pwm = np.full((1, 4), C.hover_pwm())
    for _ in range(40):
        w.step(pwm)
        assert abs(w.position[0, 2] - 10.0) < 0.01
    assert np.abs(w.position[0, :2]).max() < 1e-9
    w.close()


def test_differential_command_yaws_clockwise_when_ccw_rotors_speed_up():
    # Rotors 0 and 2 spin counter-clockwise: their reaction torque turns the body clockwise.
    w = world()
    h = C.hover_pwm()
    w.step(np.array([[h + 5, h - 5, h + 5, h - 5]]))
    d_thrust = C.thrust_newtons(h + 5) - C.thrust_newtons(h - 5)
    expected = -2 * d_thrust * C.YAW_TORQUE_PER_THRUST_M / C.INERTIA_KG_M2[2] * 0.05
    assert w.ang_vel[0, 2] == pytest.approx(expected, rel=1e-3) and expected < -0.05
    assert abs(w.ang_vel[0, 0]) < 1e-9 and abs(w.ang_vel[0, 1]) < 1e-9
    w.reset_vehicle(0, (0, 0, 10.0), (0, 0, 0, 1))
    w.step(np.array([[h - 5, h + 5, h - 5, h + 5]]))
    assert w.ang_vel[0, 2] == pytest.approx(-expected, rel=1e-3)
    w.close()


def test_front_motors_pitch_nose_up():
    # Front motors (0, 3) harder: nose rises, i.e. rotation about body -y (FLU: positive pitch
    # down).
    w = world()
    h = C.hover_pwm()
    w.step(np.array([[h + 5, h - 5, h - 5, h + 5]]))
    assert w.ang_vel[0, 1] < -0.1
    w.close()


def test_thrust_follows_body_axis_inside_a_control_period():
    # Tilted 30 degrees about x with hover thrust: the vehicle must accelerate sideways.
    w = QuadrotorWorld(1)
    w.reset_vehicle(0, (0, 0, 10.0), euler_to_quaternion(np.radians(30), 0, 0))
    w.step(np.full((1, 4), C.hover_pwm()))
    assert w.lin_vel[0, 1] < -0.2  # body z tilted towards world -y
    w.close()


def test_wrench_model_matches_per_rotor_forces():
    rng = np.random.default_rng(3)
    pwm = C.hover_pwm() + rng.uniform(-4, 4, (60, 1, 4))
    out = []
    for model in ("wrench", "per_rotor"):
        w = QuadrotorWorld(1, force_model=model)
        w.reset_vehicle(0, (0, 0, 5.0), euler_to_quaternion(0.2, -0.1, 0.3))
        for k in range(60):
            w.step(pwm[k])
        out.append(w.position[0].copy())
        w.close()
    assert np.abs(out[0] - out[1]).max() < 1e-6


def test_motor_lag_slows_the_response():
    fast, slow = world(), world(params=VehicleParams(motor_time_constant_s=0.05))
    for w in (fast, slow):
        w.step(np.full((1, 4), 80.0))
    assert slow.lin_vel[0, 2] < 0.8 * fast.lin_vel[0, 2]
    assert 0 < slow.motor_pwm[0, 0] < 80.0


def test_linear_drag_opposes_velocity():
    w = world(params=VehicleParams(linear_drag=0.5, thrust_gain=0.0))
    plain = world(params=VehicleParams(thrust_gain=0.0))
    for x in (w, plain):
        x.reset_vehicle(0, (0, 0, 10.0), (0, 0, 0, 1), lin_vel=(2.0, 0, 0))
        x.step(np.zeros((1, 4)))
    assert w.lin_vel[0, 0] < plain.lin_vel[0, 0] == pytest.approx(2.0)


def test_wind_and_drag_push_the_centre_of_mass_without_turning_it():
    """World-frame forces act at the centre of mass (PyBullet takes a WORLD_FRAME force's point
    in world coordinates; at the origin it would add a torque and tip the vehicle)."""
    w = QuadrotorWorld(1, params=VehicleParams(linear_drag=0.05))
    w.set_vehicle(0, C.MASS_KG, 1.0, 0.0, wind_n=(0.2, -0.1, 0.0))
    w.reset_vehicle(0, (3.0, 2.0, 10.0), (0, 0, 0, 1))
    pwm = np.full((1, 4), C.hover_pwm())
    for _ in range(20):  # 1 s
        w.step(pwm)
    assert np.abs(w.ang_vel[0]).max() < 1e-9 and np.abs(w.quaternion[0, :3]).max() < 1e-9
    # a = F / m, a little less for the drag: about 0.24 m and 0.12 m after 1 s
    accel = np.array([0.2, -0.1]) / C.MASS_KG
    assert 0.9 * 0.5 * accel == pytest.approx(w.position[0, :2] - (3.0, 2.0), rel=0.1)
    assert np.all(np.abs(w.position[0, :2] - (3.0, 2.0)) < 0.5 * np.abs(accel))
    w.close()


@pytest.mark.parametrize("physics_hz,control_hz", [(240, 7), (100, 30)])
def test_non_multiple_control_period_raises_naming_the_parameter(physics_hz, control_hz):
    with pytest.raises(ValueError, match="control_hz"):
        QuadrotorWorld(1, physics_hz=physics_hz, control_hz=control_hz)


def test_rates_are_configurable():
    w = QuadrotorWorld(1, physics_hz=500, control_hz=50)
    assert w.substeps == 10 and w.dt_control == pytest.approx(0.02)
    w.close()


def test_vehicles_do_not_collide_with_each_other():
    w = QuadrotorWorld(2)
    for i in range(2):  # same place: they would be pushed apart if they collided
        w.reset_vehicle(i, (0, 0, 5.0), (0, 0, 0, 1))
    w.step(np.full((2, 4), C.hover_pwm()))
    assert np.abs(w.position[0] - w.position[1]).max() == 0.0
    assert np.abs(w.position[0, :2]).max() < 1e-9
    w.close()


def test_a_weak_motor_loses_thrust_on_that_motor_only():
    weak = world(params=VehicleParams(motor_efficiency=(0.8, 1.0, 1.0, 1.0)))
    nominal = world()
    pwm = np.full((1, 4), C.hover_pwm())
    for _ in range(10):
        weak.step(pwm)
        nominal.step(pwm)
    assert weak.position[0, 2] < nominal.position[0, 2] - 0.01  # a fifth of one rotor's lift lost
    assert np.abs(weak.ang_vel[0, :2]).max() > 0.1  # and it rolls/pitches towards motor 0
    assert np.abs(nominal.ang_vel[0]).max() < 1e-9


@pytest.mark.parametrize("bad", [dict(motor_efficiency=(0.8, 1.0, 1.0)),
                                 dict(motor_efficiency=(0.0, 1.0, 1.0, 1.0)),
                                 dict(motor_efficiency=(1.2, 1.0, 1.0, 1.0))])
def test_vehicle_params_reject_malformed_motor_efficiency(bad):
    with pytest.raises(ValueError):
        VehicleParams(**bad)


def test_folded_drag_and_damping_match_separate_calls():
    """On an airframe with drag, damping and motor lag (PX4's SIH) the wrench model folds drag,
    damping and wind into its one force and torque; per_rotor applies each with calls of its
    own. Same flight within rounding, and the drag and damping do act."""
    from quadpilot.sim.airframe import load_airframe
    params = VehicleParams(airframe=load_airframe("px4_sihsim_quadx"))
    rng = np.random.default_rng(4)
    pwm = params.airframe.hover_pwm(params.mass_kg, C.GRAVITY) + rng.uniform(-6, 6, (40, 2, 4))
    out = []
    for model, p in (("wrench", params), ("per_rotor", params),
                     ("wrench", replace(params, linear_drag=0.0))):
        w = QuadrotorWorld(2, params=p, force_model=model)
        w.set_vehicle(1, p.mass_kg, 1.0, p.motor_time_constant_s, wind_n=(0.3, -0.2, 0.0))
        for i in range(2):
            w.reset_vehicle(i, (0, 0, 5.0), euler_to_quaternion(0.4, -0.3, 0.5),
                            lin_vel=(1.0, -0.5, 0.3), ang_vel=(1.5, -1.0, 2.0))
        for k in range(40):
            w.step(pwm[k])
        out.append(np.concatenate([w.position, w.quaternion, w.lin_vel, w.ang_vel], axis=1))
        w.close()
    assert np.abs(out[0] - out[1]).max() < 1e-9
    assert np.abs(out[0] - out[2]).max() > 0.1


def test_the_physics_rotation_matrices_are_the_observations_within_rounding():
    from quadpilot.sim.observation import quaternion_to_rotation
    from quadpilot.sim.vehicle import rotation_matrices
    q = np.random.default_rng(5).normal(size=(200, 4))
    q /= np.sqrt((q * q).sum(axis=1, keepdims=True))
    fast = rotation_matrices(q)
    assert np.abs(fast.reshape(200, 9) - quaternion_to_rotation(q)).max() < 1e-15
    assert np.abs(np.einsum("nij,nkj->nik", fast, fast) - np.eye(3)).max() < 1e-14
