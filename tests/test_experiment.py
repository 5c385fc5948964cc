"""`quadpilot experiment thesis`: runs, resume, determinism, bad input, the Ray backend."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
from dataclasses import asdict, replace

import pytest

from experiment_helpers import TINY_STEPS, copy_experiment, tiny_experiment
from quadpilot.cli import main
from quadpilot.runs import DONE, WIDE_START_FRACTION, RunSpec, run
from quadpilot.sim.vec_env import TaskConfig
from quadpilot.sim.vehicle import DISTURBANCES, DomainRandomization

def needs_ray():
    # find_spec, not import: importing Ray here would fix its loopback setting before the
    # backend sets it
    if importlib.util.find_spec("ray") is None:
        pytest.skip("ray is not installed (pip install 'quadpilot[ray]')")


EXPECTED_RUNS = {
    "baseline", "rp_seed0", "rp_seed1", "rpi_seed0", "rpi_seed1", "rp_seed0_integral",
    "rp_seed0_dr"
}


def run_dirs(root):
    return {p.name: p for p in (root / "runs").iterdir()} | {"baseline": root / "baseline"}


def snapshot(root) -> dict:
    return {str(p.relative_to(root)): (p.stat().st_mtime_ns, p.stat().st_size)
            for p in root.rglob("*") if p.is_file()}


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_every_run_has_its_artefacts(tmp_path_factory):
    root = tiny_experiment(tmp_path_factory)
    dirs = run_dirs(root)
    assert set(dirs) == EXPECTED_RUNS
    manifest = json.loads((root / "experiment.json").read_text())
    assert set(manifest["runs"]) == EXPECTED_RUNS and len(manifest["sessions"]) == 2
    assert all(s["wall_s"] > 0 for s in manifest["sessions"])
    for name, d in dirs.items():
        assert (
            (d / DONE).is_file() and (d / "evals.json").is_file() and (d / "traces.npz").is_file()
        )
        ev = json.loads((d / "evals.json").read_text())
        assert {
            "hover_0.2", "step_0.2", "recovery90_0.2", "line_1.5", "square_0.2", "sine_1.5"
        } <= set(ev["flights"])
        perturbed = ev["robustness"]["perturbed"]
        assert perturbed["n_vehicles"] == 100
        assert ev["provenance"]["command_line"]
        if name == "baseline":
            assert (
                ev["random_start_success"] >= 0.95
            )  # the classical controller flies the thesis starts
            assert perturbed["success_rate"] >= 0.9  # and the perturbed fleet (README: 0.99)
            continue
        # One PPO update has learnt nothing: the evaluation must tell it from the baseline.
        assert ev["random_start_success"] <= 0.5 and perturbed["success_rate"] <= 0.5
        assert ev["env_steps"] == TINY_STEPS and (d / "metrics.csv").is_file()
        assert "hover_0.2_stochastic" in ev["flights"]
        assert ev["observation"] == ("integral" if name.endswith("integral") else "base")
        trained_against = (DomainRandomization() if name.endswith("_dr")
                           else DISTURBANCES if name.endswith("_integral") else None)
        assert ev["domain_rand"] == (
            trained_against and json.loads(json.dumps(asdict(trained_against)))
        )
        assert ev["deploy"]["export"]["ok"], ev["deploy"]
        assert {"policy.onnx", "policy.c", "policy.h"} <= {p.name for p in (d / "deploy").iterdir()}


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_sitl_bit_exact_for_thesis_runs(tmp_path_factory):
    ev = json.loads(
        (tiny_experiment(tmp_path_factory) / "runs" / "rp_seed0" / "evals.json").read_text()
    )
    for key in ("hover_0.2", "square_0.2"):
        s = ev["deploy"]["sitl"][key]
        assert s["steps"] > 0 and s["bit_exact_steps"] == s["steps"] and s["mismatches"] == 0
    fp = ev["deploy"]["footprint"]
    if shutil.which("arm-none-eabi-gcc") is None:
        assert "arm-none-eabi-gcc" in fp["error"]
    else:
        assert fp["policy_flash_bytes"] > 4 * 18 * 64, fp  # at least the first layer's weights


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_rerun_redoes_nothing_and_partial_run_resumes(tmp_path_factory, tmp_path):
    root = copy_experiment(tiny_experiment(tmp_path_factory), tmp_path / "exp")
    from experiment_helpers import TINY_ARGS
    before = snapshot(root)
    assert main(["experiment", "thesis", "--out", str(root), *TINY_ARGS]) == 0
    after = snapshot(root)
    assert {k: v for k, v in after.items() if k != "experiment.json"} == \
        {k: v for k, v in before.items() if k != "experiment.json"}
    # a killed run: no done marker, no evals -> finished from its checkpoint, not retrained
    d = root / "runs" / "rpi_seed1"
    (d / DONE).unlink()
    (d / "evals.json").unlink()
    assert main(["experiment", "thesis", "--out", str(root), *TINY_ARGS]) == 0
    ev = json.loads((d / "evals.json").read_text())
    assert ev["resumed"] is True and ev["env_steps"] == TINY_STEPS and (d / DONE).is_file()


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_same_seed_same_run(tmp_path_factory, tmp_path):
    root = tiny_experiment(tmp_path_factory)
    spec = RunSpec("rp", 1, "", TINY_STEPS, str(tmp_path))
    run(spec)
    a = json.loads((root / "runs" / "rp_seed1" / "evals.json").read_text())
    b = json.loads((spec.folder / "evals.json").read_text())
    assert a["flights"] == b["flights"] and a["robustness"] == b["robustness"]
    assert a["deploy"]["sitl"] == b["deploy"]["sitl"]


@pytest.mark.parametrize("args, message", [
    (["--backend", "spark"], None),  # argparse: invalid choice
    (["--address", "127.0.0.1:6379"], "needs --backend ray"),
    (["--rewards", "rq"], "reward"),
    (["--rewards", "rp,rpl"], "thesis"),
    (["--variants", "bigger"], "variants"),
    (["--seeds", "0"], None),  # argparse: must be an integer >= 1
])
def test_bad_arguments_fail_before_writing(tmp_path, capsys, args, message):
    out = tmp_path / "exp"
    argv = ["experiment", "thesis", "--out", str(out), "--steps", "10", *args]
    if message is None:
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
    else:
        assert main(argv) == 2
        assert message in capsys.readouterr().err
    assert not out.exists()


def test_unreachable_ray_address(tmp_path, capsys):
    needs_ray()
    out = tmp_path / "exp"
    rc = main(["experiment", "thesis", "--out", str(out), "--steps", "10", "--backend", "ray",
               "--address", "127.0.0.1:1"])
    err = capsys.readouterr().err
    assert rc == 2 and "cannot reach the Ray cluster at 127.0.0.1:1" in err and err.count("\n") == 1
    assert not out.exists()


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_run_of_another_configuration_is_refused_and_kept(tmp_path_factory, tmp_path, capsys):
    root = copy_experiment(tiny_experiment(tmp_path_factory), tmp_path / "exp")
    before = snapshot(root)
    from experiment_helpers import TINY_ARGS
    args = [a if a != str(TINY_STEPS) else str(2 * TINY_STEPS) for a in TINY_ARGS]
    assert main(["experiment", "thesis", "--out", str(root), *args]) == 2
    assert "trained with another configuration" in capsys.readouterr().err
    assert snapshot(root) == before


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_run_with_another_observation_layout_is_refused(tmp_path_factory, tmp_path, capsys):
    root = copy_experiment(tiny_experiment(tmp_path_factory), tmp_path / "exp")
    # put an integral-layout training where the base-layout rp_seed0 belongs
    target = root / "runs" / "rp_seed0"
    for f in target.iterdir():
        if f.is_file():
            f.unlink()
    (target / "checkpoint.pt").write_bytes(
        (root / "runs" / "rp_seed0_integral" / "checkpoint.pt").read_bytes()
    )
    before = snapshot(root)
    from experiment_helpers import TINY_ARGS
    assert main(["experiment", "thesis", "--out", str(root), *TINY_ARGS]) == 2
    assert "observation layout" in capsys.readouterr().err
    assert snapshot(root) == before


def test_variant_tasks():
    spec = RunSpec("rp", 0, "integral", 10, "/tmp/x")
    assert spec.task() == replace(
        TaskConfig(), observation="integral", wide_start_fraction=WIDE_START_FRACTION,
        domain_rand=DISTURBANCES
    )
    assert RunSpec("rp", 0, "dr", 10, "/tmp/x").task().domain_rand == DomainRandomization()


# 37 s of the default suite's 5 min; the local backend runs the same jobs by default
@pytest.mark.slow
def test_ray_backend_runs_two_tiny_jobs(tmp_path):
    needs_ray()
    out = tmp_path / "exp"
    # no --address: a private Ray head on 127.0.0.1 for this experiment; two jobs (baseline,
    # rp_seed0)
    rc = main(["experiment", "thesis", "--out", str(out), "--seeds", "1", "--rewards", "rp",
               "--steps", str(TINY_STEPS), "--workers", "2", "--backend", "ray"])
    assert rc == 0
    for d in (out / "baseline", out / "runs" / "rp_seed0"):
        assert (d / DONE).is_file()
    assert (
        json.loads((out / "runs" / "rp_seed0" / "evals.json").read_text())["env_steps"]
        == TINY_STEPS
    )
    session = json.loads((out / "experiment.json").read_text())["sessions"][-1]
    assert session["backend"] == "ray" and session["ray_gcs_address"].startswith("127.0.0.1:")
    assert os.environ.get("RAY_ADDRESS") is None  # nothing left pointing at the stopped head


@pytest.mark.slow
def test_ray_backend_joins_an_existing_loopback_cluster(tmp_path):
    needs_ray()
    import socket
    import subprocess
    import sys
    import time
    from pathlib import Path
    with socket.socket() as s:  # a free loopback port for the head
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    ray_cli = Path(sys.executable).with_name("ray")
    env = {**os.environ, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}  # keep the head on loopback
    # --block: this one process owns the head; terminating it stops the cluster's processes
    head = subprocess.Popen(
        [
            str(ray_cli), "start", "--head", "--block", "--node-ip-address=127.0.0.1",
            f"--port={port}", "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats"
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 60
        while socket.socket().connect_ex(("127.0.0.1", port)) and time.monotonic() < deadline:
            time.sleep(0.5)
        out = tmp_path / "exp"
        rc = subprocess.run(
            [
                sys.executable, "-m", "quadpilot.cli", "experiment", "thesis", "--out", str(out),
                "--seeds", "1", "--rewards", "rp", "--steps", str(TINY_STEPS), "--backend", "ray",
                "--address", f"127.0.0.1:{port}"
            ],
            timeout=300,
        ).returncode
        assert rc == 0
        session = json.loads((out / "experiment.json").read_text())["sessions"][-1]
        assert session["ray_gcs_address"] == f"127.0.0.1:{port}"
        assert (out / "runs" / "rp_seed0" / DONE).is_file()
    finally:
        head.terminate()
        head.wait(timeout=60)
