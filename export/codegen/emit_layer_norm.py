"""Emitter for LayerNormalization over the last axis (qp_layer_norm, row by row)."""

from __future__ import annotations

from quadpilot.export.codegen.c_format import hex_float
from quadpilot.export.codegen.context import Context
from quadpilot.export.onnx_graph import Step


def emit(step: Step, ctx: Context) -> list[str]:
    p = step.params
    cols = p["cols"]
    rows = ctx.program.size(step.output) // cols
    gamma = ctx.constant(p["gamma"], f"{step.node}: scale [{cols}]")
    beta = "NULL" if p["beta"] is None else ctx.constant(p["beta"], f"{step.node}: bias [{cols}]")
    return [f"qp_layer_norm({ctx.buf(step.inputs[0].tensor)}, {ctx.buf(step.output)}, {rows}, "
            f"{cols}, {gamma}, {beta}, {hex_float(p['eps'])});"]
