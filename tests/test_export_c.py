"""ONNX -> C: generated policy == numpy reference bit for bit, close to onnxruntime; errors."""

import argparse
import re
import shutil
import subprocess

import numpy as np
import onnx
import onnxruntime as ort
import pytest
from onnx import TensorProto, helper, numpy_helper

from quadpilot.export import cli as export_cli
from quadpilot.export.c_export import export_c
from quadpilot.export.codegen.floating import GENERATOR_VERSION
from quadpilot.export.crosscheck import parity_inputs
from quadpilot.c_runtime.ctypes_policy import RUNTIME, CPolicy
from quadpilot.export.onnx_export import module_to_onnx, write_onnx_files
from quadpilot.base.artifacts import file_sha256
from quadpilot.export.onnx_graph import GraphError, UnsupportedOpError
from quadpilot.export.reference import STATUS_NONFINITE_INPUT, ReferencePolicy
from quadpilot.export.shapes import build
from quadpilot.sim.contract import contract_hash

F32 = np.float32


def export_shape(folder, shape="tanh_64x64", exporter="dynamo", opset=18, external_data=False):
    folder.mkdir(parents=True, exist_ok=True)
    module, meta = build(shape)
    files = module_to_onnx(
        module, meta, exporter=exporter, opset=opset, external_data=external_data
    )
    onnx_path = write_onnx_files(files, folder / "policy.onnx")[0]
    export_c(onnx_path, folder)
    return onnx_path


def assert_bit_exact(folder, onnx_path, obs, reference=None, **build):
    """The C build's (status, pwm) on obs == the numpy reference's, bit for bit; `reference`:
    ReferencePolicy(onnx_path).run(obs) when the caller already has it (several builds)."""
    status_c, pwm_c = CPolicy(folder, **build)(obs)
    status_r, pwm_r = reference if reference is not None else ReferencePolicy(onnx_path).run(obs)
    assert np.array_equal(status_c, status_r)
    mismatches = np.any(pwm_c.view(np.uint32) != pwm_r.view(np.uint32), axis=1).sum()
    assert mismatches == 0, f"{mismatches} of {len(obs)} rows differ"
    return status_c, pwm_c


def assert_close_to_ort(onnx_path, obs, pwm, status):
    ok = status == 0
    want = ort.InferenceSession(str(onnx_path)).run(None, {"obs": obs[ok]})[0]
    assert np.abs(pwm[ok] - want).max() <= 1e-5 * np.abs(want).max()


@pytest.fixture(scope="module")
def default_policy(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tanh_64x64")
    return folder, export_shape(folder)


@pytest.fixture(scope="module")
def inputs():
    return parity_inputs(100_000)


def test_host_gcc_o2_bit_exact_100k(default_policy, inputs):
    folder, onnx_path = default_policy
    status, pwm = assert_bit_exact(folder, onnx_path, inputs)
    bad = ~np.all(np.isfinite(inputs), axis=1)
    assert bad.sum() > 0 and np.all(status[bad] == STATUS_NONFINITE_INPUT)
    assert np.all(pwm[bad] == 0.0) and np.all(status[~bad] == 0)
    assert np.all(np.isfinite(pwm)) and pwm.min() >= 0.0 and pwm.max() <= 100.0
    assert_close_to_ort(onnx_path, inputs, pwm, status)


@pytest.mark.parametrize("block", [pytest.param(5, marks=pytest.mark.slow), 8])
def test_streamed_hidden_blocks_bit_exact(default_policy, inputs, block):
    """The microcontroller schedule (hidden layer in blocks) gives the same bits."""
    folder, onnx_path = default_policy
    assert "QP_STREAM_NEURONS" in (folder / "policy.c").read_text()
    assert_bit_exact(
        folder, onnx_path, inputs[:20_000], cflags=("-O2", f"-DQP_STREAM_NEURONS={block}")
    )


@pytest.mark.parametrize("exporter,opset,external", [("torchscript", 17, False),
                                                     ("dynamo", 20, False),
                                                     pytest.param("dynamo", 18, True,
                                                                  marks=pytest.mark.slow)])
def test_exporters_and_opsets(tmp_path, inputs, exporter, opset, external):
    onnx_path = export_shape(tmp_path, "relu_64x64", exporter, opset, external)
    assert (tmp_path / "policy.onnx.data").exists() == external
    obs = inputs[:10_000]
    status, pwm = assert_bit_exact(tmp_path, onnx_path, obs)
    assert_close_to_ort(onnx_path, obs, pwm, status)


def test_generated_code_is_stamped_exact_and_clean(default_policy, tmp_path):
    folder, onnx_path = default_policy
    src = (folder / "policy.c").read_text()
    hdr = (folder / "policy.h").read_text()
    for text in (src, hdr):
        assert file_sha256(onnx_path) in text and GENERATOR_VERSION in text
    assert "#define QP_OBS_DIM 18" in hdr and "#define QP_ACT_DIM 4" in hdr
    assert f'"{contract_hash()}"' in hdr
    assert "int quadpilot_policy(const float obs[QP_OBS_DIM], float act[QP_ACT_DIM])" in hdr
    assert "int quadpilot_policy_arena(const float obs[QP_OBS_DIM], float act[QP_ACT_DIM]" in hdr
    arrays = re.findall(r"static const float \w+\[\d+\] = \{([^}]*)\}", src)
    literals = [v.strip() for a in arrays for v in a.split(",") if v.strip()]
    assert len(literals) > 5000
    assert all(re.fullmatch(r"-?(0x[01](\.[0-9a-f]+)?p[+-]\d+f|0\.0f)", v) for v in literals)
    assert not re.search(r"malloc|math\.h|\bstatic float\b", src)
    for cc in ("gcc", "clang"):
        if shutil.which(cc):
            subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                            "-ffp-contract=off", "-O2", f"-I{RUNTIME / 'include'}", "-c",
                            str(folder / "policy.c"), "-o", str(tmp_path / f"{cc}.o")], check=True)


def test_weights_are_exact(default_policy):
    folder, onnx_path = default_policy
    model = onnx.load(onnx_path)
    w = numpy_helper.to_array(next(t for t in model.graph.initializer
                                   if t.name == "actor.body.2.weight"))
    src = (folder / "policy.c").read_text()
    values = [float.fromhex(v.strip().rstrip("f")) for a in
              re.findall(r"static const float \w+\[4096\] = \{([^}]*)\}", src)
              for v in a.split(",") if v.strip()]
    assert np.array_equal(np.array(values, F32).reshape(64, 64), w.T)


def hand_graph(nodes, inits, opset=18, meta=True, out_dim=4):
    graph = helper.make_graph(
        nodes, "hand", [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", 18])],
        [helper.make_tensor_value_info("pwm", TensorProto.FLOAT, ["N", out_dim])],
        [numpy_helper.from_array(np.asarray(v), k) for k, v in inits.items()])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", opset)])
    if meta:
        model.metadata_props.add(key="contract_hash", value=contract_hash())
    return model


def every_op_graph(opset):
    rng = np.random.default_rng(5)
    n = helper.make_node
    nodes = [
        n("Unsqueeze", ["obs", "ax1"], ["u"], name="unsq"),
        n("Squeeze", ["u", "ax1"], ["s"], name="sq"),
        n("Flatten", ["s"], ["f"], name="flat", axis=1),
        n("Reshape", ["f", "shape"], ["r"], name="reshape"),
        n(
            "Constant", [], ["half"], name="const",
            value=numpy_helper.from_array(np.array(0.5, F32))
        ),
        n("Sub", ["r", "mean"], ["a"], name="sub"),
        n("Mul", ["a", "half"], ["b"], name="mul"),
        n("Clip", ["b", "lo", "hi"], ["c"], name="clip"),
        n("MatMul", ["c", "w1"], ["m"], name="matmul"),
        n("Add", ["m", "b1"], ["h"], name="add"),
        n("Relu", ["h"], ["hr"], name="relu"),
        n("Gemm", ["hr", "w2", "b2"], ["g"], name="gemm", alpha=0.75, beta=0.5),
        n("Tanh", ["g"], ["t"], name="tanh"),
        n("Identity", ["t"], ["ti"], name="ident"),
        n("Exp", ["ti"], ["e"], name="exp"),
        n("Sigmoid", ["ti"], ["sg"], name="sigmoid"),
        n("Softplus", ["ti"], ["sp"], name="softplus"),
        n("Div", ["e", "sp"], ["d"], name="div"),
        n("Add", ["d", "sg"], ["pwm"], name="out"),
    ]
    inits = {
        "ax1": np.array([1], np.int64), "shape": np.array([-1, 18], np.int64),
        "mean": rng.normal(0, 1, 18).astype(F32), "lo": np.array(-3.0, F32),
        "hi": np.array(3.0, F32), "w1": rng.normal(0, 0.5, (18, 32)).astype(F32),
        "b1": rng.normal(0, 0.5, 32).astype(F32), "w2": rng.normal(0, 0.5, (32, 4)).astype(F32),
        "b2": rng.normal(0, 0.5, (1, 4)).astype(F32)
    }
    return hand_graph(nodes, inits, opset)


@pytest.mark.parametrize("opset", [17, 20])
def test_every_supported_op(tmp_path, inputs, opset):
    onnx_path = tmp_path / "hand.onnx"
    onnx.save(every_op_graph(opset), onnx_path)
    export_c(onnx_path, tmp_path)
    obs = inputs[:20_000]
    status, pwm = assert_bit_exact(tmp_path, onnx_path, obs)
    assert_close_to_ort(onnx_path, obs, pwm, status)


def test_unsupported_op_one_error_nothing_written(tmp_path):
    nodes = [helper.make_node("Cos", ["obs"], ["x"], name="my_cos"),
             helper.make_node("Slice", ["x", "st", "en"], ["pwm"], name="my_slice")]
    onnx_path = tmp_path / "bad.onnx"
    onnx.save(hand_graph(nodes, {"st": np.array([0], np.int64), "en": np.array([4], np.int64)}),
              onnx_path)
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(UnsupportedOpError) as err:
        export_c(onnx_path, out)
    msg = str(err.value)
    assert "'Cos'" in msg and "'my_cos'" in msg and "Gemm" in msg and "LayerNormalization" in msg
    assert list(out.iterdir()) == []
    parser = argparse.ArgumentParser()
    export_cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["export", "c", str(onnx_path), "--out", str(out)])
    with pytest.raises(ValueError, match="Cos"):
        args.func(args)
    assert list(out.iterdir()) == []


def test_contract_is_checked(tmp_path):
    model = every_op_graph(18)
    path = tmp_path / "x.onnx"
    model.metadata_props[0].value = "0123456789abcdef"
    onnx.save(model, path)
    with pytest.raises(ValueError, match="contract"):
        export_c(path, tmp_path)
    onnx.save(every_op_graph(18).__class__(), path)
    with pytest.raises(GraphError):
        export_c(path, tmp_path)
    assert not (tmp_path / "policy.c").exists()
    del model.metadata_props[:]  # a foreign file: the generic contract obs[18] -> act[4]
    onnx.save(model, path)
    export_c(path, tmp_path)
    hdr = (tmp_path / "policy.h").read_text()
    assert "#define QP_OBS_OBS 0" in hdr and "#define QP_ACT_ACT 0" in hdr
    assert contract_hash() not in hdr


def test_failsafe_on_nonfinite(default_policy):
    folder, onnx_path = default_policy
    obs = np.zeros((3, 18), F32)
    obs[0, 4], obs[1, 17], obs[2, 0] = np.nan, np.inf, -np.inf
    for status, pwm in (CPolicy(folder)(obs), ReferencePolicy(onnx_path).run(obs)):
        assert status.tolist() == [STATUS_NONFINITE_INPUT] * 3 and not pwm.any()
    status, pwm = CPolicy(folder)(np.zeros(18, F32))
    assert status == 0 and pwm.shape == (4,)
    assert ReferencePolicy(onnx_path)(np.zeros(18, F32)).shape == (4,)


def test_cli_all(tmp_path):
    from quadpilot.train.checkpoint import random_checkpoint
    ckpt = tmp_path / "c.pt"
    random_checkpoint(ckpt, seed=1)
    parser = argparse.ArgumentParser()
    export_cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["export", "all", str(ckpt), "--out", str(tmp_path / "out"),
                              "--exporter", "torchscript", "--opset", "17"])
    assert args.func(args) == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["policy.c", "policy.h",
                                                                     "policy.onnx"]


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["tanh_64x64", "tanh_deep_32x4", "tanh_wide_256",
                                   "relu_64x64", "sigmoid_head"])
def test_all_host_builds_bit_exact(tmp_path, inputs, shape):
    onnx_path = export_shape(tmp_path, shape)
    builds = [("gcc", ("-O0",)), ("gcc", ("-O2",)), ("gcc", ("-O3",)), ("gcc", ("-O3", "-mavx2")),
              ("clang", ("-O2",))]
    reference = ReferencePolicy(onnx_path).run(inputs)  # the same for every build: run it once
    for cc, flags in builds:
        if shutil.which(cc) is None:
            continue
        status, pwm = assert_bit_exact(tmp_path, onnx_path, inputs, reference, cc=cc, cflags=flags)
    assert_close_to_ort(onnx_path, inputs, pwm, status)


@pytest.mark.slow
@pytest.mark.parametrize("exporter", ["dynamo", "torchscript"])
@pytest.mark.parametrize("opset", [17, 18, 19, 20])
def test_exporter_opset_matrix(tmp_path, inputs, exporter, opset):
    onnx_path = export_shape(tmp_path, "tanh_64x64", exporter, opset)
    status, pwm = assert_bit_exact(tmp_path, onnx_path, inputs[:20_000])
    assert_close_to_ort(onnx_path, inputs[:20_000], pwm, status)


def test_integral_layout_policy(tmp_path):
    """A checkpoint of the 21-float "integral" layout exports with its own dimension."""
    from quadpilot.export.onnx_export import export_onnx
    from quadpilot.train.checkpoint import random_checkpoint
    random_checkpoint(tmp_path / "c.pt", seed=2, layout="integral")
    onnx_path = export_onnx(tmp_path / "c.pt", tmp_path / "policy.onnx")[0]
    export_c(onnx_path, tmp_path)
    assert "#define QP_OBS_DIM 21" in (tmp_path / "policy.h").read_text()
    assert "QP_OBS_POS_ERROR_INTEGRAL 18" in (tmp_path / "policy.h").read_text()
    obs = np.random.default_rng(0).uniform(-3, 3, (5000, 21)).astype(F32)
    status, pwm = assert_bit_exact(tmp_path, onnx_path, obs)
    assert_close_to_ort(onnx_path, obs, pwm, status)


@pytest.mark.slow
def test_c_policy_and_reference_fly_the_same_flight(tmp_path):
    """Through the flight engine, the compiled C policy (ctypes) and the numpy reference fly the
    step response to the same positions bit for bit, and a batch of random starts alike."""
    from quadpilot.sim.flight import fly, fly_batch
    from quadpilot.sim.scenarios import scenario_task
    from quadpilot.sim.vec_env import TaskConfig
    onnx_path = export_shape(tmp_path / "p")
    c, ref = CPolicy(tmp_path / "p"), ReferencePolicy(onnx_path)
    task = scenario_task("step", max_steps=60)
    a, b = fly(c, task), fly(ref, task)
    assert a.steps == b.steps > 0
    assert np.array_equal(a.position, b.position) and np.array_equal(
        a.pwm.view(np.uint32), b.pwm.view(np.uint32)
    )
    starts = TaskConfig(random_start=True, max_steps=30)
    for x, y in zip(fly_batch(c, starts, [1, 2, 3]), fly_batch(ref, starts, [1, 2, 3])):
        assert np.array_equal(x.position, y.position)
