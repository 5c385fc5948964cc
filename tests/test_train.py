"""The PPO trainer: learning, reproducibility, resume after kill -9, bad input."""

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
import torch

from quadpilot.sim.vec_env import TaskConfig
from quadpilot.train.checkpoint import CheckpointError, load_checkpoint, random_checkpoint
from quadpilot.train.config import PRESETS, preset
from quadpilot.train.ppo import Trainer
from quadpilot.train.policy import RunningNorm

QUADPILOT = [sys.executable, "-m", "quadpilot.cli"]


def run_cli(*args, timeout=120):
    return subprocess.run([*QUADPILOT, *args], capture_output=True, text=True, timeout=timeout)


def our_lines(text: str) -> list[str]:
    """Output lines (PyBullet's build-time banner is silenced: tests/test_cli_manners.py)."""
    return text.strip().splitlines()


def test_running_norm_matches_numpy():
    rng = np.random.default_rng(0)
    data = rng.normal(3.0, 2.0, (1000, 5))
    norm = RunningNorm(5)
    for chunk in np.split(data, 10):
        norm.update(chunk)
    np.testing.assert_allclose(norm.mean, data.mean(axis=0), rtol=1e-6)
    np.testing.assert_allclose(norm.var, data.var(axis=0), rtol=1e-4)


def test_presets_have_the_thesis_settings():
    t = PRESETS["thesis"]
    assert t.batch_size == 1024 * 250 and t.update_epochs * t.num_minibatches == 50
    assert (t.learning_rate, t.gamma, t.ent_coef, t.clip_coef, t.gae_lambda, t.value_steps) == (
        1e-3, 0.99, 0.01, 0.2, 1.0, 5)
    with pytest.raises(ValueError, match="preset"):
        preset("slow")


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_tiny_training_run_improves_return(tmp_path):
    cfg = preset("fast", total_steps=180_000)
    tr = Trainer(cfg, TaskConfig(), seed=3, out_dir=tmp_path)
    tr.run()
    first, last = tr.rows[2]["mean_return_100"], tr.rows[-1]["mean_return_100"]
    assert last > 2 * first and last > 300, (first, last)
    assert (tmp_path / "checkpoint.pt").is_file() and (tmp_path / "metrics.csv").is_file()
    header = (tmp_path / "metrics.csv").read_text().splitlines()[0]
    for col in ("env_steps", "wall_s", "mean_return_100", "mean_ep_len_100", "policy_loss",
                "value_loss", "approx_kl", "entropy"):
        assert col in header


def _first_updates(tmp_path, seed, name):
    cfg = preset("fast", total_steps=3 * 2 * 4 * 16, envs_per_worker=4, n_steps=16)
    tr = Trainer(cfg, TaskConfig(), seed=seed, out_dir=tmp_path / name)
    (tmp_path / name).mkdir()
    tr.run()
    return torch.cat([p.detach().flatten() for p in tr.actor.parameters()]).numpy(), tr.rows


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_same_seed_same_first_updates_bit_for_bit(tmp_path):
    w1, rows1 = _first_updates(tmp_path, 7, "a")
    w2, rows2 = _first_updates(tmp_path, 7, "b")
    w3, _ = _first_updates(tmp_path, 8, "c")
    assert w1.tobytes() == w2.tobytes()
    assert [r["policy_loss"] for r in rows1] == [r["policy_loss"] for r in rows2]
    assert w1.tobytes() != w3.tobytes()


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_resume_after_kill_9_loses_at_most_the_last_update(tmp_path):
    run = tmp_path / "run"
    cmd = [
        *QUADPILOT, "train", "--steps", "250000", "--seed", "1", "--out", str(run), "--no-progress"
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    try:
        deadline = time.time() + 120
        while time.time() < deadline:
            if (run / "checkpoint.pt").exists():
                try:
                    if load_checkpoint(run / "checkpoint.pt")["updates"] >= 5:
                        break
                except CheckpointError:
                    pass
            time.sleep(0.2)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    rows_at_kill = (run / "metrics.csv").read_text().splitlines()[1:]
    killed_at = load_checkpoint(run / "checkpoint.pt")["updates"]
    # The checkpoint is the record; metrics.csv is rewritten from it after each checkpoint, so a
    # kill between the two renames leaves the CSV one update behind, never ahead or torn.
    assert killed_at >= 5 and len(rows_at_kill) in (killed_at - 1, killed_at)
    assert [int(line.split(",")[0]) for line in rows_at_kill] == list(
        range(1, len(rows_at_kill) + 1)
    )
    res = run_cli("train", "--resume", str(run), "--no-progress", timeout=300)
    assert res.returncode == 0, res.stderr
    ck = load_checkpoint(run / "checkpoint.pt")
    assert ck["env_steps"] >= 250_000
    updates = [
        int(line.split(",")[0]) for line in (run / "metrics.csv").read_text().splitlines()[1:]
    ]
    assert updates == list(range(1, ck["updates"] + 1))


@pytest.mark.parametrize("args,needle", [
    (["--reward", "rq"], "reward"),
    (["--preset", "slow"], "preset"),
])
def test_train_rejects_bad_names(tmp_path, args, needle):
    res = run_cli("train", *args, "--steps", "1000", "--out", str(tmp_path / "r"))
    assert res.returncode == 2 and needle in res.stderr
    assert len(our_lines(res.stderr)) == 1
    assert not (tmp_path / "r").exists()


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_train_disturbances_flag_records_them_in_the_checkpoint(tmp_path):
    from quadpilot.sim.vehicle import DISTURBANCES

    res = run_cli(
        "train", "--obs", "integral", "--disturbances", "--steps", "4096", "--workers", "0",
        "--no-progress", "--out", str(tmp_path / "r")
    )
    assert res.returncode == 0, res.stderr
    task = load_checkpoint(tmp_path / "r" / "checkpoint.pt")["task"]
    assert task["observation"] == "integral"
    assert {k: tuple(v) for k, v in task["domain_rand"].items()} == asdict(DISTURBANCES)


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_train_domain_rand_with_disturbances_trains_against_ranges_covering_both(tmp_path):
    from quadpilot.sim.vehicle import DISTURBANCES, DomainRandomization
    res = run_cli("train", "--domain-rand", "--disturbances", "--steps", "4096", "--workers", "0",
                  "--no-progress", "--out", str(tmp_path / "r"))
    assert res.returncode == 0, res.stderr
    dr = load_checkpoint(tmp_path / "r" / "checkpoint.pt")["task"]["domain_rand"]
    assert tuple(dr["wind_n"]) == DISTURBANCES.wind_n and DISTURBANCES.wind_n[1] > 0
    assert tuple(dr["mass_scale"]) == DomainRandomization().mass_scale
    assert tuple(dr["noise_pos_m"]) == DomainRandomization().noise_pos_m


def test_train_rejects_missing_parent(tmp_path):
    res = run_cli("train", "--steps", "1000", "--out", str(tmp_path / "no" / "r"))
    assert res.returncode == 2 and "parent" in res.stderr and not (tmp_path / "no").exists()


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_corrupt_truncated_and_foreign_checkpoints_are_refused(tmp_path):
    good = tmp_path / "good.pt"
    random_checkpoint(good)
    data = good.read_bytes()
    (tmp_path / "trunc.pt").write_bytes(data[: len(data) // 2])
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    ck = torch.load(good, weights_only=False)
    ck["contract_hash"] = "0123456789abcdef"
    torch.save(ck, tmp_path / "foreign.pt")
    for name, needle in (
        ("trunc.pt", "corrupt"), ("junk.pt", "corrupt"), ("foreign.pt", "contract"),
        ("missing.pt", "does not exist")
    ):
        with pytest.raises(CheckpointError, match=needle):
            load_checkpoint(tmp_path / name)
        out = tmp_path / f"{name}.json"
        res = run_cli("eval", str(tmp_path / name), "--scenario", "hover", "--json", str(out))
        assert res.returncode == 2 and needle in res.stderr and not out.exists()
        assert len(our_lines(res.stderr)) == 1


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_eval_writes_the_contract_keys(tmp_path):
    ck = tmp_path / "ck.pt"
    random_checkpoint(ck)
    out = tmp_path / "e.json"
    res = run_cli(
        "eval", str(ck), "--scenario", "step", "--json", str(out), "--plot", str(tmp_path / "p")
    )
    assert res.returncode == 0, res.stderr
    d = json.loads(out.read_text())
    for key in ("ss_error_m", "ss_abs_error_m", "rms_error_m", "max_dist_m", "steps", "terminated",
                "pwm_mean", "pwm_max", "provenance"):
        assert key in d
    assert len(d["ss_abs_error_m"]) == 3 and len(list((tmp_path / "p").glob("*.png"))) == 3
    res = run_cli("eval", "baseline", "--scenario", "random", "--episodes", "5", "--json", str(out))
    assert res.returncode == 0 and json.loads(out.read_text())["success_rate"] >= 0.8
    res = run_cli(
        "eval", str(ck), "--scenario", "hover", "--stochastic", "--episodes", "2", "--json",
        str(out)
    )
    assert res.returncode == 0 and json.loads(out.read_text())["n_episodes"] == 2


@pytest.mark.slow
def test_default_preset_reaches_the_hover_criterion_within_budget():
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
    from time_to_hover import until_hover
    from quadpilot.sim.vehicle import VehicleParams
    # The figure is a median over 3 seeds: at least 2 of them must meet the criterion
    # within 1.5 M steps (the time it takes is the bench's to measure: no wall-clock assert).
    # Seeds 0, 1, 2 in turn, stopping once the count is decided (seed 2 is flown only when
    # exactly one of the first two met it).
    runs = []
    for seed in range(3):
        met = sum(r["met"] for r in runs)
        if met >= 2 or met + (3 - seed) < 2:
            break
        runs.append(until_hover(seed=seed, reward="rp", eval_every=10, max_steps=1_500_000,
                                overrides={}, vehicle=VehicleParams()))
    assert sum(r["met"] for r in runs) >= 2, runs


@pytest.mark.slow
def test_eval_flies_an_integral_layout_checkpoint_with_its_layout(tmp_path):
    ck = tmp_path / "ck.pt"
    random_checkpoint(ck, layout="integral")
    assert load_checkpoint(ck)["observation"] == "integral"
    out = tmp_path / "e.json"
    res = run_cli("eval", str(ck), "--scenario", "hover", "--json", str(out))
    assert res.returncode == 0, res.stderr
    assert json.loads(out.read_text())["observation"] == "integral"


@pytest.mark.slow
def test_eval_compare_writes_both_controllers_side_by_side_on_the_same_episodes(tmp_path):
    ck = tmp_path / "ck.pt"
    random_checkpoint(ck, layout="integral")
    out = tmp_path / "c.json"
    res = run_cli("eval", str(ck), "--compare", "baseline", "--scenario", "wind", "--episodes", "2",
                  "--json", str(out))
    assert res.returncode == 0, res.stderr
    d = json.loads(out.read_text())
    assert d["compare"] == ["policy", "baseline"] and list(d["scenarios"]) == ["wind"]
    pol, base = d["scenarios"]["wind"]["policy"], d["scenarios"]["wind"]["baseline"]
    assert pol["observation"] == "integral" and base["observation"] == "base"
    assert pol["n_episodes"] == base["n_episodes"] == 2 and len(base["pwm_std"]) == 4
    assert base["steps"] == 250 and max(base["ss_abs_error_m"]) < 0.02  # the PID holds the wind
    assert json.loads(res.stdout.splitlines()[-1])["baseline"]["pwm_std"] == base["pwm_std"]
    res = run_cli("eval", str(ck), "--compare", "baseline", "--scenario", "orbit",
                  "--json", str(out))
    assert res.returncode == 2 and "'all'" in res.stderr and len(our_lines(res.stderr)) == 1


def test_eval_robustness_scenarios_perturb_the_vehicle_they_say():
    from quadpilot.sim.scenarios import COMPARISON, STEADY_WIND_N, WEAK_MOTOR, eval_task
    from quadpilot.sim.vec_env import VecQuadEnv
    from quadpilot.sim.vehicle import DomainRandomization
    assert eval_task("random_perturbed").domain_rand == DomainRandomization()
    assert eval_task("weak_motor").vehicle == WEAK_MOTOR and min(WEAK_MOTOR.motor_efficiency) == 0.8
    env = VecQuadEnv(3, eval_task("wind"), autoreset=False)
    try:
        env.reset(seeds=[0, 1, 2])
        assert np.allclose(np.linalg.norm(env.world.wind, axis=1), STEADY_WIND_N)
        assert len({tuple(w) for w in env.world.wind.round(6)}) == 3  # a heading per episode
        assert env.world.mass.tolist() == [TaskConfig().vehicle.mass_kg] * 3
    finally:
        env.close()
    assert {s for s, _ in COMPARISON} >= {"line", "square", "sine", "random", "random_perturbed",
                                          "wind", "weak_motor"}
    assert {v for s, v in COMPARISON if s == "square"} == {0.2, 1.5}


@pytest.mark.slow
def test_eval_compare_without_a_checkpoint_flies_the_shipped_policy(tmp_path):
    from quadpilot.base.resources import shipped_policy
    out = tmp_path / "c.json"
    res = run_cli("eval", "--compare", "baseline", "--scenario", "weak_motor", "--json", str(out))
    assert res.returncode == 0, res.stderr
    pair = json.loads(out.read_text())["scenarios"]["weak_motor"]
    assert pair["policy"]["checkpoint"] == str(shipped_policy())
    # the shipped policy holds a motor at 80 % within 0.1 m, the PID settles far off
    assert max(pair["policy"]["ss_abs_error_m"]) < 0.1 < max(pair["baseline"]["ss_abs_error_m"])
