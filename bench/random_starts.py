"""The 100-start evaluation through the flight engine vs the bare vectorised loop it replaced.

Prints one JSON line: seconds per 100-start evaluation (nominal and on the DomainRandomization()
fleet) through `quadpilot.sim.metrics.random_start_success`, and through the loop the engine
replaced (one VecQuadEnv of 100 vehicles stepped with the batch policy, nothing recorded, as
train/evaluate.py's random_start_success did before issue 11), measured in the same run and
alternated; ratio = engine / bare (<= 1.0 means no slower). The policy is the shipped one in
torch (it flies nearly every start for the whole episode, so neither loop ends early).

    python bench/random_starts.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from quadpilot.sim.metrics import random_start_success
from quadpilot.sim.vec_env import TaskConfig, VecQuadEnv
from quadpilot.sim.vehicle import DomainRandomization
from quadpilot.base.resources import shipped_policy
from quadpilot.train.checkpoint import load_checkpoint
from quadpilot.train.controllers import TorchPolicy

N, SEED = 100, 12345


def bare_loop(policy: TorchPolicy, task: TaskConfig) -> float:
    env = VecQuadEnv(N, task, seed=SEED, autoreset=False)
    try:
        obs = env.reset(seed=SEED)
        alive = np.ones(N, bool)
        for _ in range(task.max_steps):
            obs, _, term, _, _ = env.step_pwm(policy.batch(obs))
            alive &= ~term
        return float(alive.mean())
    finally:
        env.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    policy = TorchPolicy.from_checkpoint(load_checkpoint(shipped_policy()))
    out = {"bench": "random_starts", "n": N, "repeats": args.repeats}
    layout = policy.observation
    for name, task in (("nominal", TaskConfig(random_start=True, observation=layout)),
                       ("perturbed", TaskConfig(random_start=True, observation=layout,
                                                domain_rand=DomainRandomization()))):
        engine, bare = [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            random_start_success(policy, N, SEED, task)
            engine.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            bare_loop(policy, task)
            bare.append(time.perf_counter() - t0)
        e, b = statistics.median(engine), statistics.median(bare)
        out[name] = {"engine_s": round(e, 3), "bare_loop_s": round(b, 3), "ratio": round(e / b, 3)}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
