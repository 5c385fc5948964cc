"""Hover in our sim when the policy sees an estimate, not the truth: PX4's EKF on SIH, roughly.

The policy flies `--seconds` of hover from the target, and before each step an error is added
to what it observes: per axis, a first-order Gauss-Markov process (time constant --tau, stationary
std sigma) on the position and another on the velocity, the kind of slowly wandering error
PX4's EKF2 shows against SIH's ground truth (firmware_sim/PX4.md). Figures over the window
after the first 5 s, mean over --seeds flights: max |position error| per axis as the policy saw
it (the "estimate") and as it was (the truth). Each (sigma position, sigma velocity) pair is a
row; the first row, no error, is the peer. Prints one JSON line. Usage:
python bench/estimate_error_hover.py [CHECKPOINT] [--airframe NAME|FILE] [--tau 2.0]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

import numpy as np

from quadpilot.sim.airframe import AIRFRAME_HELP, airframe_arg, shipped_airframe
from quadpilot.sim.contract import field_slices
from quadpilot.sim.flight import fly
from quadpilot.sim.scenarios import scenario_task
from quadpilot.sim.vehicle import VehicleParams

SETTLE_S = 5.0
ERRORS = ((0.0, 0.0), (0.01, 0.02), (0.02, 0.04), (0.05, 0.0), (0.0, 0.1), (0.05, 0.1))
"""(position std m, velocity std m/s): none, then up to what PX4.md measured (4-7 cm, 0.1 m/s)."""


def _positive(kind, low: float = 0.0):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = None
        if value is None or not np.isfinite(value) or value <= low:
            what = "an integer" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"takes {what} > {low:g}, got {text!r}")
        return value
    return parse


class EstimateError:
    """A batch controller that flies `policy` on observations with the drifting error added."""

    def __init__(self, policy, observation: str, sigma_pos: float, sigma_vel: float,
                 tau_s: float, dt: float, seed: int):
        self.policy, self.slices = policy, field_slices(observation)
        self.sigma = np.array([sigma_pos, sigma_vel])
        self.keep = np.exp(-dt / tau_s)
        self.rng = np.random.default_rng(seed)
        self.error = np.zeros((2, 3))   # position, velocity
        self.seen, self.true = [], []

    def reset(self, n: int = 1) -> None:
        self.policy.reset(n)

    def batch(self, obs) -> np.ndarray:
        fresh = self.rng.standard_normal((2, 3)) * self.sigma[:, None]
        self.error = self.keep * self.error + np.sqrt(1.0 - self.keep ** 2) * fresh
        seen = np.array(obs, np.float32, copy=True)
        seen[:, self.slices["pos_error"]] -= self.error[0]   # target - (position + error)
        seen[:, self.slices["lin_vel"]] += self.error[1]
        self.true.append(np.asarray(obs)[0, self.slices["pos_error"]].copy())
        self.seen.append(seen[0, self.slices["pos_error"]].copy())
        return self.policy.batch(seen)


def main() -> None:
    from quadpilot.base.artifacts import provenance
    from quadpilot.base.resources import shipped_policy
    from quadpilot.train.checkpoint import load_checkpoint
    from quadpilot.train.controllers import TorchPolicy

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", nargs="?", default=None,
                    help="policy (default: the shipped hover_px4_sih)")
    ap.add_argument("--airframe", type=airframe_arg, default=None,
                    help=AIRFRAME_HELP + " (default px4_sihsim_quadx)")
    ap.add_argument("--tau", type=_positive(float), default=2.0,
                    help="error time constant, s (default 2)")
    ap.add_argument("--seconds", type=_positive(float, SETTLE_S), default=40.0,
                    help=f"hover length, > {SETTLE_S:g} s (default 40)")
    ap.add_argument("--seeds", type=_positive(int), default=3, help="flights per row (default 3)")
    args = ap.parse_args()
    path = args.checkpoint or str(shipped_policy("hover_px4_sih"))
    airframe = args.airframe or shipped_airframe("px4_sihsim_quadx")
    ck = load_checkpoint(path)
    task = scenario_task("hover", observation=ck["observation"],
                         vehicle=VehicleParams(airframe=airframe))
    task = replace(task, max_steps=int(round(args.seconds * task.control_hz)))
    skip = int(SETTLE_S * task.control_hz)
    rows = []
    for sigma_pos, sigma_vel in ERRORS:
        seen, true, steps = [], [], []
        for seed in range(args.seeds):
            c = EstimateError(TorchPolicy.from_checkpoint(ck), ck["observation"], sigma_pos,
                              sigma_vel, args.tau, 1.0 / task.control_hz, seed)
            trace = fly(c, task, seed=seed)
            steps.append(len(trace.pwm) if trace.terminated_step is None else trace.terminated_step)
            seen.append(np.abs(np.stack(c.seen)[skip:]).max(axis=0))
            true.append(np.abs(np.stack(c.true)[skip:]).max(axis=0))
        rows.append({"sigma_pos_m": sigma_pos, "sigma_vel_m_s": sigma_vel,
                     "max_seen_error_m": np.round(np.mean(seen, axis=0, dtype=float), 3).tolist(),
                     "max_true_error_m": np.round(np.mean(true, axis=0, dtype=float), 3).tolist(),
                     "steps": steps})
    print(json.dumps({"policy": path, "airframe": airframe.name, "tau_s": args.tau,
                      "seconds": args.seconds, "seeds": args.seeds, "rows": rows,
                      "provenance": provenance()}))


if __name__ == "__main__":
    main()
