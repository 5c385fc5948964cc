"""Issue 19, the export side: opset ranges (case 7), Slice's attribute form (case 5), ONNX
folding bombs (case 3), failsafe outside the mapping's range, calibration rows beyond float32
and a --prefix that collides with the default names (case 7). Each refusal is one line, exit
2, nothing written."""

import numpy as np
import pytest
from onnx import TensorProto, helper, numpy_helper

from hostile_files import F32, dense_graph, graph, listing, peak_rss_run, refusal, save

PWM_CONTRACT = """
failsafe = {failsafe}
[[input]]
name = "obs"
size = 18
[[output]]
name = "motor"
size = 4
[output_mapping]
kind = "clip"
target = "pwm_percent"
"""


@pytest.mark.parametrize("opset", [7, 12, 22, 99])
def test_case7_file_opset_outside_tested_range(tmp_path, capsys, opset):
    onnx_path = save(dense_graph(opset=opset), tmp_path / "p.onnx")
    out = tmp_path / "out"
    out.mkdir()
    line = refusal(capsys, ["export", "c", onnx_path, "--out", out])
    assert f"imports opset {opset}; supported (tested): 13 to 21" in line
    assert listing(out) == []


@pytest.mark.parametrize("opset", [13, 21])
def test_case7_file_opset_inside_range_accepted(tmp_path, opset):
    from quadpilot.export.onnx_graph import load_program
    assert load_program(save(dense_graph(opset=opset), tmp_path / "p.onnx")).opset == opset


@pytest.mark.parametrize("opset", ["5", "16", "21", "99"])
def test_case7_export_onnx_opset_flag_outside_range(tmp_path, capsys, opset):
    line = refusal(capsys, ["export", "onnx", tmp_path / "ck.pt", "--out", tmp_path / "p.onnx",
                            "--opset", opset])
    assert line.endswith(f"argument --opset: must be an integer in 17..20, got '{opset}'")


@pytest.mark.parametrize("opset", [9, 13])
def test_case5_slice_attribute_form(tmp_path, capsys, opset):
    """Slice-1's attributes (starts/ends/axes), at its own opset and smuggled into a newer one."""
    node = helper.make_node("Slice", ["obs"], ["y"], name="old_slice", starts=[0], ends=[4],
                            axes=[1])
    path = save(graph([node], opset=opset), tmp_path / "p.onnx")
    line = refusal(capsys, ["contract", "show", path])
    assert "opset 9" in line if opset == 9 else "Slice" in line or "attribute" in line


def constant_of_shape_bomb(side: int):
    """ConstantOfShape [side, side] folded, then added to the output: a few hundred bytes."""
    shape = numpy_helper.from_array(np.array([side, side], np.int64), "shape")
    nodes = [helper.make_node("ConstantOfShape", ["shape"], ["big"], name="bomb",
                              value=helper.make_tensor("v", TensorProto.FLOAT, [1], [1.0])),
             helper.make_node("ReduceSum", ["big"], ["s"], name="sum", keepdims=0),
             helper.make_node("MatMul", ["obs", "w"], ["m"], name="mm"),
             helper.make_node("Add", ["m", "s"], ["y"], name="add")]
    model = graph(nodes, {"w": np.zeros((18, 4), F32)})
    model.graph.initializer.append(shape)
    return model


@pytest.mark.parametrize("side", [20000, 1 << 20])
def test_case3_onnx_folding_bomb_refused_before_allocation(tmp_path, capsys, side):
    path = save(constant_of_shape_bomb(side), tmp_path / "bomb.onnx")
    assert path.stat().st_size < 1024
    line = refusal(capsys, ["contract", "show", path])
    assert f"node 'bomb': ConstantOfShape result would hold {side * side} elements" in line
    assert "QUADPILOT_MEMORY_BUDGET_MB" in line


def test_case3_onnx_expand_and_broadcast_bombs(tmp_path, capsys):
    row = np.ones((1, 20000), F32)
    col = np.ones((20000, 1), F32)
    nodes = [helper.make_node("Mul", ["row", "col"], ["big"], name="outer"),
             helper.make_node("ReduceSum", ["big"], ["s"], name="sum", keepdims=0),
             helper.make_node("MatMul", ["obs", "w"], ["m"], name="mm"),
             helper.make_node("Add", ["m", "s"], ["y"], name="add")]
    path = save(graph(nodes, {"row": row, "col": col, "w": np.zeros((18, 4), F32)}),
                tmp_path / "outer.onnx")
    assert "node 'outer': Mul result would hold 400000000 elements" in refusal(
        capsys, ["contract", "show", path])
    shape = np.array([1 << 16, 1 << 16], np.int64)
    nodes[0] = helper.make_node("Expand", ["one", "shape"], ["big"], name="expand")
    path = save(graph(nodes, {"one": np.ones((1, 1), F32), "shape": shape,
                              "w": np.zeros((18, 4), F32)}), tmp_path / "expand.onnx")
    assert "node 'expand': Expand result would hold 4294967296 elements" in refusal(
        capsys, ["contract", "show", path])


def test_case3_onnx_wide_input_refused(tmp_path, capsys):
    """A declared input of 2^40 features would make the lowering's probes of that size."""
    node = helper.make_node("Slice", ["obs", "s", "e", "a"], ["y"], name="slice")
    inits = {"s": np.array([0], np.int64), "e": np.array([4], np.int64),
             "a": np.array([1], np.int64)}
    path = save(graph([node], inits, n_in=1 << 40), tmp_path / "wide.onnx")
    line = refusal(capsys, ["contract", "show", path])
    assert "graph input 'obs'" in line and "memory budget" in line


@pytest.mark.slow
@pytest.mark.parametrize("side", [20000, 1 << 20])
def test_case3_onnx_folding_bomb_peak_memory(tmp_path, side):
    """The refusal's peak RSS: under 600 MiB (the interpreter with onnx and numpy is about
    150 MiB; the bomb asked for 1.6 GB or 4 TB)."""
    path = save(constant_of_shape_bomb(side), tmp_path / "bomb.onnx")
    rc, err, peak_mb = peak_rss_run(["contract", "show", path])
    assert rc == 2 and len(err) == 1 and "memory budget" in err[0], err
    assert peak_mb < 600, peak_mb


def test_case7_failsafe_outside_mapping_range(tmp_path, capsys):
    path = save(dense_graph(), tmp_path / "p.onnx")
    contract = tmp_path / "c.toml"
    contract.write_text(PWM_CONTRACT.format(failsafe="500.0"))
    out = tmp_path / "out"
    out.mkdir()
    line = refusal(capsys, ["export", "c", path, "--out", out, "--contract", contract])
    assert "failsafe 500.0 is outside the output mapping's range pwm_percent [0, 100]" in line
    assert listing(out) == []
    contract.write_text(PWM_CONTRACT.format(failsafe="[0.0, 0.0, 0.0, -1.0]"))
    assert "failsafe -1.0 is outside" in refusal(
        capsys, ["export", "c", path, "--out", out, "--contract", contract])


@pytest.mark.parametrize("prefix", ["qp", "QP", "qp_left", "Quadpilot"])
def test_case7_prefix_collides_with_default_names(tmp_path, capsys, prefix):
    path = save(dense_graph(), tmp_path / "p.onnx")
    out = tmp_path / "out"
    out.mkdir()
    line = refusal(capsys, ["export", "c", path, "--out", out, "--prefix", prefix])
    assert f"prefix {prefix!r} collides with the default policy's names" in line
    assert listing(out) == []


def test_case7_calibration_rows_beyond_float32_dropped(tmp_path):
    from quadpilot.export.quantize.calibration import load_observations
    rows = np.random.default_rng(0).normal(0, 1, (10, 18))
    rows[2, 3], rows[5, 0], rows[7, 7] = 1e300, np.nan, -np.inf
    np.save(tmp_path / "obs.npy", rows)
    obs, dropped = load_observations(tmp_path / "obs.npy", 18)
    assert dropped == 3 and obs.shape == (7, 18) and np.all(np.isfinite(obs))


def test_case5_calibration_npz_refused(tmp_path, capsys):
    from quadpilot.export.quantize.calibration import load_observations
    from quadpilot.export.quantize.partition import QuantizeError
    np.savez(tmp_path / "obs.npz", obs=np.zeros((10, 18)))
    with pytest.raises(QuantizeError, match="not a .npy array"):
        load_observations(tmp_path / "obs.npz", 18)
