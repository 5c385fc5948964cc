"""One module per op (export/ops/): the registry is the supported set, every step kind is a
typed dataclass, and the TEMPLATE module is a working op (what "adding an op" copies)."""

import dataclasses

import numpy as np
import pytest
from onnx import TensorProto, helper, numpy_helper

from quadpilot.export import ops
from quadpilot.export.codegen.generator import generate
from quadpilot.export.onnx_graph import SUPPORTED_OPS, UnsupportedOpError, lower_model
from quadpilot.export.ops import template
from quadpilot.export.ops.dense import Dense
from quadpilot.export.ops.step import Step
from quadpilot.export.reference import execute

F32 = np.float32


def square_model():
    w = np.random.default_rng(0).normal(size=(18, 4)).astype(F32)
    graph = helper.make_graph(
        [helper.make_node("Gemm", ["obs", "w"], ["h"], name="gemm"),
         helper.make_node("Square", ["h"], ["act"], name="square")], "square",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", 18])],
        [helper.make_tensor_value_info("act", TensorProto.FLOAT, ["N", 4])],
        [numpy_helper.from_array(w, "w")])
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), w


def test_supported_set_is_the_registry():
    assert set(SUPPORTED_OPS) == set(ops.LOWER) | set(ops.FOLD)
    assert "Square" not in SUPPORTED_OPS
    for module in ops.MODULES:
        assert all(callable(f) for f in [*module.LOWER.values(), *module.FOLD.values()])


def test_steps_are_frozen_dataclasses_without_dicts():
    for module in (*ops.MODULES, template):
        for cls in vars(module).values():
            if isinstance(cls, type) and issubclass(cls, Step) and cls is not Step:
                assert dataclasses.is_dataclass(cls), cls
                assert cls.__dataclass_params__.frozen, cls
                assert not any(f.type in ("dict", dict) for f in dataclasses.fields(cls)), cls


def test_template_op_lowers_runs_and_emits(monkeypatch):
    model, w = square_model()
    with pytest.raises(UnsupportedOpError, match="'Square'"):
        lower_model(model, "0" * 64)
    monkeypatch.setattr(ops, "LOWER", {**ops.LOWER, **template.LOWER})
    monkeypatch.setattr(ops, "FOLD", {**ops.FOLD, **template.FOLD})
    program = lower_model(model, "0" * 64)
    assert [type(s) for s in program.steps] == [Dense, template.Square]
    obs = np.random.default_rng(1).normal(size=(5, 18)).astype(F32)
    status, act = execute(program, obs)
    assert np.all(status == 0) and act.shape == (5, 4)
    hidden = program.steps[0].reference(lambda o: obs)
    assert np.array_equal(act, hidden * hidden)
    assert np.allclose(hidden, obs @ w, rtol=1e-5, atol=1e-5)
    source = generate(program, "square.onnx", "test")["policy.c"]
    assert "qp_square(" in source and "/* square: square -> act */" in source
