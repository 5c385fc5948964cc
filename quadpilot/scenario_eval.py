"""`quadpilot eval` as a function: fly a controller on a scenario's episodes (or two controllers
side by side), write the JSON, return it. The command line (quadpilot/eval_cli.py) and the demo
both build an `EvalRequest` and call `evaluate` or `compare`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadpilot.base.artifacts import atomic_write_bytes, file_sha256, provenance
from quadpilot.base.cli_args import input_file, output_file, output_folder
from quadpilot.base.json_doc import json_bytes
from quadpilot.sim.airframe import Airframe
from quadpilot.sim.flight import PerVehicle, fly_batch
from quadpilot.sim.metrics import flight_metrics, random_start_seeds, success_rate
from quadpilot.sim.scenarios import (COMPARISON, DEFAULT_EPISODES, EVAL_SCENARIOS, eval_task,
                                     flight_key)

BASELINE = "baseline"
"""The controller name of the classical cascaded PID (sim/baseline.py)."""


@dataclass(frozen=True)
class EvalRequest:
    """One evaluation: `controller` (and `compare`, when given) is a checkpoint.pt, "baseline"
    or a folder written by `quadpilot export c`; `scenario` one of EVAL_SCENARIOS (with
    `compare` also "all": sim.scenarios.COMPARISON); episode k is seeded `seed + k`."""

    controller: str
    scenario: str
    json: Path
    speed: float = 0.2
    episodes: int | None = None
    seed: int = 0
    stochastic: bool = False
    compare: str | None = None
    plot: Path | None = None
    airframe: Airframe | None = None
    """The vehicle flown (None: ardrone2); a checkpoint made for another is refused."""


def _c_policy_controller(policy_dir: str, stochastic: bool):
    """A folder written by `quadpilot export c` (float or --quantize), flown through ctypes."""
    from quadpilot.c_runtime.ctypes_policy import CPolicy
    from quadpilot.sim.contract import LAYOUTS, obs_dim
    if stochastic:
        raise ValueError("--stochastic needs a checkpoint, not a generated C policy")
    policy = CPolicy(policy_dir)
    layout = next(name for name in LAYOUTS if obs_dim(name) == policy.obs_dim)
    return policy, {"controller": "c_policy", "policy_dir": str(policy_dir), "observation": layout}


def load_controller(spec: str, stochastic: bool, seed: int, airframe: Airframe | None = None):
    """-> (flight-engine controller, description dict) for the airframe (None: ardrone2; the
    baseline is derived from it, a checkpoint made for another is refused). Batch controllers
    fly several episodes in one world; episode k of a stochastic policy samples from the stream
    seeded seed + k."""
    if spec == BASELINE:
        from quadpilot.sim.baseline import CascadedPID
        if stochastic:
            raise ValueError("--stochastic needs a learned policy, not the baseline")
        return (PerVehicle(lambda k: CascadedPID(airframe=airframe)),
                {"controller": BASELINE, "observation": "base"})
    if Path(spec).is_dir():
        return _c_policy_controller(spec, stochastic)
    from quadpilot.sim.contract import check_contract
    from quadpilot.train.checkpoint import load_checkpoint
    from quadpilot.train.controllers import StochasticController, TorchPolicy
    ck = load_checkpoint(spec)
    check_contract(ck["contract_hash"], f"checkpoint {spec!r}", airframe=airframe)
    desc = {"controller": "policy", "checkpoint": str(spec), "checkpoint_sha256": file_sha256(spec),
            "reward": ck.get("reward"), "train_seed": ck.get("seed"),
            "env_steps": ck.get("env_steps"), "observation": ck["observation"]}
    if stochastic:
        return PerVehicle(lambda k: StochasticController(ck, seed + k)), desc
    return TorchPolicy.from_checkpoint(ck), desc


def headline(result: dict) -> dict:
    """The one-line summary the eval command prints."""
    keys = ("scenario", "steps", "terminated", "ss_abs_error_m", "rms_error_m", "pwm_std",
            "success_rate")
    return {k: result[k] for k in keys if k in result}


def _check_files(req: EvalRequest) -> Path:
    if req.episodes is not None and req.episodes < 1:
        raise ValueError("--episodes must be >= 1")
    named = (("checkpoint", req.controller), ("--compare", req.compare))
    inputs = {flag: spec for flag, spec in named if spec not in (None, BASELINE)}
    for flag, spec in inputs.items():  # a generated C policy folder: its policy.c
        input_file(flag, Path(spec) / "policy.c" if Path(spec).is_dir() else spec)
    out = output_file("--json", req.json, inputs)
    if req.plot:
        output_folder("--plot", req.plot)
    return out


def _write(path: Path, result: dict) -> None:
    atomic_write_bytes(path, json_bytes(result))


def evaluate(req: EvalRequest) -> dict:
    """One controller on one scenario: writes req.json and returns its content."""
    if req.scenario not in EVAL_SCENARIOS:
        raise ValueError(f"--scenario must be one of {list(EVAL_SCENARIOS)}, got {req.scenario!r}")
    out = _check_files(req)
    ctrl, desc = load_controller(req.controller, req.stochastic, req.seed, req.airframe)
    result = fly_scenario(ctrl, desc, req.scenario, req.speed, req)
    _write(out, result)
    return result


def compare(req: EvalRequest) -> dict:
    """`quadpilot eval A --compare B`: both controllers on the same episodes of each scenario,
    one JSON {"scenarios": {flight key: {"policy": ..., "baseline": ...}}} keyed by what each
    one is."""
    if req.compare is None:
        raise ValueError("compare needs a second controller (--compare)")
    if req.stochastic:
        raise ValueError("--compare compares deterministic controllers: drop --stochastic")
    flights = COMPARISON if req.scenario == "all" else [(req.scenario, req.speed)]
    if flights[0][0] not in EVAL_SCENARIOS:
        raise ValueError(f"--scenario must be 'all' or one of {list(EVAL_SCENARIOS)}, "
                         f"got {req.scenario!r}")
    out = _check_files(req)
    pair = [load_controller(spec, False, req.seed, req.airframe)
            for spec in (req.controller, req.compare)]
    tags = [desc["controller"] for _, desc in pair]
    if tags[0] == tags[1]:
        tags = ["first", "second"]
    scenarios = {flight_key(scenario, speed): {tag: fly_scenario(ctrl, desc, scenario, speed, req)
                                               for tag, (ctrl, desc) in zip(tags, pair)}
                 for scenario, speed in flights}
    result = {"compare": tags, "seed": req.seed, "scenarios": scenarios,
              "provenance": provenance()}
    _write(out, result)
    return result


def fly_scenario(ctrl, desc: dict, scenario: str, speed: float, req: EvalRequest) -> dict:
    """Fly one scenario's episodes (seeded req.seed, req.seed + 1, ...) -> its eval JSON."""
    random = scenario.startswith("random")
    n = req.episodes or DEFAULT_EPISODES.get(scenario, 1)
    # the layout the policy was trained on, on the airframe asked for
    task = eval_task(scenario, speed, desc["observation"], req.airframe)
    flights = fly_batch(ctrl, task, random_start_seeds(n, req.seed))
    episodes = [flight_metrics(f) for f in flights]

    def mean(key: str):
        """Over the episodes: a float, or a list (per axis, per motor) for a list metric."""
        values = [e[key] for e in episodes]
        if isinstance(values[0], list):
            return np.mean(values, axis=0).tolist()
        return float(np.mean(values))

    counted = ("steps", "terminated", "nonfinite_step")   # not averaged: counted below
    summary = {key: mean(key) for key in episodes[0] if key not in counted}
    one = n == 1
    af = task.vehicle.airframe
    result = {**desc, "airframe": af.name, "airframe_digest": af.digest(),
              "scenario": scenario, "speed": speed, "seed": req.seed,
              "stochastic": req.stochastic, "n_episodes": n, **summary,
              "steps": episodes[0]["steps"] if one else mean("steps"),
              "terminated": episodes[0]["terminated"] if one else
              int(sum(e["terminated"] for e in episodes)),
              "nonfinite_step": episodes[0]["nonfinite_step"] if one else None,
              "nonfinite_episodes": sum(e["nonfinite_step"] is not None for e in episodes),
              "episodes": episodes, "provenance": provenance()}
    if random:
        result["success_rate"] = success_rate(flights, task)
    if req.plot:
        from quadpilot.train.plots import plot_flight
        name = f"{desc['controller']}_{scenario}" + ("" if random else f"_{speed:g}")
        policy = "stochastic" if req.stochastic else "deterministic"
        title = f"{desc['controller']} ({policy}), {scenario}"
        result["plots"] = [str(p) for p in plot_flight(flights[0], req.plot, name, title)]
    return result
