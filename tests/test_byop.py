"""Bring your own policy: foreign ONNX actors -> C, bit-exact with the numpy reference, close
to onnxruntime; declared and generic contracts; refusals; --prefix and the arena entry."""

import os
import shutil
import subprocess

import numpy as np
import onnx
import onnxruntime as ort
import pytest
from onnx import TensorProto, helper, numpy_helper

from byop_clients import CLIENTS, PX4_CONTRACT
from quadpilot.cli import main as quadpilot_main
from quadpilot.export.crosscheck import parity_inputs, prepare_policy
from quadpilot.c_runtime.ctypes_policy import RUNTIME, CPolicy, runtime_sources
from quadpilot.export.policy_contract import load_contract
from quadpilot.export.reference import STATUS_NONFINITE_INPUT, ReferencePolicy

F32 = np.float32
NEEDS = {"sb3_ppo": "stable_baselines3", "sb3_sac": "stable_baselines3",
         "sklearn_mlp": "skl2onnx"}
ORT_ROWS = 2000
CROSS_ROWS = 10_000      # per client and build in the slow suite (make -C c_runtime cross: 100,000)
CROSS_BUILDS = ("gcc-O0", "gcc-O2", "gcc-O3", "gcc-O3-avx2", "clang-O2", "armv7hf-O2",
                "aarch64-O3", "cortex-m4f")
"""The run_cross.sh builds the foreign clients are checked on (make -C c_runtime cross runs
every build: the soft-float Cortex-M3 and RV32IMC there, not here, for time)."""


SLOW_TO_BUILD = ("sb3_sac", "cleanrl")  # SAC's gradient steps; the dynamo exporter's time


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """name -> (onnx path, contract path): each client built once per module."""
    cache = {}

    def get(name):
        if name not in cache:
            if name in NEEDS:
                pytest.importorskip(NEEDS[name])
            cache[name] = CLIENTS[name](tmp_path_factory.mktemp(name))
        return cache[name]
    return get


@pytest.fixture(scope="module", params=[pytest.param(n, marks=pytest.mark.slow)
                                        if n in SLOW_TO_BUILD else n for n in sorted(CLIENTS)])
def client(request, built):
    return (request.param, *built(request.param))


def ort_outputs(onnx_path, obs: np.ndarray) -> np.ndarray:
    """onnxruntime's first output, row by row where the graph's batch is fixed at 1."""
    session = ort.InferenceSession(str(onnx_path))
    feed = session.get_inputs()[0]
    if feed.shape[0] == 1:
        return np.concatenate([session.run(None, {feed.name: row[None]})[0].reshape(1, -1)
                               for row in obs])
    return session.run(None, {feed.name: obs})[0].reshape(len(obs), -1)


def mapped(contract, y: np.ndarray) -> np.ndarray:
    """The contract's output mapping applied to a raw network output (float64)."""
    m = contract.mapping
    y = y.astype(np.float64)
    if m.kind == "affine":
        y = y * m.scale + m.offset
    return y if m.kind == "raw" else np.clip(y, *m.bounds())


def cli(*args) -> int:
    return quadpilot_main([str(a) for a in args])


def test_client_exports_bit_exact_and_close_to_ort(client, tmp_path, capsys):
    name, onnx_path, contract = client
    out = tmp_path / "c"
    out.mkdir()
    assert cli("export", "c", onnx_path, "--out", out,
               *(["--contract", contract] if contract else [])) == 0
    ref = ReferencePolicy(onnx_path, load_contract(contract) if contract else None)
    c = ref.program.contract
    obs = parity_inputs(20_000, seed=3, dim=c.obs_dim)
    status_c, act_c = CPolicy(out)(obs)
    status_r, act_r = ref.run(obs)
    assert act_c.shape == (len(obs), c.act_dim)
    assert np.array_equal(status_c, status_r)
    assert np.array_equal(act_c.view(np.uint32), act_r.view(np.uint32)), name
    bad = ~np.all(np.isfinite(obs), axis=1)
    assert np.all(status_c[bad] == STATUS_NONFINITE_INPUT)
    assert np.all(act_c[bad] == np.asarray(c.failsafe, F32))
    rows = obs[~bad][:ORT_ROWS]
    rows = rows[np.all(np.abs(rows) < 1e3, axis=1)]  # onnxruntime's own overflow aside
    want = mapped(c, ort_outputs(onnx_path, rows))
    got = ref.run(rows)[1]
    assert np.abs(got - want).max() <= 1e-5 * np.abs(want).max(), name


def test_contract_show(client, capsys):
    name, onnx_path, contract = client
    assert cli("contract", "show", onnx_path, *(["--contract", contract] if contract else [])) == 0
    text = capsys.readouterr().out
    if contract:
        assert "pos_error" in text and "rotation_6d" in text and "0.5 * y + 0.5" in text
    else:
        assert "contract: generic" in text and "obs (" in text and "act (" in text
    if name == "sb3_ppo":  # the recipe's value and log-prob outputs are not the policy
        assert "dropped" in text


def test_declared_contract_macros_and_failsafe(tmp_path, built):
    onnx_path, _ = built("px4_neural")
    contract = tmp_path / "px4.toml"
    text = PX4_CONTRACT.replace("failsafe = [0.0, 0.0, 0.0, 0.0]",
                                "failsafe = [0.1, 0.2, 0.3, 0.4]")
    contract.write_text(text)
    assert cli("export", "c", onnx_path, "--out", tmp_path, "--contract", contract) == 0
    hdr = (tmp_path / "policy.h").read_text()
    for macro in ("QP_OBS_DIM 15", "QP_ACT_DIM 4", "QP_OBS_POS_ERROR 0", "QP_OBS_ROTATION_6D 3",
                  "QP_OBS_LIN_VEL 9", "QP_OBS_ANG_VEL 12", "QP_ACT_MOTOR 0"):
        assert f"#define {macro}" in hdr
    assert "QP_FAILSAFE_ACT {" in hdr
    obs = np.zeros((2, 15), F32)
    obs[0, 3] = np.nan
    obs[1] = 0.25
    status, act = CPolicy(tmp_path)(obs)
    assert status[0] == STATUS_NONFINITE_INPUT and act[0].tolist() == [F32(0.1), F32(0.2),
                                                                      F32(0.3), F32(0.4)]
    assert status[1] == 0 and np.all((act[1] >= 0.0) & (act[1] <= 1.0))


def graph(nodes, inits, inputs=None, out_dim=4, opset=18, in_dims=("N", 18),
          in_type=TensorProto.FLOAT):
    inputs = inputs or [helper.make_tensor_value_info("obs", in_type, list(in_dims))]
    g = helper.make_graph(nodes, "byop", inputs,
                          [helper.make_tensor_value_info("y", TensorProto.FLOAT, ["N", out_dim])],
                          [numpy_helper.from_array(np.asarray(v), k) for k, v in inits.items()])
    return helper.make_model(g, opset_imports=[helper.make_opsetid("", opset)])


def dense_graph(**kw):
    w = np.random.default_rng(0).normal(0, 0.3, (18, 4)).astype(F32)
    return graph([helper.make_node("MatMul", ["obs", "w"], ["y"], name="mm")], {"w": w}, **kw)


def refused(tmp_path, capsys, model, *words, contract_text=None):
    path = tmp_path / "m.onnx"
    onnx.save(model, path)
    out = tmp_path / "out"
    out.mkdir(exist_ok=True)
    extra = []
    if contract_text is not None:
        (tmp_path / "c.toml").write_text(contract_text)
        extra = ["--contract", tmp_path / "c.toml"]
    assert cli("export", "c", path, "--out", out, *extra) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("quadpilot export: error: ") and "\n" not in err
    for w in words:
        assert w in err, err
    assert list(out.iterdir()) == []


def test_refusals_one_line_exit_2_nothing_written(tmp_path, capsys):
    n = helper.make_node
    refused(tmp_path, capsys, graph([n("Cos", ["obs"], ["c"], name="cos1"),
                                     n("MatMul", ["c", "w"], ["y"], name="mm")],
                                    {"w": np.ones((18, 4), F32)}), "'Cos'", "'cos1'", "HardSwish")
    two = [helper.make_tensor_value_info(k, TensorProto.FLOAT, ["N", 18]) for k in ("obs", "h")]
    refused(tmp_path, capsys, graph([n("Add", ["obs", "h"], ["a"]), n("MatMul", ["a", "w"], ["y"])],
                                    {"w": np.ones((18, 4), F32)}, inputs=two),
            "one input", "'obs'", "'h'")
    refused(tmp_path, capsys, dense_graph(in_dims=("N", "D")), "dynamic dimension", "'D'")
    refused(tmp_path, capsys, dense_graph(in_type=TensorProto.DOUBLE), "'obs'", "DOUBLE")
    refused(tmp_path, capsys, dense_graph(in_dims=(8, 18)), "fixed batch of 8")
    refused(tmp_path, capsys, graph([n("Cast", ["obs"], ["i"], name="to_int", to=TensorProto.INT32),
                                     n("Cast", ["i"], ["f"], to=TensorProto.FLOAT),
                                     n("MatMul", ["f", "w"], ["y"])], {"w": np.ones((18, 4), F32)}),
            "'Cast'", "'to_int'", "INT32")
    refused(tmp_path, capsys, dense_graph(), "declares 15 inputs", "has 18",
            contract_text=PX4_CONTRACT)
    refused(tmp_path, capsys, dense_graph(), "output_mapping kind 'scale'",
            contract_text=PX4_CONTRACT.replace('kind = "affine"', 'kind = "scale"'))
    path = tmp_path / "m.onnx"
    assert cli("export", "c", path, "--out", tmp_path / "out", "--prefix", "2bad") == 2
    assert "prefix '2bad'" in capsys.readouterr().err


TWO_POLICIES_MAIN = r"""
#include <stdio.h>
#include "px4_policy.h"
#include "clean_policy.h"

int main(void)
{
    static float arena[PX4_ARENA_FLOATS];
    float a[PX4_OBS_DIM], b[CLEAN_OBS_DIM], ya[PX4_ACT_DIM], yb[CLEAN_ACT_DIM], za[PX4_ACT_DIM];
    int i, s = 0;
    for (i = 0; i < PX4_OBS_DIM; ++i) a[i] = 0.1f * (float)i - 0.5f;
    for (i = 0; i < CLEAN_OBS_DIM; ++i) b[i] = 0.05f * (float)i;
    s |= px4_policy(a, ya);
    s |= px4_policy_arena(a, za, arena);
    s |= clean_policy(b, yb);
    for (i = 0; i < PX4_ACT_DIM; ++i) printf("%a %a\n", (double)ya[i], (double)za[i]);
    for (i = 0; i < CLEAN_ACT_DIM; ++i) printf("%a\n", (double)yb[i]);
    return s;
}
"""


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
def test_two_prefixed_policies_link_into_one_program(tmp_path, built):
    px4, contract = built("px4_neural")
    clean = tmp_path / "clean.onnx"
    onnx.save(new_ops_graph(21), clean)
    out = tmp_path / "fw"
    out.mkdir()
    assert cli("export", "c", px4, "--out", out, "--contract", contract, "--prefix", "px4") == 0
    assert cli("export", "c", clean, "--out", out, "--prefix", "clean") == 0
    hdr = (out / "px4_policy.h").read_text()
    assert "#ifndef PX4_POLICY_H" in hdr and "QP_" not in hdr.replace("QP_STREAM", "")
    (out / "main.c").write_text(TWO_POLICIES_MAIN)
    exe = tmp_path / "two"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                    "-ffp-contract=off", "-O2", f"-I{RUNTIME / 'include'}", f"-I{out}",
                    str(out / "main.c"), str(out / "px4_policy.c"), str(out / "clean_policy.c"),
                    *map(str, runtime_sources()), "-o", str(exe)], check=True)
    lines = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    got = np.array([float.fromhex(v) for v in lines], F32)
    a = np.array([F32(0.1) * F32(i) - F32(0.5) for i in range(15)], F32)
    b = np.array([F32(0.05) * F32(i) for i in range(18)], F32)
    want_a = ReferencePolicy(px4, load_contract(contract))(a)
    want_b = ReferencePolicy(clean)(b)
    assert np.array_equal(got[0:8:2], want_a) and np.array_equal(got[1:8:2], want_a)
    assert np.array_equal(got[8:], want_b)


@pytest.mark.slow
@pytest.mark.timeout(7200)
def test_clients_cross_builds_bit_exact(tmp_path, built):
    """Every foreign client (the module's builds of them), and the graph of every new op,
    through cross/run_cross.sh (the builds of make -C c_runtime cross) on CROSS_ROWS inputs of
    its own width."""
    missing = [t for t in ("arm-linux-gnueabihf-gcc", "aarch64-linux-gnu-gcc", "qemu-arm",
                           "qemu-aarch64", "qemu-system-arm", "arm-none-eabi-gcc")
               if not shutil.which(t)]
    if missing:
        pytest.skip(f"cross tools not installed: {', '.join(missing)}")
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("skl2onnx")
    for name in CLIENTS:
        onnx_path, contract = built(name)
        prepare_policy(onnx_path, tmp_path / "cross" / name, CROSS_ROWS, contract)
    onnx.save(new_ops_graph(21), tmp_path / "new_ops.onnx")
    prepare_policy(tmp_path / "new_ops.onnx", tmp_path / "cross" / "new_ops", CROSS_ROWS)
    env = {**os.environ, "QP_CROSS_BUILDS": " ".join(CROSS_BUILDS)}
    result = subprocess.run(["sh", str(RUNTIME / "cross" / "run_cross.sh"),
                             str(tmp_path / "cross")], capture_output=True, text=True, timeout=3600,
                            env=env)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    for target in CROSS_BUILDS:
        for name in [*CLIENTS, "new_ops"]:
            want = f"PASS {target} {name}: {CROSS_ROWS} rows bit-exact"
            assert want in result.stdout, result.stdout


def new_ops_graph(opset: int):
    """Every op added for foreign actors, on [N, 18] -> [N, 4] (LayerNormalization from
    opset 17, HardSwish from 14)."""
    rng = np.random.default_rng(11)
    n = helper.make_node

    def r(*shape):
        return rng.normal(0, 0.4, shape).astype(F32)

    nodes = [
        n("Slice", ["obs", "s0", "s1", "ax", "st"], ["odd"], name="slice_odd"),       # 9
        n("Split", ["obs", "sp"], ["p0", "p1"], name="split", axis=1),               # 6 + 12
        n("Neg", ["p0"], ["neg"], name="neg"),
        n("Abs", ["p1"], ["abs"], name="abs"),
        n("Concat", ["odd", "neg", "abs"], ["cat"], name="concat", axis=-1),  # 9 + 6 + 12
        n("Transpose", ["w1t"], ["w1"], name="transpose_w", perm=[1, 0]),
        n("MatMul", ["cat", "w1"], ["m1"], name="matmul_t"),
        n("BatchNormalization", ["m1", "g", "b", "mu", "var"], ["bn1"], name="bn_folded",
          epsilon=1e-3),
        n("LeakyRelu", ["bn1"], ["lr"], name="leaky", alpha=0.1),
        n("Gemm", ["lr", "w2", "c2"], ["g2"], name="gemm_tb", transB=1, alpha=0.5, beta=2.0),
        n("Selu", ["g2"], ["se"], name="selu"),
        n("Elu", ["se"], ["el"], name="elu", alpha=0.7),
        n("BatchNormalization", ["el", "g", "b", "mu", "var"], ["bn2"], name="bn_kernel"),
        n("HardSigmoid", ["bn2"], ["hs"], name="hsig", alpha=0.3, beta=0.4),
        n("Max", ["hs", "bn2"], ["mx"], name="max"),
        n("Min", ["mx", "half"], ["mn"], name="min"),
        n("Clip", ["mn", "lo", "hi"], ["cl"], name="clip_inputs"),
    ]
    last = "cl"
    if opset >= 14:
        nodes.append(n("HardSwish", [last], ["hw"], name="hswish"))
        last = "hw"
    if opset >= 17:
        nodes.append(n("LayerNormalization", [last, "lg", "lb"], ["ln"], name="layer_norm",
                       epsilon=1e-4))
        last = "ln"
    nodes.append(n("Gemm", [last, "w3"], ["y"], name="head"))
    inits = {"s0": np.array([1], np.int64), "s1": np.array([18], np.int64),
             "ax": np.array([1], np.int64), "st": np.array([2], np.int64),
             "sp": np.array([6, 12], np.int64), "w1t": r(24, 27),
             "g": rng.uniform(0.5, 1.5, 24).astype(F32), "b": r(24), "mu": r(24),
             "var": rng.uniform(0.5, 2.0, 24).astype(F32), "w2": r(24, 24), "c2": r(24),
             "half": np.array(0.5, F32), "lo": np.array(-0.8, F32), "hi": np.array(0.45, F32),
             "lg": rng.uniform(0.5, 1.5, 24).astype(F32), "lb": r(24), "w3": r(24, 4)}
    return graph(nodes, inits, opset=opset)


@pytest.mark.parametrize("opset", [pytest.param(13, marks=pytest.mark.slow), 21])
def test_new_ops_bit_exact_and_close_to_ort(tmp_path, opset):
    path = tmp_path / "ops.onnx"
    onnx.save(new_ops_graph(opset), path)
    assert cli("export", "c", path, "--out", tmp_path) == 0
    ref = ReferencePolicy(path)
    kinds = {f"{type(s).__name__}:{s.op}" for s in ref.program.steps}
    assert {"Slice:slice", "Concat:concat", "Unary:neg", "Unary:abs", "Unary:leaky_relu",
            "Unary:selu", "Unary:elu", "Unary:hard_sigmoid", "Binary:max", "Binary:min"} <= kinds
    assert sum(s.node.endswith("+ bn_folded") for s in ref.program.steps) == 1
    assert ("Unary:hard_swish" in kinds) == (opset >= 14)
    assert ("LayerNorm:layer_norm" in kinds) == (opset >= 17)
    obs = parity_inputs(20_000, seed=5, recorded=0)
    status_c, act_c = CPolicy(tmp_path)(obs)
    status_r, act_r = ref.run(obs)
    assert np.array_equal(status_c, status_r)
    assert np.array_equal(act_c.view(np.uint32), act_r.view(np.uint32))
    rows = obs[np.all(np.abs(obs) < 1e3, axis=1)][:ORT_ROWS]
    want = ort_outputs(path, rows)
    assert np.abs(ref.run(rows)[1] - want).max() <= 1e-5 * np.abs(want).max()


def readme_sb3_block() -> str:
    from quadpilot.base.resources import c_runtime_dir
    text = (c_runtime_dir().parent / "README.md").read_text()
    section = text.split("## Bring your own policy", 1)[1]
    return section.split("```sh\n", 1)[1].split("```", 1)[0]


@pytest.mark.slow
def test_readme_sb3_snippet_runs(tmp_path):
    """The README's SB3 -> C commands, pasted as they are, with a tiny training budget."""
    pytest.importorskip("stable_baselines3")
    import os
    import sys
    block = readme_sb3_block()
    assert "model.learn(total_timesteps=200_000)" in block
    block = block.replace("total_timesteps=200_000", "total_timesteps=128")
    env = dict(os.environ, PATH=f"{os.path.dirname(sys.executable)}:{os.environ['PATH']}")
    result = subprocess.run(["bash", "-euo", "pipefail", "-c", block], cwd=tmp_path, env=env,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert "100 * y + 0, clipped to pwm_percent" in result.stdout
    assert (tmp_path / "ppo_c" / "policy.o").is_file()
    hdr = (tmp_path / "ppo_c" / "policy.h").read_text()
    assert "#define QP_OBS_DIM 18" in hdr and "#define QP_ACT_MOTOR 0" in hdr


def test_contract_show_of_our_own_metadata(tmp_path, capsys):
    from quadpilot.sim.contract import contract_hash
    model = dense_graph()
    model.metadata_props.add(key="contract_hash", value=contract_hash())
    onnx.save(model, tmp_path / "own.onnx")
    assert cli("contract", "show", tmp_path / "own.onnx") == 0
    text = capsys.readouterr().out
    assert f"quadpilot metadata, hash {contract_hash()}" in text and "pos_error" in text
    model.metadata_props[0].value = "0123456789abcdef"  # another contract: refused
    onnx.save(model, tmp_path / "own.onnx")
    assert cli("contract", "show", tmp_path / "own.onnx") == 2
    assert "contract" in capsys.readouterr().err
