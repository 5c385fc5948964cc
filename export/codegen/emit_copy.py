"""Emitters for static data movement: Slice/Split (one strided copy) and Concat (one copy
per operand into its offset of the output)."""

from __future__ import annotations

from quadpilot.export.codegen.context import Context
from quadpilot.export.onnx_graph import Step


def emit_slice(step: Step, ctx: Context) -> list[str]:
    p = step.params
    return [f"qp_copy(({ctx.buf(step.inputs[0].tensor)}) + {p['start']}, {p['stride']}, "
            f"{ctx.buf(step.output)}, {p['count']});"]


def emit_concat(step: Step, ctx: Context) -> list[str]:
    lines, offset = [], 0
    for operand in step.inputs:
        if operand.tensor is not None:
            src, n = ctx.buf(operand.tensor), ctx.program.size(operand.tensor)
        else:
            src, n = ctx.constant(operand.const, f"{step.node}: Concat operand"), operand.const.size
        lines.append(f"qp_copy({src}, 1, ({ctx.buf(step.output)}) + {offset}, {n});")
        offset += n
    return lines
