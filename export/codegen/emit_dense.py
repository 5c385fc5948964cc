"""Emitter for dense steps (ONNX Gemm, MatMul): weights stored transposed [in][out]."""

from __future__ import annotations

from quadpilot.export.codegen.context import Context
from quadpilot.export.onnx_graph import Step


def emit(step: Step, ctx: Context) -> list[str]:
    w_t = step.params["w_t"]
    n_in, n_out = w_t.shape
    w = ctx.constant(w_t, f"{step.node}: weights transposed [{n_in}][{n_out}]")
    bias = step.params["bias"]
    b = "NULL" if bias is None else ctx.constant(bias, f"{step.node}: bias [{n_out}]")
    return [f"qp_dense({ctx.buf(step.inputs[0].tensor)}, {n_in}, {w}, {n_out}, {b}, {n_out}, "
            f"{ctx.buf(step.output)});"]
