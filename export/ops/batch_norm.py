"""BatchNormalization in inference mode: y = x * s + t per channel (axis 1),
s = scale / sqrt(var + eps), t = B - mean * s. Folded into the weights of a preceding
Gemm/MatMul that only feeds it; else a Mul and an Add per channel (qp_binary). It has no
step of its own."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import onnx

from quadpilot.export.ops import binary
from quadpilot.export.ops.dense import Dense
from quadpilot.export.ops.step import F32

if TYPE_CHECKING:
    from quadpilot.export.onnx_graph import Lowering

ZERO = F32(0.0)


def lower(low: Lowering, node, attrs) -> None:
    if len([o for o in node.output if o]) != 1 or attrs.get("training_mode", 0):
        raise low.refuse("training mode (running statistics)")
    x, shape = low.dynamic(node.input[0])
    scale, bias, mean, var = (low.float_const(i, "BatchNormalization parameter")
                              for i in node.input[1:5])
    eps = F32(attrs.get("epsilon", 1e-5))
    s = (scale / np.sqrt(var + eps)).astype(F32)
    t = (bias - mean * s).astype(F32)
    prev = low.steps[-1] if low.steps else None
    if (isinstance(prev, Dense) and prev.output == x and low.uses.get(node.input[0]) == 1
            and low.uses.get(x, 1) == 1 and len(shape) == 1):
        b = ZERO if prev.bias is None else prev.bias
        low.steps[-1] = Dense(f"{prev.node} + {low.node_name}", prev.inputs, node.output[0],
                              (prev.w_t * s).astype(F32), (b * s + t).astype(F32))
        low.shapes[node.output[0]] = shape
        return
    per_channel = (shape[0],) + (1,) * (len(shape) - 1)
    mul = node.output[0] + "#scaled"
    for what, c in (("s", s), ("t", t)):
        low.consts[f"{node.output[0]}#{what}"] = c.reshape(per_channel)
    make = onnx.helper.make_node
    binary.lower(low, make("Mul", [node.input[0], node.output[0] + "#s"], [mul]), {})
    binary.lower(low, make("Add", [mul, node.output[0] + "#t"], [node.output[0]]), {})


LOWER = {"BatchNormalization": lower}
FOLD = {}
