"""The command line's manners: light parsers, help for every flag, one-line refusals of every
bad value before any work (exit 2, nothing written or overwritten), no PyBullet banner."""

from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
from pathlib import Path

import onnx
import pytest

from quadpilot.cli import build_parser, main
from quadpilot.train.checkpoint import random_checkpoint

HEAVY = ("torch", "onnx", "onnxruntime", "matplotlib", "pybullet", "scipy", "statsmodels")


def helps(parser: argparse.ArgumentParser, prefix=()):
    """(argv of each command's --help, its parser), every level down."""
    yield [*prefix, "--help"], parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from helps(sub, (*prefix, name))


def test_help_of_every_command_imports_nothing_heavy():
    """What makes `--help` fast (bench/cli_help.py times it): no heavy module is imported."""
    argvs = [argv for argv, _ in helps(build_parser())]
    code = (f"import sys\nfrom quadpilot.cli import main\nfor argv in {argvs!r}:\n"
            "    try:\n        main(argv)\n    except SystemExit:\n        pass\n"
            f"print([m for m in {HEAVY!r} if m in sys.modules])")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().splitlines()[-1] == "[]"
    assert len(argvs) >= 10 and "usage: quadpilot export all" in res.stdout


def test_export_c_of_a_foreign_onnx_imports_no_torch(tmp_path):
    """The core install's promise: ONNX -> C needs neither torch nor the checkpoint reader (the
    dispatcher's parsers, train's included, import nothing heavy)."""
    from onnx_mlp import mlp
    onnx.save(mlp(), tmp_path / "mlp.onnx")
    argv = ["export", "c", str(tmp_path / "mlp.onnx"), "--out", str(tmp_path)]
    code = (f"import sys\nfrom quadpilot.cli import main\nassert main({argv!r}) == 0\n"
            f"print(sorted({{m.split('.')[0] for m in sys.modules}} & {set(HEAVY) - {'onnx'}!r}),"
            " 'quadpilot.train.checkpoint' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().splitlines()[-1] == "[] False"
    assert (tmp_path / "policy.c").is_file()


def test_every_flag_and_argument_has_help():
    missing = [(" ".join(argv[:-1]), a.dest) for argv, p in helps(build_parser())
               for a in p._actions
               if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))
               and not (a.help or "").strip()]
    assert missing == []


def test_no_pybullet_banner_when_a_world_is_built():
    code = ("from quadpilot.sim.vehicle import QuadrotorWorld\nQuadrotorWorld(1).close()\n"
            "print('done')")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and res.stdout == "done\n" and res.stderr == "", res


def run(argv, capsys) -> tuple[int, str]:
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err


def snapshot(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file()
            else "dir" for p in sorted(folder.rglob("*"))}


@pytest.fixture
def work(tmp_path):
    """A folder with a checkpoint and an exported-looking policy folder (inputs only)."""
    random_checkpoint(tmp_path / "ck.pt")
    pol = tmp_path / "pol"
    pol.mkdir()
    for name in ("policy.c", "policy.h", "policy.onnx"):
        (pol / name).write_text("input\n")
    (tmp_path / "key.bin").write_bytes(bytes(32))
    return tmp_path


TRAIN = ["train", "--out", "{w}/run", "--no-progress"]
BAD = {
    # name: (argv, what the one line must say)
    "opset too low": (["export", "onnx", "{w}/ck.pt", "--out", "{w}/p.onnx", "--opset", "5"],
                      "argument --opset: must be an integer in 17..20, got '5'"),
    "opset too high": (["export", "all", "{w}/ck.pt", "--out", "{w}/x", "--opset", "99"],
                       "argument --opset: must be an integer in 17..20, got '99'"),
    "onnx out is the checkpoint": (["export", "onnx", "{w}/ck.pt", "--out", "{w}/ck.pt"],
                                   "--out '{w}/ck.pt' is the input checkpoint"),
    "export of a missing checkpoint": (["export", "all", "{w}/nope.pt", "--out", "{w}/x"],
                                       "checkpoint '{w}/nope.pt' does not exist"),
    "export c into a missing folder": (["export", "c", "{w}/pol/policy.onnx", "--out", "{w}/x"],
                                       "--out: folder '{w}/x' does not exist"),
    "set hidden=5": ([*TRAIN, "--set", "hidden=5"],
                     "argument --set: hidden takes a non-empty list of integers >= 1"),
    "set n_steps=1.5": ([*TRAIN, "--set", "n_steps=1.5"],
                        "argument --set: n_steps takes an integer >= 1, got '1.5'"),
    "set gamma=2": ([*TRAIN, "--set", "gamma=2"], "gamma takes a number in [0, 1], got '2'"),
    "set activation": ([*TRAIN, "--set", "activation=gelu"],
                       "activation takes one of tanh, relu, got 'gelu'"),
    "set unknown key": ([*TRAIN, "--set", "hiden=[64]"], "KEY one of n_workers, envs_per_worker"),
    "set and its own flag": ([*TRAIN, "--set", "total_steps=99", "--steps", "5"],
                             "--set total_steps and --steps both given"),
    "set not KEY=VALUE": ([*TRAIN, "--set", "hidden"], "expected KEY=VALUE"),
    "train steps 0": ([*TRAIN, "--steps", "0"],
                      "argument --steps: must be an integer >= 1, got '0'"),
    "train seed -1": ([*TRAIN, "--seed", "-1"],
                      "argument --seed: must be an integer in 0..4294967295"),
    "train workers -1": ([*TRAIN, "--workers", "-1"],
                         "argument --workers: must be an integer >= 0"),
    "train reward": ([*TRAIN, "--reward", "rq"], "argument --reward: invalid choice: 'rq'"),
    "train out and resume": ([*TRAIN, "--resume", "{w}"], "exactly one of --out DIR"),
    "train resume with --set": (["train", "--resume", "{w}", "--set", "gamma=0.9"],
                                "a resumed run keeps its own configuration"),
    "train resume of no run": (["train", "--resume", "{w}/pol"],
                               "--resume '{w}/pol/checkpoint.pt' does not exist"),
    "eval json is the checkpoint": (["eval", "{w}/ck.pt", "--scenario", "hover", "--json",
                                     "{w}/ck.pt"], "--json '{w}/ck.pt' is the input checkpoint"),
    "eval json in a missing folder": (["eval", "{w}/ck.pt", "--scenario", "hover", "--json",
                                       "{w}/no/e.json"], "--json: folder '{w}/no' does not exist"),
    "eval episodes 0": (["eval", "baseline", "--scenario", "random", "--episodes", "0", "--json",
                         "{w}/e.json"], "argument --episodes: must be an integer >= 1, got '0'"),
    "eval seed -1": (["eval", "baseline", "--scenario", "hover", "--seed", "-1", "--json",
                      "{w}/e.json"],
                     "argument --seed: must be an integer in 0..4294967295, got '-1'"),
    "eval speed nan": (["eval", "baseline", "--scenario", "line", "--speed", "nan", "--json",
                        "{w}/e.json"], "argument --speed: must be a finite number > 0, got 'nan'"),
    "eval scenario": (["eval", "baseline", "--scenario", "circle", "--json", "{w}/e.json"],
                      "--scenario must be one of"),
    "sitl json is the policy": (["sitl", "--policy", "{w}/pol", "--scenario", "hover", "--json",
                                 "{w}/pol/policy.onnx"],
                                "--json '{w}/pol/policy.onnx' is the input"),
    "sitl json is the key": (["sitl", "--policy", "{w}/pol", "--scenario", "hover",
                              "--signing-key", "{w}/key.bin", "--json", "{w}/key.bin"],
                             "is the input --signing-key"),
    "sitl policy not exported": (["sitl", "--policy", "{w}", "--scenario", "hover", "--json",
                                  "{w}/s.json"], "has no policy.c, policy.h, policy.onnx"),
    "sitl sysid 0": (["sitl", "--policy", "{w}/pol", "--scenario", "hover", "--sysid", "0",
                      "--json", "{w}/s.json"],
                     "argument --sysid: must be an integer in 1..255, got '0'"),
    "sitl steps 0": (["sitl", "--policy", "{w}/pol", "--scenario", "hover", "--steps", "0",
                      "--json", "{w}/s.json"],
                     "argument --steps: must be an integer >= 1, got '0'"),
    "sitl seed -1": (["sitl", "--policy", "{w}/pol", "--scenario", "hover", "--seed", "-1",
                      "--json", "{w}/s.json"],
                     "argument --seed: must be an integer in 0..4294967295"),
    "demo of a missing checkpoint": (["demo", "--checkpoint", "{w}/nope.pt", "--out", "{w}/d"],
                                     "--checkpoint '{w}/nope.pt' does not exist"),
    "experiment seeds 0": (["experiment", "thesis", "--out", "{w}/x", "--seeds", "0"],
                           "argument --seeds: must be an integer >= 1, got '0'"),
    "no command": ([], "the following arguments are required: COMMAND"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_is_one_line_exit_2_nothing_written(case, work, capsys):
    argv, needle = BAD[case]
    before = snapshot(work)
    code, err = run([a.format(w=work) for a in argv], capsys)
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and err.startswith("quadpilot"), err
    assert needle.format(w=work) in err
    assert snapshot(work) == before


def test_tensorboard_without_its_package_is_refused_first(work, capsys, monkeypatch):
    import importlib.util
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "tensorboard" else real(name, *a))
    before = snapshot(work)
    code, err = run([a.format(w=work) for a in TRAIN] + ["--tensorboard", work / "tb"], capsys)
    assert code == 2 and "pip install 'quadpilot[tensorboard]'" in err
    assert len(err.strip().splitlines()) == 1 and snapshot(work) == before


def test_a_package_of_an_extra_missing_is_one_line_naming_the_extra(work):
    """A core install (no torch) asked for a checkpoint's export: one line, exit 2."""
    argv = ["export", "onnx", str(work / "ck.pt"), "--out", str(work / "p.onnx")]
    code = ("import sys\nsys.modules['torch'] = None\nfrom quadpilot.cli import main\n"
            f"sys.exit(main({argv!r}))")
    before = snapshot(work)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    assert "needs torch" in res.stderr and "pip install 'quadpilot[train]'" in res.stderr
    assert snapshot(work) == before


def test_set_values_are_typed_like_the_field(capsys):
    from quadpilot.train.cli import parse_override
    assert parse_override("hidden=[32, 16]") == ("hidden", (32, 16))
    assert parse_override("learning_rate=1") == ("learning_rate", 1.0)
    assert parse_override("target_kl=null") == ("target_kl", None)
    assert parse_override("anneal_lr=false") == ("anneal_lr", False)
    assert parse_override("activation=relu") == ("activation", "relu")
    with pytest.raises(argparse.ArgumentTypeError, match="true or false"):
        parse_override("anneal_lr=1")


def test_config_activations_are_the_ones_the_networks_build():
    from quadpilot.train.config import ACTIVATIONS
    from quadpilot.train.policy import ACTIVATIONS as BUILT
    assert set(ACTIVATIONS) == set(BUILT)

