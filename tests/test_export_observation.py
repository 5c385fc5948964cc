"""Observation builder: C qp_build_observation == numpy mirror bit for bit, and the frames
(NED/FRD -> ENU/FLU) agree with an independent float64 computation."""

import numpy as np
import pytest

from quadpilot.c_runtime.ctypes_policy import RUNTIME, CRuntime
from quadpilot.export.reference_observation import (OBS_NONFINITE_INPUT, OBS_NONFINITE_RESULT,
                                          build_observation_batch, build_observation_from_state)
from quadpilot.sim.contract import INTEGRAL_BAND_M, INTEGRAL_LIMIT_M_S
from quadpilot.sim.contract_header import c_float
from quadpilot.sim.observation import integrate_error, saturate_error

F32 = np.float32
RUNTIME_INCLUDE = RUNTIME / "include"
P_NED_TO_ENU = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]], float)
F_FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])


def random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    q = rng.normal(0, 1, (n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    states = [rng.normal(0, 3, (n, 3)), q, rng.normal(0, 2, (n, 3)), rng.normal(0, 3, (n, 3)),
              rng.normal(0, 3, (n, 3))]
    states = [s.astype(F32) for s in states]
    # Edge rows: exactly on / near the saturation sphere, zero error, signed zeros, subnormals.
    states[0][:10] = 0.0
    states[4][:10] = [0.0, 0.0, -3.2]
    states[4][10:20] = states[0][10:20]
    states[2][20:30] = -0.0
    states[3][30:40] = 1e-40
    return states


def test_c_equals_numpy_bits():
    rt = CRuntime()
    states = random_states(5000)
    status, obs = build_observation_batch(*states)
    assert np.all(status == 0)
    for i in range(len(obs)):
        c_status, c_obs = rt.build_observation(*(s[i] for s in states))
        assert c_status == 0
        assert np.array_equal(c_obs.view(np.uint32), obs[i].view(np.uint32)), i


def test_nonfinite_and_overflow_status():
    rt = CRuntime()
    good = [np.zeros(3, F32), np.array([1, 0, 0, 0], F32), np.zeros(3, F32), np.zeros(3, F32),
            np.zeros(3, F32)]
    bad = [g.copy() for g in good]
    bad[1][2] = np.nan
    assert rt.build_observation(*bad)[0] == OBS_NONFINITE_INPUT
    assert build_observation_batch(*bad)[0][0] == OBS_NONFINITE_INPUT
    with pytest.raises(ValueError, match="non-finite"):
        build_observation_from_state(*bad)
    huge = [g.copy() for g in good]
    huge[1][:] = [1.0, 0.0, 0.0, 0.5]
    huge[2][:] = [3e38, 3e38, 0.0]
    assert rt.build_observation(*huge)[0] == OBS_NONFINITE_RESULT
    assert build_observation_batch(*huge)[0][0] == OBS_NONFINITE_RESULT


def test_frames_against_float64():
    pos, q, vel, rates, target = random_states(2000, seed=1)
    _, obs = build_observation_batch(pos, q, vel, rates, target)
    for i in range(len(obs)):
        w, x, y, z = q[i].astype(float)
        r_ned_frd = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        r_enu_flu = P_NED_TO_ENU @ r_ned_frd @ F_FLU_TO_FRD
        err = P_NED_TO_ENU @ (target[i] - pos[i]).astype(float)
        norm = np.linalg.norm(err)
        err = err * min(1.0, 3.2 / norm) if norm > 0 else err
        np.testing.assert_allclose(obs[i, 0:3], err, atol=2e-6)
        np.testing.assert_allclose(obs[i, 3:12], r_enu_flu.reshape(9), atol=2e-6)
        np.testing.assert_allclose(obs[i, 12:15], P_NED_TO_ENU @ r_ned_frd @ vel[i], atol=2e-5)
        np.testing.assert_allclose(obs[i, 15:18], r_enu_flu @ (F_FLU_TO_FRD @ rates[i]), atol=2e-5)


def test_saturation_matches_simulator_bits():
    pos, q, vel, rates, target = random_states(5000, seed=2)
    _, obs = build_observation_batch(pos, q, vel, rates, target)
    enu = np.stack([target[:, 1] - pos[:, 1], target[:, 0] - pos[:, 0],
                    (-target[:, 2]) - (-pos[:, 2])], axis=1)
    assert np.array_equal(obs[:, 0:3].view(np.uint32), saturate_error(enu).view(np.uint32))


def test_single_state_shape():
    obs = build_observation_from_state([0, 0, -1], [1, 0, 0, 0], [1, 0, 0], [0, 0, 0.5],
                                       [0, 0, -2])
    assert obs.shape == (18,) and obs.dtype == F32
    assert obs[:3].tolist() == [0.0, 0.0, 1.0] and obs[13] == 1.0 and obs[17] == -0.5


def test_integrator_c_equals_numpy_bits_in_and_out_of_the_band():
    """qp_integrate_error == sim.observation.integrate_error, including the band edges, the
    clamp, NaN errors and signed zeros; and the C header's constants are the contract's."""
    rt = CRuntime()
    rng = np.random.default_rng(7)
    band, limit = F32(INTEGRAL_BAND_M), F32(INTEGRAL_LIMIT_M_S)
    edges = [band, -band, np.nextafter(band, F32(1)), -np.nextafter(band, F32(1)), F32(0.0),
             F32(-0.0), F32(np.nan), F32(3.2)]
    integral = np.zeros((1, 3), F32)
    dt = F32(0.05)
    held = 0
    for k in range(3000):
        err = (rng.normal(0, 0.4, 3) * rng.choice([0.01, 1.0, 5.0])).astype(F32)
        if k % 5 == 0:
            err[rng.integers(3)] = edges[k // 5 % len(edges)]
        expected = integrate_error(integral, err[None, :], dt)
        got = rt.integrate_error(integral[0], err, dt)
        assert np.array_equal(got.view(np.uint32), expected[0].view(np.uint32)), (k, err, integral)
        held += int(np.sum(~((err >= -band) & (err <= band))))
        integral = expected
    assert held > 500 and np.abs(integral).max() <= limit
    header = (RUNTIME_INCLUDE / "qp_contract.h").read_text()  # generated from the contract
    assert f"#define QP_INTEGRAL_LIMIT_M_S {c_float(INTEGRAL_LIMIT_M_S)}" in header
    assert f"#define QP_INTEGRAL_BAND_M {c_float(INTEGRAL_BAND_M)}" in header
