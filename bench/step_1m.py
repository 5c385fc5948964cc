"""1 m steps in x, y and z: settling time and overshoot of a policy and the classical baseline.

Each vehicle starts hovering at the target (0, 0, 1.7); at t = --at seconds its target jumps
1 m along one axis (one vehicle per axis, all in one world). Settling time: from the jump to
the last time the error along that axis is outside the +-band (default 5 cm, 5 % of the step);
overshoot: how far past the new target the vehicle went, in percent of the step. Prints one
JSON line. Usage: python bench/step_1m.py [CHECKPOINT] [--airframe NAME|FILE] [--at 5.0]
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from quadpilot.base.cli_args import OneLineParser, input_file, number
from quadpilot.sim.airframe import AIRFRAME_HELP, airframe_arg
from quadpilot.sim.baseline import CascadedPID
from quadpilot.sim.contract import check_contract
from quadpilot.sim.flight import PerVehicle
from quadpilot.sim.trajectories import HOME
from quadpilot.sim.vec_env import TaskConfig, VecQuadEnv
from quadpilot.sim.vehicle import VehicleParams


@dataclass(frozen=True)
class StepTarget:
    """HOME, then HOME + 1 m along `axis` from `at` seconds on."""
    axis: int
    at: float
    speed: float = 0.0

    def position(self, t: float) -> np.ndarray:
        target = HOME.copy()
        if t >= self.at:
            target[self.axis] += 1.0
        return target


def step_responses(controller, observation: str, vehicle: VehicleParams, at: float,
                   band: float) -> dict:
    task = TaskConfig(random_start=False, observation=observation, vehicle=vehicle)
    env = VecQuadEnv(3, task, seed=0, autoreset=False)
    try:
        env.trajectories = [StepTarget(axis, at) for axis in range(3)]
        env._moving = True  # the env moves targets only for its own moving trajectories
        obs = env.reset(seeds=[0, 1, 2])
        controller.reset(3)
        positions, dt = [env.world.position.copy()], 1.0 / task.control_hz
        for _ in range(task.max_steps):
            obs, _, term, _, _ = env.step_pwm(controller.batch(obs))
            positions.append(env.world.position.copy())
            if term.any():
                break
    finally:
        env.close()
    pos = np.stack(positions)  # (T+1, 3 vehicles, 3 axes)
    t = np.arange(len(pos)) * dt
    out = {}
    for axis, name in enumerate("xyz"):
        x = pos[:, axis, axis] - HOME[axis]
        after = t >= at
        outside = np.flatnonzero(after & (np.abs(x - 1.0) > band))
        settle = float(t[outside[-1]] + dt - at) if len(outside) else 0.0
        out[name] = {"settling_s": round(settle, 3),
                     "overshoot_pct": round(100.0 * max(float(x[after].max()) - 1.0, 0.0), 2),
                     "flew_s": round(float(t[-1]), 2)}
    return out


def main() -> None:
    ap = OneLineParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", nargs="?", default=None, help="policy (default: baseline only)")
    ap.add_argument("--airframe", type=airframe_arg, default=None, help=AIRFRAME_HELP)
    ap.add_argument("--at", type=number(0.0, strict=False), default=5.0,
                    help="seconds of hover before the step")
    ap.add_argument("--band", type=number(0.0), default=0.05,
                    help="settling band in m (default 0.05)")
    args = ap.parse_args()
    vehicle = VehicleParams() if args.airframe is None else VehicleParams(airframe=args.airframe)
    af = vehicle.airframe
    ck = None
    if args.checkpoint:   # refused before any flight: missing, corrupt, another airframe's
        from quadpilot.train.checkpoint import load_checkpoint
        try:
            input_file("CHECKPOINT", args.checkpoint)
            ck = load_checkpoint(args.checkpoint)
            check_contract(ck["contract_hash"], f"checkpoint {args.checkpoint!r}", airframe=af)
        except ValueError as exc:
            ap.error(str(exc))
    result = {"airframe": af.name, "band_m": args.band, "step_at_s": args.at,
              "baseline": step_responses(PerVehicle(lambda k: CascadedPID(airframe=af)), "base",
                                         vehicle, args.at, args.band)}
    if ck is not None:
        from quadpilot.train.controllers import TorchPolicy
        result["policy"] = step_responses(TorchPolicy.from_checkpoint(ck), ck["observation"],
                                          vehicle, args.at, args.band)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
