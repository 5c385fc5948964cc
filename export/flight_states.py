"""Recorded flight observations: the cascaded-PID baseline flying the Hover task.

Used as the "recorded observations" of the export parity tests and the cross checks, next to
uniform random and edge-case inputs. Deterministic for a given (n, seed)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=4)
def recorded_observations(n: int = 10_000, seed: int = 0) -> np.ndarray:
    from quadpilot.sim.baseline import CascadedPID
    from quadpilot.sim.env import QuadEnv
    env, pid = QuadEnv(), CascadedPID()
    obs, _ = env.reset(seed=seed)
    pid.reset()
    out = np.empty((n, len(obs)), dtype=np.float32)
    for i in range(n):
        out[i] = obs
        obs, _, term, trunc, _ = env.step(pid(obs))
        if term or trunc:
            obs, _ = env.reset()
            pid.reset()
    env.close()
    out.setflags(write=False)
    return out
