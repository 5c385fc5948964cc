"""Time to hover: train with the default preset until the hover criterion is met.

The criterion (issue 3): of 100 thesis starts at least 95 fly 250 steps inside the sphere and
off the ground, and with start and target at (0, 0, 1.7) the mean absolute steady-state error is
at most 0.02 m on every axis. Evaluations run every --eval-every updates and are not counted in
`wall_s` (training time); `wall_with_eval_s` includes them. The in-run comparisons: the thesis
preset trained for the same training wall time (`thesis_preset`), and the raw steps/s of the
vectorised env with 32 vehicles of the airframe in one process (`train_to_raw_ratio` = training
steps/s over it).
Prints one JSON line. Usage: python bench/time_to_hover.py [--seeds 3] [--reward rp]
[--obs base|integral] [--airframe NAME|FILE] [--keep DIR] [--set KEY=VALUE ...] (a preset
departure to measure against the preset on the same seeds); with --airframe, training and the
criterion fly that airframe; with --obs, the policy sees that observation layout; with --keep,
each seed's run folder (its checkpoint as the criterion was met) stays in DIR/seed_N.
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path

from quadpilot.base.cli_args import OneLineParser, integer
from quadpilot.sim.airframe import AIRFRAME_HELP, airframe_arg
from quadpilot.sim.contract import LAYOUTS
from quadpilot.sim.rewards import REWARDS
from quadpilot.sim.vec_env import TaskConfig
from quadpilot.sim.vehicle import VehicleParams
from quadpilot.train.cli import parse_override
from quadpilot.train.config import preset
from quadpilot.train.controllers import TorchPolicy
from quadpilot.train.criterion import hover_criterion
from quadpilot.train.policy import DeployedPolicy
from quadpilot.train.ppo import Trainer
from sim_throughput import vec_sps  # same folder: the raw vectorised-env rate, measured here


def policy_of(trainer: Trainer) -> TorchPolicy:
    return TorchPolicy(DeployedPolicy(trainer.actor, trainer.norm), trainer.task.observation)


def until_hover(seed: int, reward: str, eval_every: int, max_steps: int, overrides: dict,
                vehicle: VehicleParams, observation: str = "base",
                keep: Path | None = None) -> dict:
    cfg = preset("fast", total_steps=max_steps, checkpoint_every=10**9, **overrides)
    state = {"evals": 0, "last": None}
    t0 = time.perf_counter()

    def stop(tr: Trainer) -> bool:
        if tr.updates % eval_every:
            return False
        state["evals"] += 1
        state["last"] = hover_criterion(policy_of(tr), tr.task.observation, vehicle.airframe)
        return state["last"]["met"]

    with tempfile.TemporaryDirectory() as d:
        out = Path(d) if keep is None else keep / f"seed_{seed}"
        out.mkdir(exist_ok=True)
        tr = Trainer(cfg, TaskConfig(reward=reward, observation=observation, vehicle=vehicle),
                     seed, out)
        tr.run(stop)
    last = state["last"] or hover_criterion(policy_of(tr), tr.task.observation, vehicle.airframe)
    return {"seed": seed, "met": last["met"], "wall_s": round(tr.wall_s, 2),
            "wall_with_eval_s": round(time.perf_counter() - t0, 2), "env_steps": tr.env_steps,
            "ss_error_m": [round(x, 5) for x in last["ss_abs_error_m"]],
            "success_rate": last["success_rate"], "train_sps": round(tr.env_steps / tr.wall_s)}


def thesis_for(wall_s: float, seed: int, reward: str, vehicle: VehicleParams,
               observation: str = "base") -> dict:
    cfg = preset("thesis", checkpoint_every=10**9)
    with tempfile.TemporaryDirectory() as d:
        tr = Trainer(cfg, TaskConfig(reward=reward, observation=observation, vehicle=vehicle),
                     seed, d)
        tr.run(lambda t: t.wall_s >= wall_s)
    h = hover_criterion(policy_of(tr), tr.task.observation, vehicle.airframe)
    return {"wall_s": round(tr.wall_s, 2), "env_steps": tr.env_steps, "updates": tr.updates,
            "met": h["met"], "success_rate": h["success_rate"],
            "ss_error_m": [round(x, 5) for x in h["ss_abs_error_m"]]}


def main() -> None:
    ap = OneLineParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=integer(1), default=1, help="number of seeds (0, 1, ...)")
    ap.add_argument("--reward", choices=REWARDS, default="rp")
    ap.add_argument("--obs", choices=sorted(LAYOUTS), default="base",
                    help="observation layout the policy is trained on")
    ap.add_argument("--eval-every", type=integer(1), default=10,
                    help="updates between evaluations")
    ap.add_argument(
        "--max-steps", type=integer(1), default=1_500_000, help="give up after this many steps"
    )
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", type=parse_override,
                    help="override a field of the fast preset (repeatable)")
    ap.add_argument("--airframe", type=airframe_arg, default=None, help=AIRFRAME_HELP)
    ap.add_argument("--keep", type=Path, default=None, metavar="DIR",
                    help="keep each seed's run in DIR/seed_N (new folders; the checkpoint is "
                         "saved when the criterion is met)")
    ap.add_argument("--no-thesis", action="store_true",
                    help="skip the thesis-preset comparison run (saves its training time)")
    args = ap.parse_args()
    overrides = dict(args.set)
    vehicle = VehicleParams() if args.airframe is None else VehicleParams(airframe=args.airframe)
    if args.keep is not None and not args.keep.is_dir():
        ap.error(f"--keep: {args.keep} is not a folder")
    taken = [f"seed_{s}" for s in range(args.seeds)
             if args.keep is not None and (args.keep / f"seed_{s}").exists()]
    if taken:
        ap.error(f"--keep: {args.keep / taken[0]} exists (a kept run is never overwritten)")
    runs = [until_hover(s, args.reward, args.eval_every, args.max_steps, overrides, vehicle,
                        args.obs, args.keep) for s in range(args.seeds)]
    out = dict(runs[0]) if args.seeds == 1 else {"runs": runs}
    out["airframe"] = vehicle.airframe.name
    out["overrides"] = overrides
    out["reward"], out["observation"] = args.reward, args.obs
    if args.seeds > 1:
        out.update({f"median_{k}": statistics.median(r[k] for r in runs)
                    for k in ("wall_s", "env_steps", "wall_with_eval_s")})
        out["met_all"] = all(r["met"] for r in runs)
    raw = vec_sps(32, 5.0, vehicle)
    train_sps = statistics.median(r["train_sps"] for r in runs)
    out["raw_vec32_sps"] = round(raw)
    out["train_to_raw_ratio"] = round(train_sps / raw, 3)
    budget = out.get("median_wall_s", out.get("wall_s"))
    if not args.no_thesis:
        out["thesis_preset"] = thesis_for(budget, 0, args.reward, vehicle, args.obs)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
