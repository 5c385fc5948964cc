"""Emitter for Add/Sub/Mul/Div (qp_binary) and Min/Max (qp_min, qp_max); a constant
operand with one value is broadcast (step 0)."""

from __future__ import annotations

from quadpilot.export.codegen.context import Context
from quadpilot.export.onnx_graph import Step

C_OPS = {"add": "QP_ADD", "sub": "QP_SUB", "mul": "QP_MUL", "div": "QP_DIV"}


def emit(step: Step, ctx: Context) -> list[str]:
    args = []
    for operand in step.inputs:
        if operand.tensor is not None:
            args.append(f"{ctx.buf(operand.tensor)}, 1")
        else:
            name = ctx.constant(operand.const, f"{step.node}: {step.op} operand")
            args.append(f"{name}, {1 if operand.const.size > 1 else 0}")
    n = ctx.size(step.output)
    if step.op in C_OPS:
        return [f"qp_binary({C_OPS[step.op]}, {args[0]}, {args[1]}, {ctx.buf(step.output)}, {n});"]
    return [f"qp_{step.op}({args[0]}, {args[1]}, {ctx.buf(step.output)}, {n});"]
