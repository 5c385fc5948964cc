"""bench/tflm_peer.py: mc_nn_control's network as torch builds it (weights where TFLM keeps
them), the harness linking a prebuilt object (the TFLM peer's C++), and the bench's JSON line
against a real TFLM tree (slow; TFLM_DIR and MC_NN_CONTROL_NET, skipped with one line)."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quadpilot.export.reference import ReferencePolicy

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "bench"))
SPEC = importlib.util.spec_from_file_location("tflm_peer", REPO / "bench" / "tflm_peer.py")
peer = sys.modules.setdefault("tflm_peer", importlib.util.module_from_spec(SPEC))
SPEC.loader.exec_module(peer)
harness = sys.modules["mcu_harness"]

TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm")
needs_arm = pytest.mark.skipif(any(shutil.which(t) is None for t in TOOLS),
                               reason="arm-none-eabi-gcc and qemu-system-arm not installed")


def numpy_forward(layers, obs: np.ndarray) -> np.ndarray:
    x = obs.astype(np.float64)
    for layer in layers:
        x = layer.weight.astype(np.float64) @ x + layer.bias
        x = np.maximum(x, 0.0) if layer.relu else x
    return x


def test_torch_network_is_the_layers(tmp_path):
    """(out, in) weights, ReLU after the hidden layers only: the ONNX the bench exports computes
    the same function as the layers it was given (a transposed or misplaced ReLU would not)."""
    layers = peer.random_layers(seed=3)
    assert [(lay.weight.shape[1], lay.weight.shape[0]) for lay in layers] == \
        list(zip(peer.SHAPE[:-1], peer.SHAPE[1:]))
    onnx_path = peer.torch_onnx(layers, tmp_path / "net.onnx")
    obs = np.random.default_rng(1).normal(0, 1, (8, peer.SHAPE[0])).astype(np.float32)
    got = ReferencePolicy(onnx_path)(obs)
    want = np.stack([numpy_forward(layers, o) for o in obs])
    assert np.max(np.abs(got - want)) < 1e-4 * max(1.0, np.max(np.abs(want)))


@needs_arm
@pytest.mark.parametrize("text", ["int x;", "const unsigned char m[] = {0x00, 0x01};",
                                  "{0x00,0x00,0x00,0x00,0x54,0x46,0x4c,0x33,0xff,0xff}"])
def test_a_hostile_model_file_is_one_line_and_exit_2(tmp_path, capsys, text):
    """No byte array, not a TFLite file, a TFLite magic over a broken flatbuffer: refused in
    one line (the last needs TFLM's schema, so it runs the flatbuffer walk only with TFLM_DIR)."""
    path = tmp_path / "control_net.cpp"
    path.write_text(text)
    tree = os.environ.get("TFLM_DIR")
    with pytest.raises(SystemExit) as stop:
        data = peer.model_bytes(path)
        if not tree:
            pytest.skip("TFLM_DIR not set: the flatbuffer walk needs TFLM's schema")
        peer.model_layers(Path(tree), data)
    assert stop.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.mark.parametrize("walk, why", [
    ("broken", "does not hold together (IndexError"),
    ("nan", "non-finite weights"),
])
def test_a_flatbuffer_that_breaks_the_walk_or_holds_nan_is_one_line(monkeypatch, capsys, walk,
                                                                      why):
    """What TFLM's schema walk makes of a hostile file, without a TFLM tree: it raises (an
    offset past the buffer) or returns non-finite weights; model_layers refuses both."""
    def walk_of(tree, data):
        if walk == "broken":
            raise IndexError("offset 4294967295 out of range")
        return [peer.Layer(np.full((64, 15), np.nan, np.float32), np.zeros(64, np.float32), True)]
    monkeypatch.setattr(peer, "model_layers_of", walk_of)
    with pytest.raises(SystemExit) as stop:
        peer.model_layers(Path("."), b"")
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and why in err[0], err


def test_harness_links_a_prebuilt_object(tmp_path):
    """A Generated source that is an object is linked as it is, not compiled again."""
    src = tmp_path / "double.c"
    src.write_text("void double_it(const float *obs, float *out)\n"
                   "{\n    out[0] = 2.0f * obs[0];\n}\n")
    obj = tmp_path / "double.o"
    subprocess.run(["arm-none-eabi-gcc", *peer.M7.arch, "-mthumb", "-Os", "-ffunction-sections",
                    "-c", str(src), "-o", str(obj)], check=True)
    gen = harness.Generated("prebuilt", (obj,), (),
                            "void double_it(const float *obs, float *out);",
                            "double_it(obs, out);\n    return 0;")
    obs = np.array([1.25], np.float32)
    figures, out = harness.measure(gen, peer.M7, obs, 1, tmp_path / "m7")
    assert out.tolist() == [2.5]
    assert 0 < figures["instructions"] < 40 and 0 < figures["flash"] < 100


@pytest.mark.slow
@needs_arm
def test_bench_against_tflm(tmp_path):
    tree, model = os.environ.get("TFLM_DIR"), os.environ.get("MC_NN_CONTROL_NET")
    if not tree or not model:
        pytest.skip("TFLM_DIR (tflite-micro tree) and MC_NN_CONTROL_NET (mc_nn_control's "
                    "control_net.cpp) not set")
    run = subprocess.run([sys.executable, str(REPO / "bench" / "tflm_peer.py"), "--out",
                          str(tmp_path)], capture_output=True, text=True, timeout=3600)
    assert run.returncode == 0, run.stderr[-2000:]
    lines = run.stdout.strip().splitlines()
    assert len(lines) == 1
    result = json.loads(lines[0])
    tflm, ours = result["tflm"], result["quadpilot"]
    assert 0 < tflm["arena_used_bytes"] <= tflm["arena_reserved_bytes"]
    assert 0 < tflm["stack_invoke_only"] <= tflm["stack"]   # set-up left out
    assert tflm["model_bytes"] > 4 * 3236   # the float32 weights of 15-64-32-4 and more
    assert tflm["max_abs_diff_vs_ours"] < 1e-4   # the same network, the same weights
    assert result["ours_over_tflm"]["instructions"] == ours["instructions"] / tflm["instructions"]
