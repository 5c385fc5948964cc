"""Issue 19, checkpoints: a NaN-weight or negative-variance policy is a crash in every flight
and refused by `export onnx` (case 2); zip and architecture bombs are refused before anything
is inflated or allocated (case 3); missing or retyped keys are one line, exit 2 (case 5)."""

import json
import zipfile

import pytest
import torch

from hostile_files import listing, peak_rss_run, refusal
from quadpilot.train.checkpoint import random_checkpoint

ZIP_BOMB_MB = 300


def checkpoint_with(path, change):
    """A random checkpoint, its dict changed by `change(dict)` and saved again."""
    random_checkpoint(path)
    ck = torch.load(path, weights_only=False)
    change(ck)
    torch.save(ck, path)
    return path


def nan_weights(ck):
    ck["actor"]["body.0.weight"][:] = float("nan")


def negative_variance(ck):
    ck["obs_norm"]["var"][3] = -1.0


def strict(path):
    def refuse(name):
        raise AssertionError(f"bare {name} in {path}")
    return json.loads(path.read_text(), parse_constant=refuse)


@pytest.mark.parametrize("change", [nan_weights, negative_variance])
def test_case2_broken_policy_scores_zero_on_random(tmp_path, change):
    from quadpilot.cli import main as quadpilot_main
    ck = checkpoint_with(tmp_path / "ck.pt", change)
    out = tmp_path / "e.json"
    assert quadpilot_main(["eval", str(ck), "--scenario", "random", "--json", str(out)]) == 0
    result = strict(out)
    assert result["success_rate"] == 0.0
    assert quadpilot_main(["eval", str(ck), "--scenario", "hover", "--json", str(out)]) == 0
    hover = strict(out)
    assert hover["terminated"] is True and hover["nonfinite_step"] == 0 and hover["steps"] == 1


@pytest.mark.parametrize("change,why", [(nan_weights, "actor weight 'body.0.weight' holds "
                                         "non-finite values"),
                                        (negative_variance, "obs_norm.var holds negative")])
def test_case2_export_onnx_refuses_broken_policy(tmp_path, capsys, change, why):
    ck = checkpoint_with(tmp_path / "ck.pt", change)
    line = refusal(capsys, ["export", "onnx", ck, "--out", tmp_path / "p.onnx"])
    assert why in line
    assert listing(tmp_path) == ["ck.pt"]


def zip_bomb(path, megabytes: int):
    """A real checkpoint plus one deflated member of `megabytes` MB of zeros (about 1/1000 of
    that on disk)."""
    random_checkpoint(path)
    with zipfile.ZipFile(path, "a", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        with z.open("ck/data/99", "w", force_zip64=True) as member:
            chunk = bytes(1 << 20)
            for _ in range(megabytes):
                member.write(chunk)
    return path


def test_case3_checkpoint_zip_bomb_refused_before_inflating(tmp_path, capsys):
    ck = zip_bomb(tmp_path / "bomb.pt", ZIP_BOMB_MB)
    assert ck.stat().st_size < 2 << 20
    line = refusal(capsys, ["eval", ck, "--scenario", "hover", "--json", tmp_path / "e.json"])
    assert "its zip members, inflated) would take" in line and "memory budget" in line
    assert listing(tmp_path) == ["bomb.pt"]


def arch_bomb(ck):
    ck["actor_arch"]["hidden"] = [20000, 20000]


def test_case3_architecture_bomb_refused_before_allocating(tmp_path, capsys):
    ck = checkpoint_with(tmp_path / "ck.pt", arch_bomb)
    line = refusal(capsys, ["export", "onnx", ck, "--out", tmp_path / "p.onnx"])
    assert "actor_arch.hidden [20000, 20000]" in line and "memory budget" in line


@pytest.mark.slow
def test_case3_checkpoint_bombs_peak_memory(tmp_path):
    """Peak RSS of each refusal: under 1 GiB, and within 64 MiB of the same command refusing a
    small NaN-weight checkpoint (the interpreter with torch and onnx, about 700 MiB here): the
    zip bomb declares 1.8 GB, the architecture 1.6 GB of float32 weights, neither is made."""
    bombs = {"baseline": checkpoint_with(tmp_path / "nan.pt", nan_weights),
             "zip": zip_bomb(tmp_path / "zip.pt", 1800),
             "architecture": checkpoint_with(tmp_path / "arch.pt", arch_bomb)}
    peaks = {}
    for name, ck in bombs.items():
        rc, err, peaks[name] = peak_rss_run(["export", "onnx", ck, "--out", tmp_path / "p.onnx"])
        err = [x for x in err if not x.startswith("pybullet build time")]
        assert rc == 2 and len(err) == 1, err
        assert name == "baseline" or "memory budget" in err[0], err
    for name in ("zip", "architecture"):
        assert peaks[name] < min(1024, peaks["baseline"] + 64), peaks


def drop(key):
    return lambda ck: ck.pop(key)


def put(key, value):
    def change(ck):
        ck[key] = value
    return change


def put_in(table, key, value):
    def change(ck):
        ck[table][key] = value
    return change


@pytest.mark.parametrize("change,why", [
    (drop("contract_hash"), "key 'contract_hash' is missing"),
    (put("contract_hash", 5), "key 'contract_hash' must be a string, not a number (5)"),
    (put_in("actor_arch", "activation", "swish"), "key 'actor_arch.activation' must be one of"),
    (put("actor", [1, 2]), "key 'actor' must be a table, not a list"),
    (put("actor_arch", None), "key 'actor_arch' must be a table, not null"),
    (put_in("actor_arch", "hidden", [64, "x"]), "key 'actor_arch.hidden[1]' must be an integer"),
    (put_in("obs_norm", "var", [1.0] * 3), "key 'obs_norm.var' must hold 18 entries, not 3"),
    (drop("obs_norm"), "key 'obs_norm' is missing"),
])
def test_case5_checkpoint_keys(tmp_path, capsys, change, why):
    ck = checkpoint_with(tmp_path / "ck.pt", change)
    line = refusal(capsys, ["export", "onnx", ck, "--out", tmp_path / "p.onnx"])
    assert f"checkpoint '{ck}': {why}" in line
    assert listing(tmp_path) == ["ck.pt"]


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    """A finished two-update run to resume from (tiny budget)."""
    from quadpilot.cli import main as quadpilot_main
    run = tmp_path_factory.mktemp("run") / "r"
    assert quadpilot_main(["train", "--out", str(run), "--steps", "64", "--workers", "0",
                           "--set", "envs_per_worker=4", "--set", "n_steps=16",
                           "--no-progress"]) == 0
    return run / "checkpoint.pt"


@pytest.mark.parametrize("change,why", [(put("metrics", 5), "key 'metrics' must be a list"),
                                        (drop("config"), "key 'config' is missing"),
                                        (put("config", {"learning_rate": "x"}), "learning_rate"),
                                        (put("task", {"reward": "rp"}), "vehicle")])
def test_case5_train_resume_keys(tmp_path, capsys, trained_run, change, why):
    run = tmp_path / "r"
    run.mkdir()
    ck = torch.load(trained_run, weights_only=False)
    change(ck)
    torch.save(ck, run / "checkpoint.pt")
    before = listing(run)
    line = refusal(capsys, ["train", "--resume", run, "--steps", "256", "--no-progress"])
    assert why in line
    assert listing(run) == before
