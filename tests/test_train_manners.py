"""`quadpilot train`'s manners: resume to a new total, a progress bar that ends at its total and
keeps out of redirected logs, TensorBoard scalars equal to metrics.csv, Ctrl-C in one line."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time

import pytest

from quadpilot.cli import main
from quadpilot.train.checkpoint import load_checkpoint
from quadpilot.train.ppo import progress_bar

TINY = ["--workers", "0", "--set", "envs_per_worker=4", "--set", "n_steps=16", "--no-progress"]
BATCH = 4 * 16


def test_resume_with_steps_extends_a_finished_run_and_says_so(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "--out", str(run), "--steps", "100", *TINY]) == 0
    assert load_checkpoint(run / "checkpoint.pt")["env_steps"] == 2 * BATCH
    capsys.readouterr()
    assert main(["train", "--resume", str(run), "--steps", "300", "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert f"extending {run} from 100 to 300 steps in all (128 done)" in err
    ck = load_checkpoint(run / "checkpoint.pt")
    assert ck["env_steps"] == 5 * BATCH and ck["config"]["total_steps"] == 300
    rows = list(csv.DictReader((run / "metrics.csv").open()))
    assert [int(r["update"]) for r in rows] == [1, 2, 3, 4, 5]
    # Finished: a plain resume has nothing to do and says how to extend it.
    assert main(["train", "--resume", str(run), "--no-progress"]) == 2
    assert "extend it with --steps N" in capsys.readouterr().err


def test_progress_bar_ends_at_the_steps_really_run_and_only_on_a_terminal(monkeypatch):
    assert progress_bar(0, 100, BATCH) is None  # stderr is not a terminal under pytest
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    bar = progress_bar(BATCH, 300, BATCH)
    assert (bar.n, bar.total) == (BATCH, 5 * BATCH)  # whole batches: 320, not 300
    bar.close()


def test_tensorboard_gets_the_metrics_csv_scalars(tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    run, tb = tmp_path / "run", tmp_path / "tb"
    argv = ["train", "--out", str(run), "--steps", "150", "--tensorboard", str(tb), *TINY]
    assert main(argv) == 0
    rows = list(csv.DictReader((run / "metrics.csv").open()))
    events = EventAccumulator(str(tb))
    events.Reload()
    columns = [c for c in rows[0] if c != "env_steps"]
    assert sorted(events.Tags()["scalars"]) == sorted(f"train/{c}" for c in columns)
    for c in columns:
        logged = [(e.step, e.value) for e in events.Scalars(f"train/{c}")]
        expected = [(int(r["env_steps"]), float(r[c])) for r in rows]
        assert [s for s, _ in logged] == [s for s, _ in expected]
        assert [v for _, v in logged] == pytest.approx([v for _, v in expected], rel=1e-6,
                                                       nan_ok=True)


@pytest.mark.slow
def test_ctrl_c_ends_training_with_one_line_and_130_workers_included(tmp_path):
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "quadpilot.cli", "train", "--out", str(run), "--steps", "10000000",
           "--workers", "2", "--set", "envs_per_worker=8", "--set", "n_steps=16"]
    # As a terminal's foreground job: SIGINT at its default action, whatever this process
    # inherited (a background job of a non-interactive shell starts with SIGINT ignored, Python
    # keeps it ignored, and so would the training: the suite run as `make test-slow &` hung).
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.time() + 120
        while not (run / "metrics.csv").exists() and time.time() < deadline:
            time.sleep(0.2)
        time.sleep(0.5)  # mid-rollout
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal does: the whole process group
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130
    assert err.strip().splitlines() == ["quadpilot train: interrupted"], err


def test_the_shipped_run_extends_and_tasks_from_before_the_wind_left_the_vehicle_load(
        tmp_path, capsys):
    import shutil

    from quadpilot.base.resources import shipped_policy
    from quadpilot.train.ppo import task_from_dict
    run = tmp_path / "run"
    shutil.copytree(shipped_policy().parent, run)
    ck = load_checkpoint(run / "checkpoint.pt")
    done = ck["env_steps"]
    assert main(["train", "--resume", str(run), "--steps", str(done + 1), "--no-progress"]) == 0
    assert load_checkpoint(run / "checkpoint.pt")["updates"] == ck["updates"] + 1
    # Checkpoints written before the steady wind moved into the randomisation (the previous
    # shipped policy among them) carry the vehicle's wind_n, always zero there.
    legacy = {**ck["task"], "vehicle": {**ck["task"]["vehicle"], "wind_n": [0.0, 0.0, 0.0]}}
    assert task_from_dict(legacy) == task_from_dict(ck["task"])
    windy = {**legacy, "vehicle": {**legacy["vehicle"], "wind_n": [0.1, 0.0, 0.0]}}
    with pytest.raises(ValueError, match="non-zero wind_n"):
        task_from_dict(windy)
