"""The thesis's three rewards (sec. 4.2.2 and 4.3.2), rpl (rp with a precision term) and
rpl_lead (rpl with rp's term on where the vehicle is heading), vectorised over vehicles.

e_t is the distance to the target after step t. The history holds the last `HISTORY` values of
e, newest last, starting with the distance at reset (e_0), so "the sum of the last 10 values"
covers fewer terms during the first 9 steps, and e_{t-1} of the first step is e_0.
"""

from __future__ import annotations

import numpy as np

R_ALIVE = 4.0
HISTORY = 10

REWARD_GAINS = {
    #        (proportional, integral-like, derivative-like)
    "rp": (1.2, 0.0, 0.0),
    "rpi": (0.625, 0.0625, 0.0),
    "rpid": (0.416, 0.0416, 0.416),
    "rpl": (1.2, 0.0, 0.0),  # rp plus the precision term below
    "rpl_lead": (1.2, 0.0, 0.0),  # rpl with rp's term on the led distance (LEAD_S below)
}
THESIS_REWARDS = ("rp", "rpi", "rpid")
REWARDS = tuple(REWARD_GAINS)
PRECISION_REWARDS = ("rpl", "rpl_lead")   # with the precision term below
LEAD_REWARDS = ("rpl_lead",)              # rp's term on the led distance (LEAD_S below)

PRECISION_GAIN = 0.25
PRECISION_SCALE_M = 0.01
PRECISION_RADIUS_M = 0.05
"""rpl = rp - PRECISION_GAIN * log(1 + min(e, PRECISION_RADIUS_M) / PRECISION_SCALE_M).
rp's slope, 1.2 per metre, is weak next to the exploration noise: the six integral policies it
trained hovered 5.7 to 15 mm off on their worst axis after 7.5 s. Inside 5 cm the logarithm
adds 25 per metre at the target and 17 at 5 mm; beyond, it is a constant 0.45, so far off rpl
pulls like rp (and pays for flying on out to 2.96 m, rp to 3.33 m). Measured variants (seeds 0
and 1, the shipped recipe otherwise): the logarithm at every distance makes far-off steps cost
reward (beyond 2.1 m at gain 0.25, 1.3 m at 0.5), and its policies crashed out of the 3 m step
start (0.25) or lost 14-16 % of the perturbed fleet's starts (0.5); a floor under it kept flying
worth it, but the policies still dived into the ground from the step start; raising the whole
reward instead (a bonus that vanishes at the sphere) kept the starts but lost the precision."""


LEAD_S = 0.6
"""rpl_lead: rp's term takes the distance of p + LEAD_S * v, where the vehicle would be in
0.6 s at its velocity, instead of p's (the precision term keeps p's). Arriving fast costs what
the overshoot it leads to would: the return is best approaching about as e^(-t / LEAD_S). The
wide starts taught rpl to arrive at full speed: its px4_sihsim_quadx policies overshot 1 m steps
by 40-54 % by 2 M steps (seeds 0 and 1). rpl_lead, same recipe and seed 0, 1 M steps, 1 m steps
in our sim (10 cm band, x / y): lead 0.25 s 2.25 / 2.35 s and 24 / 29 %, 0.4 s 2.25 / 2.3 s and
17 / 20 %, 0.6 s 1.35 / 1.35 s and 9 / 6 % (z 1.55 s, 5 %) (policies/step_px4_sih,
firmware_sim/PX4.md)."""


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


def reward(name: str, e: np.ndarray, hist: DistanceHistory,
           e_lead: np.ndarray | None = None) -> np.ndarray:
    """Reward after `hist.push(e)` has recorded the current distances; `e_lead` (rpl_lead
    only) the distances of the led positions p + LEAD_S * v."""
    kp, ki, kd = REWARD_GAINS[name]
    if name in LEAD_REWARDS and e_lead is None:
        raise ValueError(f"reward {name!r} needs the led distances (e_lead)")
    r = R_ALIVE - kp * (e_lead if name in LEAD_REWARDS else e)
    if ki:
        r = r - ki * hist.values.sum(axis=1)
    if kd:
        r = r - kd * (e - hist.prev)
    if name in PRECISION_REWARDS:
        r = r - PRECISION_GAIN * np.log1p(np.minimum(e, PRECISION_RADIUS_M) / PRECISION_SCALE_M)
    return r
