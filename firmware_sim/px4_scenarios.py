"""The PX4 flights' target schedules, relative to the hover point 1 m above take-off (NED).

Time t runs from the hand-over to the controller under test. Every flight first holds the
hover point for SETTLE_S (the hand-over transient), then:
  hover   holds it for HOVER_WINDOW_S more (the issue's 30 s hover, measured there);
  step    1 m steps, each held STEP_HOLD_S: +x (north), then +y (east), then +z up;
  square  the sim's 1 m square (sim/trajectories.Square) at 0.5 m/s, twice round, then holds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadpilot.firmware_sim.frames import enu_to_ned
from quadpilot.sim.trajectories import HOME, SQUARE_SIDE_M, Square

SETTLE_S = 5.0
HOVER_WINDOW_S = 30.0
STEP_HOLD_S = 8.0
STEP_M = 1.0
SQUARE_SPEED_M_S = 0.5
SQUARE_LAPS = 2
SQUARE_HOLD_S = 4.0


@dataclass(frozen=True)
class Step:
    start_s: float
    axis: int          # NED axis: 0 north (x), 1 east (y), 2 down (z)
    size_m: float      # signed, NED (an up step is -1 m in z)


@dataclass(frozen=True)
class Scenario:
    name: str
    duration_s: float
    steps: tuple[Step, ...] = ()
    square_s: tuple[float, float] | None = None   # (start, end) of the moving target

    def offset_ned(self, t: float) -> np.ndarray:
        out = np.zeros(3)
        for s in self.steps:
            if t >= s.start_s:
                out[s.axis] += s.size_m
        if self.square_s is not None and t >= self.square_s[0]:
            tau = min(t, self.square_s[1]) - self.square_s[0]
            out += enu_to_ned(Square(SQUARE_SPEED_M_S).position(tau) - HOME)
        return out


def _steps() -> tuple[Step, ...]:
    return tuple(Step(SETTLE_S + i * STEP_HOLD_S, axis, size)
                 for i, (axis, size) in enumerate(((0, STEP_M), (1, STEP_M), (2, -STEP_M))))


def _square() -> Scenario:
    lap_s = 4 * SQUARE_SIDE_M / SQUARE_SPEED_M_S
    end = SETTLE_S + SQUARE_LAPS * lap_s
    return Scenario("square", end + SQUARE_HOLD_S, square_s=(SETTLE_S, end))


SCENARIOS = {
    "hover": Scenario("hover", SETTLE_S + HOVER_WINDOW_S),
    "step": Scenario("step", SETTLE_S + 3 * STEP_HOLD_S, steps=_steps()),
    "square": _square(),
}
