"""LayerNormalization over the last axis (qp_layer_norm, row by row); the Mean and InvStdDev
outputs must be unused."""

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
class LayerNorm(Step):
    cols: int                       # the normalised (last) axis
    eps: np.float32
    gamma: np.ndarray               # float32 [cols]
    beta: np.ndarray | None         # float32 [cols]
    op = "layer_norm"

    def reference(self, value: Value) -> np.ndarray:
        x = value(self.inputs[0])
        return K.layer_norm(x.reshape(-1, self.cols), self.gamma, self.beta,
                            self.eps).reshape(x.shape)

    def emit(self, ctx: Context) -> list[str]:
        cols = self.cols
        rows = ctx.program.size(self.output) // cols
        gamma = ctx.constant(self.gamma, f"{self.node}: scale [{cols}]")
        beta = ("NULL" if self.beta is None
                else ctx.constant(self.beta, f"{self.node}: bias [{cols}]"))
        return [f"qp_layer_norm({ctx.buf(self.source)}, {ctx.buf(self.output)}, {rows}, "
                f"{cols}, {gamma}, {beta}, {hex_float(self.eps)});"]


def lower(low: Lowering, node, attrs) -> None:
    if len([o for o in node.output if o]) != 1:
        raise low.refuse("Mean/InvStdDev outputs are used")
    x, shape = low.dynamic(node.input[0])
    axis = attrs.get("axis", -1) % (len(shape) + 1)
    if axis != len(shape):
        raise low.refuse(f"axis {attrs.get('axis')}; only the last axis")
    n = shape[-1]
    gamma = low.float_const(node.input[1], "Scale")
    beta = (low.float_const(node.input[2], "B") if len(node.input) > 2 and node.input[2]
            else None)
    params = []
    for key, c in (("gamma", gamma), ("beta", beta)):
        if c is None:
            params.append(None)
            continue
        try:
            params.append(np.broadcast_to(c, (n,)).astype(F32))
        except ValueError:
            raise low.refuse(f"{key} of shape {c.shape}") from None
    low.emit(LayerNorm(low.node_name, (Operand(tensor=x),), node.output[0], n,
                       F32(attrs.get("epsilon", 1e-5)), *params), shape)


LOWER = {"LayerNormalization": lower}
FOLD = {}
