"""Loading and checking an experiment folder for the report (nothing is written here).

Refuses, with one line naming the folder: a missing folder, one without experiment.json, a run
without done.json (unfinished) or whose done.json does not verify (quadpilot.runs.check_done),
files whose structure is not the one their writer gives them (the file and the key named), and
a run whose observation layout or contract hash is not the one its variant and this version of
the code use.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadpilot.evals import load_traces
from quadpilot.base.schema import SchemaError, read_json
from quadpilot.experiment import read_manifest
from quadpilot.runs import BASELINE, DONE, VARIANTS, check_done
from quadpilot.sim.contract import contract_hash


@dataclass
class Run:
    name: str
    reward: str
    seed: int
    variant: str
    evals: dict
    metrics: list[dict]
    folder: Path
    _traces: dict | None = None

    @property
    def traces(self) -> dict:
        if self._traces is None:
            self._traces = load_traces(self.folder / "traces.npz")
        return self._traces

    def flight(self, key: str) -> dict:
        t = self.traces
        return {k: t[f"{key}/{k}"] for k in ("position", "target", "pwm")}


METRICS_READ = ("env_steps", "wall_s", "mean_return_100")
"""The metrics.csv columns the report reads."""


def _read_metrics(path: Path) -> list[dict]:
    """metrics.csv as numbers (NaN allowed: no return before the first episode ends)."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise SchemaError(f"{str(path)!r} cannot be read as CSV ({exc})") from None
    out = []
    for i, row in enumerate(rows):
        values = {}
        for key in METRICS_READ:
            raw = row.get(key)
            try:
                values[key] = float(raw)
            except (TypeError, ValueError):
                raise SchemaError(f"{str(path)!r}: row {i + 1} key {key!r} must be a number, "
                                  f"not {raw!r}") from None
            if math.isinf(values[key]):
                raise SchemaError(f"{str(path)!r}: row {i + 1} key {key!r} is infinite")
        out.append(values)
    return out


def load_run(folder: Path, root: Path) -> Run:
    hint = f"run `quadpilot experiment thesis --out {root}` again to finish it"
    if not (folder / DONE).is_file():
        raise ValueError(f"run {str(folder)!r} is missing or unfinished (no {DONE}): {hint}")
    try:
        check_done(folder, folder.name)   # evals.json's structure included
    except SchemaError as exc:
        raise SchemaError(f"{exc}: {hint} (it redoes this run)") from None
    evals = read_json(folder / "evals.json").value
    variant = evals["variant"]
    if variant not in VARIANTS and variant != BASELINE:
        raise SchemaError(f"{str(folder / 'evals.json')!r}: key 'variant' {variant!r} is not one "
                          f"of {[v for v in VARIANTS if v]} or {BASELINE!r}")
    if variant != BASELINE:
        layout = VARIANTS[variant].get("observation", "base")
        if evals.get("observation") != layout or evals.get("contract_hash") != contract_hash(layout):
            raise ValueError(f"run {str(folder)!r} was trained with observation layout "
                             f"{evals.get('observation')!r} (contract {str(evals.get('contract_hash'))[:12]}), "
                             f"not this version's {layout!r} layout: use a new experiment folder")
    metrics = [] if variant == BASELINE else _read_metrics(folder / "metrics.csv")
    return Run(evals["run"], evals["reward"], evals["seed"], variant, evals, metrics, folder)


def load_experiment(root: str | Path) -> tuple[dict, list[Run], Run]:
    """-> (manifest, policy runs sorted by variant/reward/seed, baseline run)."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"experiment folder {str(root)!r} does not exist")
    if not (root / "experiment.json").is_file():
        raise ValueError(f"{str(root)!r} is not an experiment folder (no experiment.json): "
                         f"create it with `quadpilot experiment thesis --out {root}`")
    manifest = read_manifest(root)
    runs = [load_run(root / "runs" / n if n != BASELINE else root / BASELINE, root)
            for n in manifest["runs"]]
    baseline = [r for r in runs if r.variant == BASELINE]
    if not baseline:
        raise ValueError(f"{str(root)!r} has no baseline run")
    order = {"": 0, "integral": 1, "dr": 2}
    policies = sorted((r for r in runs if r.variant != BASELINE),
                      key=lambda r: (order.get(r.variant, 9), r.reward, r.seed))
    return manifest, policies, baseline[0]


def learning_curve(runs: list[Run]) -> dict:
    """Mean and 95 % band over seeds of mean_return_100, on the updates all runs reached."""
    from quadpilot.stats import ci95_t
    n = min(len(r.metrics) for r in runs)
    returns = np.array([[row["mean_return_100"] for row in r.metrics[:n]] for r in runs])
    steps = np.array([row["env_steps"] for row in runs[0].metrics[:n]])
    valid = ~np.isnan(returns).any(axis=0)  # before the first episode ends there is no return
    returns, steps = returns[:, valid], steps[valid]
    return {"steps": steps, "mean": returns.mean(axis=0), "half": ci95_t(returns), "n": len(runs)}


def first_crossing(run: Run, threshold: float) -> dict:
    """Steps and training wall time at which mean_return_100 first reached `threshold`."""
    for row in run.metrics:
        if row["mean_return_100"] >= threshold:
            return {"env_steps": int(row["env_steps"]), "wall_s": row["wall_s"]}
    return {"env_steps": None, "wall_s": None}
