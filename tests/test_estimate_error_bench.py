"""bench/estimate_error_hover.py's controller: the error it adds is the drifting process it
claims (stationary std, correlation over the time constant) and only on position and velocity."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

from quadpilot.sim.contract import field_slices, obs_dim

REPO = Path(__file__).resolve().parents[1]
SPEC = importlib.util.spec_from_file_location("estimate_error_hover",
                                              REPO / "bench" / "estimate_error_hover.py")
bench = sys.modules.setdefault("estimate_error_hover", importlib.util.module_from_spec(SPEC))
SPEC.loader.exec_module(bench)


class Echo:
    """A policy that returns what it was given, so the test sees the observation."""
    def reset(self, n: int = 1) -> None:
        pass

    def batch(self, obs):
        return np.asarray(obs)


def _errors(sigma_pos, sigma_vel, n=20000, tau_s=2.0, dt=0.05):
    c = bench.EstimateError(Echo(), "integral", sigma_pos, sigma_vel, tau_s, dt, seed=0)
    obs = np.zeros((1, obs_dim("integral")), np.float32)
    return np.stack([c.batch(obs)[0] for _ in range(n)])


def test_no_error_leaves_the_observation_alone():
    assert not _errors(0.0, 0.0, n=50).any()


def test_the_error_has_its_std_and_time_constant_and_touches_only_position_and_velocity():
    s = field_slices("integral")
    seen = _errors(0.05, 0.1)
    pos, vel = -seen[:, s["pos_error"]], seen[:, s["lin_vel"]]
    others = np.delete(seen, np.r_[s["pos_error"], s["lin_vel"]], axis=1)
    assert not others.any()
    np.testing.assert_allclose(pos.std(axis=0), 0.05, rtol=0.2)
    np.testing.assert_allclose(vel.std(axis=0), 0.1, rtol=0.2)
    lag = 40   # one time constant (2 s at 20 Hz): correlation about 1/e
    corr = np.mean([np.corrcoef(vel[:-lag, k], vel[lag:, k])[0, 1] for k in range(3)])
    assert 0.2 < corr < 0.55
