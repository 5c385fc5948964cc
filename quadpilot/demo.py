"""`quadpilot demo`: the main job end to end on the shipped policy."""

from __future__ import annotations

from pathlib import Path

from train.checkpoint import load_checkpoint

ROOT = Path(__file__).resolve().parent.parent
SHIPPED_POLICY = ROOT / "policies" / "hover_rp" / "checkpoint.pt"


def register(sub) -> None:
    p = sub.add_parser("demo", help="fly the shipped policy and the baseline, print what happened")
    p.add_argument("--out", default=str(ROOT / "runs" / "demo"), help="output folder")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args) -> int:
    from train.cli import cmd_eval
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    load_checkpoint(SHIPPED_POLICY)
    for who in ("baseline", str(SHIPPED_POLICY)):
        for scenario, speed in (("hover", 0.2), ("step", 0.2), ("square", 0.2), ("random", 0.2)):
            tag = "baseline" if who == "baseline" else "policy"
            ns = type("A", (), dict(checkpoint=who, scenario=scenario, speed=speed, episodes=None,
                                   seed=0, stochastic=False, json=str(out / f"{tag}_{scenario}.json"),
                                   plot=str(out / "plots")))
            print(f"{tag:8s} ", end="", flush=True)
            cmd_eval(ns)
    print(f"JSON and plots in {out}")
    return 0

