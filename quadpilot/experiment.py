"""`quadpilot experiment thesis`: the thesis's 15 controllers (3 rewards x 5 seeds), every
chapter-5 evaluation and the deployment of each, resumable, on a process pool or a Ray cluster.

DIR/experiment.json records the plan and every session (wall time, provenance); DIR/baseline/
holds the classical baseline's evaluations; DIR/runs/<reward>_seed<N>[_<variant>]/ one run each
(see quadpilot.runs). Finished runs (a done.json that verifies) are never redone; unfinished
ones resume from their checkpoint. Everything is validated before anything is written, the
manifest included: a malformed experiment.json is refused, never rewritten.
"""

from __future__ import annotations

import os
import re
import sys
import time
from pathlib import Path

from quadpilot.backends import (
    BACKENDS, check_reachable, import_ray, on_loopback, run_local, run_ray
)
from quadpilot.base.json_doc import json_bytes
from quadpilot.base.schema import read_json
from quadpilot.runs import BASELINE, VARIANTS, RunSpec, check_resumable, verified_done
from quadpilot.sim.rewards import THESIS_REWARDS, check_reward
from quadpilot.base.artifacts import atomic_write_bytes, provenance
from quadpilot.base.cli_args import integer
from quadpilot.sim.airframe import AIRFRAME_HELP, airframe_arg

DEFAULT_STEPS = 1_500_000
"""Steps per controller: two trainings at a time run at about 15 k steps/s each on 2 cores, so the
15 controllers with their evaluations take about a quarter of an hour, half the 30-minute budget."""

MANIFEST = "experiment.json"
RUN_NAME = re.compile(r"[A-Za-z0-9_]{1,64}\Z")


def _csv(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def register(sub) -> None:
    p = sub.add_parser("experiment", help="train and evaluate the thesis's controllers (chapter 5)")
    esub = p.add_subparsers(dest="experiment_name", required=True)
    t = esub.add_parser(
        "thesis",
        help="3 rewards x N seeds, every chapter-5 evaluation, deployment",
        description="Train 3 rewards x N seeds (thesis: 15 controllers), run every chapter-5 "
        "evaluation and the deployment on each. Resumable: finished runs are kept, "
        "unfinished ones continue from their checkpoint.",
    )
    t.add_argument(
        "--out", required=True, metavar="DIR", help="experiment folder (created; reused to resume)"
    )
    t.add_argument(
        "--seeds", type=integer(1), default=5, help="seeds per reward (default 5: seeds 0..4)"
    )
    t.add_argument("--airframe", type=airframe_arg, default=None, help=AIRFRAME_HELP)
    t.add_argument(
        "--rewards", default=",".join(THESIS_REWARDS),
        help="comma-separated rewards (default rp,rpi,rpid)"
    )
    t.add_argument(
        "--steps", type=integer(1), default=DEFAULT_STEPS,
        help=f"environment steps per controller (default {DEFAULT_STEPS})"
    )
    t.add_argument(
        "--workers", type=integer(1), default=os.cpu_count() or 1,
        help="runs in parallel (default: the CPU count)"
    )
    t.add_argument(
        "--backend", choices=BACKENDS, default="local", help="local process pool or a Ray cluster"
    )
    t.add_argument(
        "--address", default=None, metavar="HOST:PORT", help="join this Ray cluster (--backend ray)"
    )
    t.add_argument(
        "--variants",
        default="",
        help="also train rp with these variants, comma-separated: "
        f"{', '.join(v for v in VARIANTS if v)} (integral observation, domain randomisation)",
    )
    t.set_defaults(func=cmd_thesis)


def plan(args) -> list[RunSpec]:
    rewards = [check_reward(r) for r in _csv(args.rewards)]
    if set(rewards) - set(THESIS_REWARDS):  # the experiment reproduces the thesis's comparison
        raise ValueError(
            f"--rewards takes the thesis's {list(THESIS_REWARDS)}, got {args.rewards!r}"
        )
    variants = _csv(args.variants)
    bad = [v for v in variants if v not in VARIANTS or not v]
    if not rewards or bad:
        raise ValueError(
            f"--rewards needs at least one of {list(THESIS_REWARDS)}; --variants must be from "
            f"{[v for v in VARIANTS if v]}, got {bad}"
        )
    if args.seeds < 1 or args.steps < 1 or args.workers < 1:
        raise ValueError("--seeds, --steps and --workers must be >= 1")
    if args.address and args.backend != "ray":
        raise ValueError("--address joins a Ray cluster: it needs --backend ray")
    root = str(Path(args.out))
    af = args.airframe
    specs = [RunSpec("rp", 0, BASELINE, 0, root, af)]
    specs += [RunSpec(r, s, "", args.steps, root, af) for r in rewards for s in range(args.seeds)]
    specs += [RunSpec("rp", s, v, args.steps, root, af)
              for v in variants for s in range(args.seeds)]
    return specs


def read_manifest(out: Path) -> dict:
    """DIR/experiment.json checked (runs: names, steps, sessions with their start times), or
    an empty one for a new folder; a malformed one is refused (one line), never rewritten."""
    path = out / MANIFEST
    if not path.exists():
        return {"runs": [], "sessions": []}
    doc = read_json(path, repr(str(path)))
    for name in doc["runs"].elements():
        if not RUN_NAME.match(name.text()):
            raise name.fail(f"{name.value!r} is not a run name (letters, digits, underscores)")
    doc["steps"].integer(minimum=1)
    for session in doc["sessions"].elements():
        session["started_utc"].text()
    return doc.value


def _write_manifest(out: Path, specs, args, session: dict) -> None:
    old = read_manifest(out)
    manifest = {"runs": sorted(set(old["runs"]) | {s.name for s in specs}),
                "steps": args.steps, "sessions": old["sessions"]}
    manifest["sessions"] = [
        x for x in manifest["sessions"] if x["started_utc"] != session["started_utc"]
    ] + [session]
    atomic_write_bytes(out / MANIFEST, json_bytes(manifest))


def cmd_thesis(args) -> int:
    specs = plan(args)
    out = Path(args.out)
    if not out.parent.is_dir():
        raise FileNotFoundError(f"--out: parent folder {str(out.parent)!r} does not exist")
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out: {str(out)!r} is not a folder")
    read_manifest(out)   # a malformed manifest stops the command before anything is written
    for s in specs:
        check_resumable(s)
    if args.backend == "ray":
        if args.address:  # before importing Ray: a plain socket gives one clear error
            check_reachable(args.address)
        import_ray(loopback=on_loopback(args.address))
    todo = [s for s in specs if verified_done(s, say=True) is None]
    (out / "runs").mkdir(parents=True, exist_ok=True)
    session = {
        "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "backend": args.backend,
        "workers": args.workers, "runs_to_do": [s.name for s in todo], "provenance": provenance()
    }
    _write_manifest(out, specs, args, session)
    print(
        f"experiment {out}: {len(specs)} runs, {len(specs) - len(todo)} finished already, "
        f"{len(todo)} to do ({args.steps} steps each, {args.workers} in parallel, "
        f"backend {args.backend})",
        file=sys.stderr,
    )
    t0, failures, finished = time.perf_counter(), [], 0

    def on_result(spec, summary, error):
        nonlocal finished
        finished += 1
        elapsed = time.perf_counter() - t0
        if error:
            failures.append(f"{spec.name}: {error}")
            print(
                f"[{finished}/{len(todo)} {elapsed:6.0f} s] {spec.name} FAILED: {error}",
                file=sys.stderr,
            )
        else:
            ss = ", ".join(f"{e:.4f}" for e in summary["ss_abs_error_m"])
            print(
                f"[{finished}/{len(todo)} {elapsed:6.0f} s] {spec.name} done in "
                f"{summary['run_wall_s']:.0f} s: hover |ss error| ({ss}) m, random-start success "
                f"{summary['random_start_success']:.2f}",
                file=sys.stderr,
            )

    if todo:
        if args.backend == "ray":
            session["ray_gcs_address"] = run_ray(todo, args.workers, on_result, args.address)
        else:
            run_local(todo, args.workers, on_result)
    session |= {"wall_s": round(time.perf_counter() - t0, 1), "failed": failures}
    _write_manifest(out, specs, args, session)
    if failures:
        raise RuntimeError(
            f"{len(failures)} of {len(todo)} runs failed ({'; '.join(failures)[:500]}); "
            f"rerun the same command to retry them"
        )
    print(f"experiment {out}: all {len(specs)} runs finished in {session['wall_s']:.0f} s; "
          f"next: quadpilot report {out}", file=sys.stderr)
    return 0
