"""Simulator throughput: control steps per second, single process, random actions.

Prints one JSON line: single_sps (Gymnasium env, resets included), vec_sps keyed by vehicle
count, bare_physics_sps (a bare PyBullet world, one body, 240 Hz: the in-run baseline), and
each figure as a ratio to the baseline. With --airframe the vectorised figures fly that airframe,
and `default_vec_32_sps` is the default airframe's, measured in the same run, for the ratio.
Usage: python bench/sim_throughput.py [--seconds S] [--airframe NAME|FILE]
"""

from __future__ import annotations

import json
import time

import gymnasium as gym
import numpy as np

from quadpilot.base.cli_args import OneLineParser, number
from quadpilot.sim.airframe import AIRFRAME_HELP, airframe_arg
from quadpilot.sim.bullet import bullet
from quadpilot.sim.vec_env import TaskConfig, VecQuadEnv
from quadpilot.sim.vehicle import VehicleParams


def bare_physics_sps(seconds: float) -> float:
    p = bullet()
    cid = p.connect(p.DIRECT)
    p.setTimeStep(1 / 240, physicsClientId=cid)
    p.setGravity(0, 0, -9.81, physicsClientId=cid)
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=(0.26, 0.26, 0.06), physicsClientId=cid)
    p.createMultiBody(0.42, shape, basePosition=(0, 0, 100), physicsClientId=cid)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(240):
            p.stepSimulation(physicsClientId=cid)
        n += 240
    rate = n / (time.perf_counter() - t0)
    p.disconnect(cid)
    return rate


def single_sps(seconds: float) -> tuple[float, float, int]:
    env = gym.make("quadpilot/Hover-v0").unwrapped
    env.reset(seed=0)
    env.action_space.seed(0)
    steps, resets, reset_time, t0 = 0, 0, 0.0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        steps += 1
        if term or trunc:
            tr = time.perf_counter()
            env.reset()
            reset_time += time.perf_counter() - tr
            resets += 1
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate, reset_time / max(resets, 1), resets


def vec_sps(n: int, seconds: float, vehicle: VehicleParams = VehicleParams()) -> float:
    env = VecQuadEnv(n, TaskConfig(vehicle=vehicle), seed=0)
    env.reset()
    rng = np.random.default_rng(0)
    actions = rng.random((64, n, 4), dtype=np.float32)
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.step(actions[steps % 64])
        steps += 1
    rate = steps * n / (time.perf_counter() - t0)
    env.close()
    return rate


def main() -> None:
    ap = OneLineParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=number(0.0), default=3.0, help="measuring time per figure")
    ap.add_argument("--airframe", type=airframe_arg, default=None, help=AIRFRAME_HELP)
    args = ap.parse_args()
    vehicle = VehicleParams() if args.airframe is None else VehicleParams(airframe=args.airframe)
    bare = bare_physics_sps(args.seconds)
    single, reset_s, resets = single_sps(args.seconds)
    vec = {str(n): vec_sps(n, args.seconds, vehicle) for n in (1, 8, 32, 128)}
    peer = {}
    if args.airframe is not None:
        default = vec_sps(32, args.seconds)
        peer = {"default_vec_32_sps": round(default),
                "vec_32_to_default": round(vec["32"] / default, 4)}
    print(
        json.dumps(
            {
                "airframe": vehicle.airframe.name,
                **peer,
                "single_sps": round(single),
                "single_reset_ms": round(reset_s * 1e3, 4),
                "single_resets": resets,
                "vec_sps": {k: round(v) for k, v in vec.items()},
                "bare_physics_sps": round(bare),
                "ratio_to_bare_physics": {
                    "single": round(single / bare, 4),
                    **{f"vec_{k}": round(v / bare, 4) for k, v in vec.items()},
                },
            }
        )
    )


if __name__ == "__main__":
    main()
