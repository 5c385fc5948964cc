"""Emitter for the unary kernels: Tanh, Relu, Sigmoid, Exp, Softplus (optionally
thresholded), LeakyRelu, Elu, Selu, HardSigmoid, HardSwish, Neg, Abs; float32 attributes
are passed as hexadecimal literals in the ONNX attribute order."""

from __future__ import annotations

from quadpilot.export.codegen.c_format import hex_float
from quadpilot.export.codegen.context import Context
from quadpilot.export.onnx_graph import UNARY_PARAMS, Step


def emit(step: Step, ctx: Context) -> list[str]:
    args = [ctx.buf(step.inputs[0].tensor), ctx.buf(step.output), ctx.size(step.output)]
    if step.op == "softplus":
        t = step.params["threshold"]
        args.append("QP_SOFTPLUS_NO_THRESHOLD" if t is None else hex_float(t))
    args += [hex_float(step.params[k]) for k in UNARY_PARAMS[step.op]]
    return [f"qp_{step.op}({', '.join(args)});"]
