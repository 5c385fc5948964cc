"""`quadpilot train`."""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import fields, replace
from pathlib import Path

from quadpilot.base.cli_args import SEED, UsageError, input_file, integer, output_folder
from quadpilot.sim.airframe import AIRFRAME_HELP, airframe_arg
from quadpilot.sim.contract import LAYOUTS
from quadpilot.sim.rewards import REWARDS
from quadpilot.sim.vec_env import TaskConfig
from quadpilot.sim.vehicle import DISTURBANCES, DomainRandomization, VehicleParams, covering
from quadpilot.train.config import PRESETS, PPOConfig, check_field, field_rule, preset
from quadpilot.train.tensorboard_log import check_tensorboard


def register(sub) -> None:
    p = sub.add_parser(
        "train", help="train a PPO policy", description="Train a Beta-PPO hover policy."
    )
    p.add_argument("--reward", default="rp", choices=REWARDS, help="reward (default rp)")
    p.add_argument("--seed", type=SEED, default=0, help="random seed, 0..2^32-1 (default 0)")
    p.add_argument("--steps", type=integer(1), default=None,
                   help="environment steps in all (default: the preset's); with --resume, the "
                        "new total that extends the run")
    p.add_argument("--obs", default="base", choices=LAYOUTS,
                   help="observation layout: base (thesis, 18) or integral (21)")
    p.add_argument("--domain-rand", action="store_true",
                   help="randomise mass, thrust gain, motor lag and sensor noise per episode "
                        "(ranges: sim.vehicle.DomainRandomization); with --disturbances, both")
    p.add_argument("--disturbances", action="store_true",
                   help="constant per-episode disturbances only: steady wind, mass and thrust gain "
                        "(sim.vehicle.DISTURBANCES; what the integral observation is trained "
                        "against); with --domain-rand, every range covering both (the shipped "
                        "policy's training)")
    p.add_argument("--airframe", type=airframe_arg, default=None, help=AIRFRAME_HELP)
    p.add_argument("--preset", default="fast", choices=PRESETS,
                   help="hyperparameter preset (default fast)")
    p.add_argument("--workers", type=integer(0), default=None,
                   help="rollout processes, 0: in this process (default: the preset's)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", type=parse_override,
                   help="override one PPOConfig field (repeatable), e.g. --set ent_coef=0")
    p.add_argument("--out", help="new run folder (its parent must exist)")
    p.add_argument(
        "--resume", metavar="DIR", help="continue the run in DIR from its last checkpoint"
    )
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (there is none either when stderr is not a terminal)")
    p.add_argument("--tensorboard", metavar="DIR", default=None,
                   help="also write the metrics.csv scalars as TensorBoard events into DIR "
                        "(needs the tensorboard package: pip install 'quadpilot[tensorboard]')")
    p.set_defaults(func=cmd_train)


def parse_override(item: str) -> tuple[str, object]:
    """One --set KEY=VALUE -> (PPOConfig field, value), checked against what the field takes.
    VALUE is JSON (a number, true/false, a list, null); the activation is a plain name."""
    key, sep, raw = item.partition("=")
    names = [f.name for f in fields(PPOConfig)]
    if not sep or key not in names:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE with KEY one of {', '.join(names)}; "
                                         f"got {item!r}")
    words, _ = field_rule(key)
    if key == "activation":
        value = raw
    else:
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            raise argparse.ArgumentTypeError(f"{key} takes {words}, got {raw!r}") from None
    try:
        value = check_field(key, value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{key} takes {words}, got {raw!r}") from None
    return key, tuple(value) if isinstance(value, list) else value


def cmd_train(args) -> int:
    if bool(args.out) == bool(args.resume):
        raise UsageError("give exactly one of --out DIR (new run) or --resume DIR")
    if args.tensorboard:
        output_folder("--tensorboard", args.tensorboard)
        check_tensorboard()
    if args.resume:
        if args.set or args.workers is not None or args.airframe is not None:
            raise UsageError("--set, --workers and --airframe configure a new run (--out DIR); "
                             "a resumed run "
                             "keeps its own configuration (only --steps can extend it)")
        out = Path(args.resume)
        input_file("--resume", out / "checkpoint.pt")
        from quadpilot.train.checkpoint import load_checkpoint
        from quadpilot.train.ppo import saved_config, task_from_dict
        ck = load_checkpoint(out / "checkpoint.pt", resumable=True)
        cfg, task, seed = saved_config(ck["config"]), task_from_dict(ck["task"]), ck["seed"]
        preset_name = ck.get("preset")  # the run's own preset, not this command line's default
        done = int(ck["env_steps"])
        if args.steps is not None:
            if args.steps <= done:
                raise UsageError(f"--steps {args.steps}: the run in {str(out)!r} has done {done} "
                                 f"steps already; give a larger total to extend it")
            print(f"extending {out} from {cfg.total_steps} to {args.steps} steps in all "
                  f"({done} done)", file=sys.stderr)
            cfg = replace(cfg, total_steps=args.steps)
        elif done >= cfg.total_steps:
            raise UsageError(f"--resume: the run in {str(out)!r} is finished ({done} of "
                             f"{cfg.total_steps} steps); extend it with --steps N")
    else:
        out = Path(args.out)
        chosen = [dr for on, dr in ((args.domain_rand, DomainRandomization()),
                                    (args.disturbances, DISTURBANCES)) if on]
        domain_rand = covering(*chosen) if chosen else None
        vehicle = VehicleParams(airframe=args.airframe) if args.airframe else VehicleParams()
        task = TaskConfig(reward=args.reward, observation=args.obs, domain_rand=domain_rand,
                          vehicle=vehicle)
        seed, preset_name = args.seed, args.preset
        flags = {"total_steps": ("--steps", args.steps), "n_workers": ("--workers", args.workers)}
        overrides = {key: value for key, (_, value) in flags.items() if value is not None}
        for key, _ in args.set:
            if key in overrides:
                raise UsageError(f"--set {key} and {flags[key][0]} both given: give one")
        cfg = preset(args.preset, **dict(args.set), **overrides)
        output_folder("--out", out)
        if (out / "checkpoint.pt").exists():
            raise UsageError(f"--out: {str(out)!r} already holds a run (use --resume {out})")
    from quadpilot.train.ppo import Trainer
    trainer = Trainer(cfg, task, seed, out, resume=bool(args.resume), progress=not args.no_progress,
                      extra_meta={"preset": preset_name}, tensorboard=args.tensorboard)
    out.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    trainer.run()
    last = trainer.rows[-1]
    print(f"trained {trainer.env_steps} steps in {time.perf_counter() - t0:.1f} s; mean return "
          f"{last['mean_return_100']:.1f}; checkpoint {out / 'checkpoint.pt'}")
    return 0
