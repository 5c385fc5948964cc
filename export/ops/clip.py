"""Clip (qp_clip): min/max as attributes or constant inputs; a missing bound becomes
+/-FLT_MAX in C (no finite value passes it)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from quadpilot.export.codegen.c_format import hex_float
from quadpilot.export.mirror import kernels as K
from quadpilot.export.ops.step import F32, Operand, Step, Value

if TYPE_CHECKING:
    from quadpilot.export.codegen.context import Context
    from quadpilot.export.onnx_graph import Lowering


@dataclass(frozen=True)
class Clip(Step):
    lo: np.float32
    hi: np.float32
    op = "clip"
    in_place = True

    def reference(self, value: Value) -> np.ndarray:
        return K.clip(value(self.inputs[0]), self.lo, self.hi)

    def emit(self, ctx: Context) -> list[str]:
        lo = "-FLT_MAX" if np.isinf(self.lo) else hex_float(self.lo)
        hi = "FLT_MAX" if np.isinf(self.hi) else hex_float(self.hi)
        return [f"qp_clip({ctx.buf(self.source)}, {ctx.buf(self.output)}, "
                f"{ctx.size(self.output)}, {lo}, {hi});"]


def clip(node: str, x: str, output: str, lo: float, hi: float) -> Clip:
    return Clip(node, (Operand(tensor=x),), output, F32(lo), F32(hi))


def lower(low: Lowering, node, attrs) -> None:
    x, shape = low.dynamic(node.input[0])
    bounds = []
    for pos, key, default in ((1, "min", -np.inf), (2, "max", np.inf)):
        name = node.input[pos] if len(node.input) > pos else ""
        if name:
            value = low.float_const(name, f"Clip {key}")
            if value.size != 1:
                raise low.refuse(f"{key} is not a scalar")
            bounds.append(F32(value.reshape(-1)[0]))
        else:
            bounds.append(F32(attrs.get(key, default)))
    low.emit(clip(low.node_name, x, node.output[0], *bounds), shape)


def fold(low, args, attrs) -> np.ndarray:
    lo, hi = (args + [None, None])[1:3]
    return K.clip(args[0], F32(-np.inf) if lo is None else lo, F32(np.inf) if hi is None else hi)


LOWER = {"Clip": lower}
FOLD = {"Clip": fold}
