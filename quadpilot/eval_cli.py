"""`quadpilot eval`: the command line of quadpilot/scenario_eval.py (imports nothing heavy)."""

from __future__ import annotations

from pathlib import Path

from quadpilot.base.cli_args import SEED, integer, number
from quadpilot.sim.airframe import AIRFRAME_HELP, airframe_arg
from quadpilot.base.json_doc import json_text
from quadpilot.sim.scenarios import EVAL_SCENARIOS


def register(sub) -> None:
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
    e.add_argument("--airframe", type=airframe_arg, default=None,
                   help=AIRFRAME_HELP + "; a policy made for another is refused")
    e.add_argument("--stochastic", action="store_true", help="sample the Beta instead of its mean")
    e.add_argument("--json", required=True, help="output JSON file")
    e.add_argument("--plot", metavar="DIR", help="write PNG figures into DIR")
    e.set_defaults(func=cmd_eval)


def cmd_eval(args) -> int:
    from quadpilot.base.resources import shipped_policy
    from quadpilot.scenario_eval import EvalRequest, compare, evaluate, headline
    controller = str(shipped_policy()) if args.checkpoint is None else args.checkpoint
    req = EvalRequest(controller=controller, scenario=args.scenario, json=Path(args.json),
                      speed=args.speed, episodes=args.episodes, seed=args.seed,
                      stochastic=args.stochastic, compare=args.compare,
                      plot=Path(args.plot) if args.plot else None, airframe=args.airframe)
    if req.compare:
        result = compare(req)
        for key, pair in result["scenarios"].items():
            line = {"scenario": key, **{who: headline(r) for who, r in pair.items()}}
            print(json_text(line, indent=None))
        return 0
    print(json_text(headline(evaluate(req)), indent=None))
    return 0
