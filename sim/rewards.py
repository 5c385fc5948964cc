"""The thesis's three rewards (sec. 4.2.2 and 4.3.2) and our precision reward, vectorised over
vehicles.

e_t is the distance to the target after step t. The history holds the last `HISTORY` values of
e, newest last, starting with the distance at reset (e_0), so "the sum of the last 10 values"
covers fewer terms during the first 9 steps, and e_{t-1} of the first step is e_0.
"""

from __future__ import annotations

import numpy as np

from quadpilot.sim.contract import POSITION_SATURATION_M

R_ALIVE = 4.0
HISTORY = 10

REWARD_GAINS = {
    #        (proportional, integral-like, derivative-like)
    "rp": (1.2, 0.0, 0.0),
    "rpi": (0.625, 0.0625, 0.0),
    "rpid": (0.416, 0.0416, 0.416),
    "rpl": (1.2, 0.0, 0.0),  # rp plus the precision bonus below
}
THESIS_REWARDS = ("rp", "rpi", "rpid")
REWARDS = tuple(REWARD_GAINS)

PRECISION_GAIN = 0.5
PRECISION_SCALE_M = 0.01
PRECISION_EDGE = float(np.log1p(POSITION_SATURATION_M / PRECISION_SCALE_M))
"""rpl adds PRECISION_GAIN * (PRECISION_EDGE - log(1 + e / PRECISION_SCALE_M)): zero at the edge
of the sphere and 2.9 at the target. rp's slope, 1.2 per metre, is too weak next to the
exploration noise to teach the last millimetres: the integral policies it trained hovered 4 to
11 mm off after 7.5 s. The logarithm's slope is 50 per metre at the target and 33 at 5 mm. The
bonus is never negative, so flying on always pays more than crashing (the same logarithm without
the edge term made far-off flight cost reward and lost 16 % of the perturbed fleet's starts)."""


def check_reward(name: str) -> str:
    if name not in REWARD_GAINS:
        raise ValueError(f"reward must be one of {list(REWARDS)}, got {name!r}")
    return name


class DistanceHistory:
    """Ring of the last HISTORY distances per vehicle, for rpi and rpid."""

    def __init__(self, n: int):
        self.values = np.zeros((n, HISTORY))
        self.count = np.zeros(n, dtype=np.int64)
        self.prev = np.zeros(n)

    def reset(self, i, e0: float) -> None:
        self.values[i] = 0.0
        self.values[i, -1] = e0
        self.count[i] = 1
        self.prev[i] = e0

    def push(self, e: np.ndarray) -> None:
        self.prev = self.values[:, -1].copy()
        self.values = np.roll(self.values, -1, axis=1)
        self.values[:, -1] = e
        self.count = np.minimum(self.count + 1, HISTORY)


def reward(name: str, e: np.ndarray, hist: DistanceHistory) -> np.ndarray:
    """Reward after `hist.push(e)` has recorded the current distances."""
    kp, ki, kd = REWARD_GAINS[name]
    r = R_ALIVE - kp * e
    if ki:
        r = r - ki * hist.values.sum(axis=1)
    if kd:
        r = r - kd * (e - hist.prev)
    if name == "rpl":
        r = r + PRECISION_GAIN * (PRECISION_EDGE - np.log1p(e / PRECISION_SCALE_M))
    return r


def max_step_reward(name: str) -> float:
    """The reward of one step at zero error."""
    return R_ALIVE + (PRECISION_GAIN * PRECISION_EDGE if name == "rpl" else 0.0)
