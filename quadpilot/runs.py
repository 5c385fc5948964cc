"""One run of the experiment: train (or resume) -> chapter-5 evaluations -> deployment -> done.

A run folder holds checkpoint.pt, metrics.csv, evals.json, traces.npz, deploy/ and, written last
and atomically, done.json. A folder without done.json is finished from its checkpoint; so is one
whose done.json does not verify (`check_done`: it parses, names its run, and the outputs it
vouches for exist and parse, evals.json with the SHA-256 it records). The baseline "run" has no
training and no deployment.
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from quadpilot.base.json_doc import json_bytes
from quadpilot.base.schema import SchemaError, read_json
from quadpilot.sim.vec_env import TaskConfig
from quadpilot.sim.vehicle import DISTURBANCES, DomainRandomization
from quadpilot.artifacts import atomic_write_bytes, file_sha256, provenance
from quadpilot.train.config import PPOConfig, preset

DONE = "done.json"
BASELINE = "baseline"
VARIANTS = {"": {}, "integral": {"observation": "integral", "domain_rand": DISTURBANCES},
            "dr": {"domain_rand": DomainRandomization()}}
"""Training variants beyond the thesis: the integral-of-error observation (trained against
constant disturbances, the offsets an integrator removes), and domain randomisation."""


WIDE_START_FRACTION = 0.3
"""Of each controller's training starts, drawn uniformly inside a 3 m ball (the rest are the
thesis's starts). Chapter 5's step response starts 3 m from the target, which no thesis start
comes near: trained on thesis starts alone, every controller crashed in it. With 0.1, one rp
seed-0 probe of 1.5 M steps still crashed; with 0.3 it flew it."""


@dataclass(frozen=True)
class RunSpec:
    reward: str
    seed: int
    variant: str  # "" (thesis), "integral", "dr", or BASELINE
    steps: int
    root: str  # the experiment folder

    @property
    def name(self) -> str:
        if self.variant == BASELINE:
            return BASELINE
        return f"{self.reward}_seed{self.seed}" + (f"_{self.variant}" if self.variant else "")

    @property
    def folder(self) -> Path:
        return Path(self.root) / ("" if self.variant == BASELINE else "runs") / self.name

    def ppo_config(self) -> PPOConfig:
        # One process per training (the pool gives the parallelism), with the fast preset's batch
        # of 64 vehicles x 64 steps; checkpoints every 5 updates (a kill loses at most 5).
        return preset("fast", total_steps=self.steps, n_workers=0, envs_per_worker=64, checkpoint_every=5,
                      wide_start_fraction=WIDE_START_FRACTION)

    def task(self) -> TaskConfig:
        # As the trainer records it: the wide starts are a training setting copied into the task.
        return TaskConfig(reward=self.reward, wide_start_fraction=self.ppo_config().wide_start_fraction,
                          **VARIANTS[self.variant])


def check_resumable(spec: RunSpec) -> None:
    """Raise if the run folder holds a training of another configuration (never overwrite it)."""
    if spec.variant == BASELINE or not (spec.folder / "checkpoint.pt").exists():
        return
    from quadpilot.train.checkpoint import load_checkpoint
    from quadpilot.train.ppo import task_from_dict
    ck = load_checkpoint(spec.folder / "checkpoint.pt", resumable=True)
    task = task_from_dict(ck["task"])
    same = PPOConfig.from_dict(ck["config"]) == spec.ppo_config() and task == spec.task()
    if not same or ck["seed"] != spec.seed:
        raise ValueError(f"run folder {str(spec.folder)!r} was trained with another configuration "
                         f"(steps, observation layout, reward, seed or variant): use another --out")


def _train(spec: RunSpec) -> dict:
    from quadpilot.train.ppo import Trainer
    resume = (spec.folder / "checkpoint.pt").exists()
    trainer = Trainer(spec.ppo_config(), spec.task(), spec.seed, spec.folder, resume=resume,
                      extra_meta={"preset": "fast", "experiment_run": spec.name})
    trainer.run()
    trainer.save()  # also when resuming a finished training: metrics.csv is rewritten the same
    return {"env_steps": trainer.env_steps, "train_wall_s": trainer.wall_s, "resumed": resume,
            "final_mean_return_100": trainer.rows[-1]["mean_return_100"]}


def check_done(folder: Path, name: str) -> dict:
    """The run's done.json summary, verified: it parses and names this run, and the outputs it
    vouches for exist and parse (evals.json with the recorded SHA-256); SchemaError if not."""
    done = read_json(folder / DONE, repr(str(folder / DONE)))
    done["run"].choice((name,))
    done["run_wall_s"].number(0)
    done["ss_abs_error_m"].numbers(3)
    done["random_start_success"].number(0)
    sha = done["evals_sha256"].text()
    policy = name != BASELINE
    needed = ["evals.json", "traces.npz"] + (["metrics.csv", "checkpoint.pt"] if policy else [])
    missing = [n for n in needed if not (folder / n).is_file()]
    if missing:
        raise SchemaError(f"{str(folder / DONE)!r} vouches for {', '.join(missing)}, missing")
    if file_sha256(folder / "evals.json") != sha:
        raise SchemaError(f"{str(folder / 'evals.json')!r} is not the file {DONE} vouches for "
                          "(its SHA-256 differs)")
    from quadpilot.evals import check_evals
    check_evals(read_json(folder / "evals.json", repr(str(folder / "evals.json"))), policy)
    return done.value


def verified_done(spec: RunSpec, *, say: bool = False) -> dict | None:
    """check_done's summary, or None: the run is to be done (again; `say` prints why)."""
    if not (spec.folder / DONE).exists():
        return None
    try:
        return check_done(spec.folder, spec.name)
    except SchemaError as exc:
        if say:
            print(f"run {spec.name}: {exc}; doing it again", file=sys.stderr)
        return None


def run(spec: RunSpec) -> dict:
    """Do what is left of one run; returns its done.json summary."""
    import torch
    torch.set_num_threads(1)  # the pool runs one training per core
    folder = spec.folder
    summary = verified_done(spec)
    if summary is not None:
        return summary
    from quadpilot.evals import Candidate, evaluate, traces_bytes
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    meta = {"run": spec.name, "spec": asdict(spec), "reward": spec.reward, "seed": spec.seed,
            "variant": spec.variant}
    if spec.variant == BASELINE:
        evals, traces = evaluate(Candidate.baseline())
        meta |= {"controller": "baseline", "observation": "base"}
    else:
        meta |= {"controller": "policy", **_train(spec)}
        from quadpilot.train.checkpoint import load_checkpoint  # torch: not for `--help`
        ckpt_path = folder / "checkpoint.pt"
        ck = load_checkpoint(ckpt_path)
        dr = spec.task().domain_rand  # the ranges trained against (None: the nominal vehicle)
        meta |= {"observation": ck.get("observation", "base"), "domain_rand": asdict(dr) if dr else None,
                 "checkpoint_sha256": file_sha256(ckpt_path), "contract_hash": ck["contract_hash"]}
        evals, traces = evaluate(Candidate.from_checkpoint(ck))
        from quadpilot.deploy import deploy
        evals["deploy"] = deploy(ckpt_path, folder / "deploy")
    evals = {**meta, **evals, "run_wall_s": time.perf_counter() - t0, "provenance": provenance()}
    atomic_write_bytes(folder / "traces.npz", traces_bytes(traces))
    atomic_write_bytes(folder / "evals.json", json_bytes(evals))
    summary = {"run": spec.name, "run_wall_s": evals["run_wall_s"],
               "ss_abs_error_m": evals["flights"]["hover_0.2"]["ss_abs_error_m"],
               "random_start_success": evals["random_start_success"],
               "evals_sha256": file_sha256(folder / "evals.json")}
    atomic_write_bytes(folder / DONE, json_bytes(summary))
    return summary
