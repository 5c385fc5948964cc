"""`quadpilot train` and `quadpilot eval`."""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from quadpilot.cli_args import (AIRFRAME_HELP, SEED, UsageError, airframe, input_file, integer,
                                number, output_file, output_folder)
from quadpilot.sim.contract import LAYOUTS
from quadpilot.sim.rewards import REWARDS
from quadpilot.sim.vec_env import TaskConfig
from quadpilot.sim.vehicle import DISTURBANCES, DomainRandomization, VehicleParams, covering
from quadpilot.artifacts import atomic_write_bytes, file_sha256, provenance
from quadpilot.train.config import PRESETS, PPOConfig, check_field, field_rule, preset
from quadpilot.train.tensorboard_log import check_tensorboard
from quadpilot.sim.flight import PerVehicle, fly_batch
from quadpilot.sim.metrics import flight_metrics, random_start_seeds, success_rate
from quadpilot.sim.scenarios import (COMPARISON, DEFAULT_EPISODES, EVAL_SCENARIOS, SCENARIOS,
                                     eval_task)



def register(sub) -> None:
    p = sub.add_parser("train", help="train a PPO policy", description="Train a Beta-PPO hover policy.")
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
    p.add_argument("--airframe", type=airframe, default=None, help=AIRFRAME_HELP)
    p.add_argument("--preset", default="fast", choices=PRESETS,
                   help="hyperparameter preset (default fast)")
    p.add_argument("--workers", type=integer(0), default=None,
                   help="rollout processes, 0: in this process (default: the preset's)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", type=parse_override,
                   help="override one PPOConfig field (repeatable), e.g. --set ent_coef=0")
    p.add_argument("--out", help="new run folder (its parent must exist)")
    p.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its last checkpoint")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (there is none either when stderr is not a terminal)")
    p.add_argument("--tensorboard", metavar="DIR", default=None,
                   help="also write the metrics.csv scalars as TensorBoard events into DIR "
                        "(needs the tensorboard package: pip install 'quadpilot[tensorboard]')")
    p.set_defaults(func=cmd_train)

    e = sub.add_parser("eval", help="evaluate a checkpoint (or the baseline) on a scenario")
    e.add_argument("checkpoint", nargs="?", default=None,
                   help="checkpoint.pt, 'baseline' for the classical controller, or a folder "
                        "with a generated policy.c, float or --quantize (default: the shipped "
                        "policy)")
    e.add_argument("--scenario", required=True,
                   help=f"one of {', '.join(EVAL_SCENARIOS)}; with --compare also 'all' (every "
                        "chapter-5 flight at both speeds, random starts nominal and perturbed, "
                        "wind, weak motor)")
    e.add_argument("--speed", type=number(0), default=0.2, help="target speed in m/s (default 0.2)")
    e.add_argument("--episodes", type=integer(1), default=None,
                   help="episodes (random, random_perturbed: 100; wind: 8, one wind heading each; "
                        "others: 1)")
    e.add_argument("--compare", metavar="CONTROLLER",
                   help="also fly CONTROLLER ('baseline' or a checkpoint) on the same episodes and "
                        "write both side by side into the one JSON")
    e.add_argument("--seed", type=SEED, default=0, help="seed of starts and of stochastic sampling")
    e.add_argument("--airframe", type=airframe, default=None,
                   help=AIRFRAME_HELP + "; a policy made for another is refused")
    e.add_argument("--stochastic", action="store_true", help="sample the Beta instead of its mean")
    e.add_argument("--json", required=True, help="output JSON file")
    e.add_argument("--plot", metavar="DIR", help="write PNG figures into DIR")
    e.set_defaults(func=cmd_eval)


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
        from quadpilot.train.ppo import task_from_dict
        ck = load_checkpoint(out / "checkpoint.pt")
        cfg, task, seed = PPOConfig.from_dict(ck["config"]), task_from_dict(ck["task"]), ck["seed"]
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


def _c_policy_controller(policy_dir: str, stochastic: bool):
    """A folder written by `quadpilot export c` (float or --quantize), flown through ctypes.
    (The one import of a later stage here: eval is where users compare what they deploy.)"""
    from quadpilot.export.ctypes_policy import CPolicy
    from quadpilot.sim.contract import LAYOUTS, obs_dim
    if stochastic:
        raise ValueError("--stochastic needs a checkpoint, not a generated C policy")
    policy = CPolicy(policy_dir)
    layout = next(name for name in LAYOUTS if obs_dim(name) == policy.obs_dim)
    return policy, {"controller": "c_policy", "policy_dir": str(policy_dir), "observation": layout}


def load_controller(spec: str, stochastic: bool, seed: int, airframe=None):
    """-> (flight-engine controller, description dict) for the airframe (None: ardrone2; the
    baseline is derived from it, a checkpoint made for another is refused). Batch controllers
    fly several episodes in one world; episode k of a stochastic policy samples from the stream
    seeded seed + k."""
    if spec == "baseline":
        from quadpilot.sim.baseline import CascadedPID
        if stochastic:
            raise ValueError("--stochastic needs a learned policy, not the baseline")
        return (PerVehicle(lambda k: CascadedPID(airframe=airframe)),
                {"controller": "baseline", "observation": "base"})
    if Path(spec).is_dir():
        return _c_policy_controller(spec, stochastic)
    from quadpilot.sim.contract import check_contract
    from quadpilot.train.checkpoint import load_checkpoint
    from quadpilot.train.controllers import StochasticController, TorchPolicy
    ck = load_checkpoint(spec)
    check_contract(ck["contract_hash"], f"checkpoint {spec!r}", airframe=airframe)
    desc = {"controller": "policy", "checkpoint": str(spec), "checkpoint_sha256": file_sha256(spec),
            "reward": ck.get("reward"), "train_seed": ck.get("seed"), "env_steps": ck.get("env_steps"),
            "observation": ck["observation"]}
    if stochastic:
        return PerVehicle(lambda k: StochasticController(ck, seed + k)), desc
    return TorchPolicy.from_checkpoint(ck), desc


def cmd_eval(args) -> int:
    if args.checkpoint is None:
        from quadpilot.resources import shipped_policy
        args.checkpoint = str(shipped_policy())
    if args.compare:
        result = compare(args)
        for key, pair in result["scenarios"].items():
            print(json.dumps({"scenario": key, **{who: headline(r) for who, r in pair.items()}}))
        return 0
    print(json.dumps(headline(evaluate(args))))
    return 0


def headline(result: dict) -> dict:
    """The one-line summary the eval command prints."""
    keys = ("scenario", "steps", "terminated", "ss_abs_error_m", "rms_error_m", "pwm_std",
            "success_rate")
    return {k: result[k] for k in keys if k in result}


def _check_eval_args(args) -> Path:
    if args.episodes is not None and args.episodes < 1:
        raise ValueError("--episodes must be >= 1")
    inputs = {flag: spec for flag, spec in (("checkpoint", args.checkpoint),
                                            ("--compare", getattr(args, "compare", None)))
              if spec not in (None, "baseline")}
    for flag, spec in inputs.items():  # a generated C policy folder: its policy.c
        input_file(flag, Path(spec) / "policy.c" if Path(spec).is_dir() else spec)
    out = output_file("--json", args.json, inputs)
    if args.plot:
        output_folder("--plot", args.plot)
    return out


def evaluate(args) -> dict:
    """The eval command without --compare and without its printing: writes args.json and
    returns its content."""
    if args.scenario not in EVAL_SCENARIOS:
        raise ValueError(f"--scenario must be one of {list(EVAL_SCENARIOS)}, got {args.scenario!r}")
    out = _check_eval_args(args)
    ctrl, desc = load_controller(args.checkpoint, args.stochastic, args.seed, args.airframe)
    result = fly_scenario(ctrl, desc, args.scenario, args.speed, args, plot=args.plot)
    atomic_write_bytes(out, (json.dumps(result, indent=1) + "\n").encode())
    return result


def compare(args) -> dict:
    """`quadpilot eval A --compare B`: both controllers on the same episodes of each scenario
    (`--scenario all`: sim.scenarios.COMPARISON), one JSON {"scenarios": {key: {"policy": ...,
    "baseline": ...}}} keyed by what each one is."""
    if args.stochastic:
        raise ValueError("--compare compares deterministic controllers: drop --stochastic")
    flights = COMPARISON if args.scenario == "all" else [(args.scenario, args.speed)]
    if flights[0][0] not in EVAL_SCENARIOS:
        raise ValueError(f"--scenario must be 'all' or one of {list(EVAL_SCENARIOS)}, "
                         f"got {args.scenario!r}")
    out = _check_eval_args(args)
    pair = [load_controller(spec, False, args.seed, args.airframe)
            for spec in (args.checkpoint, args.compare)]
    tags = [desc["controller"] for _, desc in pair]
    if tags[0] == tags[1]:
        tags = ["first", "second"]
    scenarios = {}
    for scenario, speed in flights:
        key = f"{scenario}_{speed:g}" if scenario in SCENARIOS else scenario  # speed matters there
        scenarios[key] = {tag: fly_scenario(ctrl, desc, scenario, speed, args, plot=args.plot)
                          for tag, (ctrl, desc) in zip(tags, pair)}
    result = {"compare": tags, "seed": args.seed, "scenarios": scenarios,
              "provenance": provenance()}
    atomic_write_bytes(out, (json.dumps(result, indent=1) + "\n").encode())
    return result


def fly_scenario(ctrl, desc: dict, scenario: str, speed: float, args,
                 plot: str | None = None) -> dict:
    """Fly one scenario's episodes (seeded args.seed, args.seed + 1, ...) -> its eval JSON."""
    random = scenario.startswith("random")
    n = args.episodes or DEFAULT_EPISODES.get(scenario, 1)
    # the layout the policy was trained on, on the airframe asked for
    task = eval_task(scenario, speed, desc["observation"], args.airframe)
    flights = fly_batch(ctrl, task, random_start_seeds(n, args.seed))
    episodes = [flight_metrics(f) for f in flights]
    summary = {key: (np.mean([e[key] for e in episodes], axis=0).tolist()
                     if isinstance(episodes[0][key], list) else float(np.mean([e[key] for e in episodes])))
               for key in episodes[0] if key not in ("steps", "terminated")}
    af = task.vehicle.airframe
    result = {**desc, "airframe": af.name, "airframe_digest": af.digest(),
              "scenario": scenario, "speed": speed, "seed": args.seed,
              "stochastic": args.stochastic, "n_episodes": n, **summary,
              "steps": episodes[0]["steps"] if n == 1 else float(np.mean([e["steps"] for e in episodes])),
              "terminated": episodes[0]["terminated"] if n == 1 else int(sum(e["terminated"] for e in episodes)),
              "episodes": episodes, "provenance": provenance()}
    if random:
        result["success_rate"] = success_rate(flights, task)
    if plot:
        from quadpilot.train.plots import plot_flight
        name = f"{desc['controller']}_{scenario}" + ("" if random else f"_{speed:g}")
        title = f"{desc['controller']} ({'stochastic' if args.stochastic else 'deterministic'}), {scenario}"
        result["plots"] = [str(p) for p in plot_flight(flights[0], plot, name, title)]
    return result
