"""Emitter for Tanh, Relu, Sigmoid, Exp and Softplus (optionally thresholded)."""

from __future__ import annotations

from quadpilot.export.codegen.c_format import hex_float
from quadpilot.export.codegen.context import Context
from quadpilot.export.onnx_graph import Step

C_FUNCS = {"tanh": "qp_tanh", "relu": "qp_relu", "sigmoid": "qp_sigmoid", "exp": "qp_exp",
           "softplus": "qp_softplus"}


def emit(step: Step, ctx: Context) -> list[str]:
    args = [ctx.buf(step.inputs[0].tensor), ctx.buf(step.output), ctx.size(step.output)]
    if step.op == "softplus":
        t = step.params["threshold"]
        args.append("QP_SOFTPLUS_NO_THRESHOLD" if t is None else hex_float(t))
    return [f"{C_FUNCS[step.op]}({', '.join(args)});"]
