"""Emitter for Clip; a missing bound becomes +/-FLT_MAX (no finite value passes it)."""

from __future__ import annotations

import numpy as np

from quadpilot.export.codegen.c_format import hex_float
from quadpilot.export.codegen.context import Context
from quadpilot.export.onnx_graph import Step


def _bound(value, missing: str) -> str:
    return missing if np.isinf(value) else hex_float(value)


def emit(step: Step, ctx: Context) -> list[str]:
    lo = _bound(step.params["lo"], "-FLT_MAX")
    hi = _bound(step.params["hi"], "FLT_MAX")
    return [f"qp_clip({ctx.buf(step.inputs[0].tensor)}, {ctx.buf(step.output)}, "
            f"{ctx.size(step.output)}, {lo}, {hi});"]
