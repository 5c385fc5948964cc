"""TEMPLATE for a new op (copy to ops/<op>.py, rename, list the module in ops.MODULES).

Here: a hypothetical Square, y = x * x elementwise, with a kernel qp_square(x, y, n) in
c_runtime/src/qp_square.c (declared in include/qp_kernels.h, tested by
tests/test_qp_square.c) and its numpy mirror `square` in c_runtime/mirror/kernels.py: the
same float32 operations in the same order, so C and reference agree bit for bit. Then add a
graph using the op to the bit-exactness tests (tests/test_byop.py new_ops_graph) and a row to
the op table of c_runtime/README.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from quadpilot.export.ops.step import F32, Operand, Step, Value

if TYPE_CHECKING:
    from quadpilot.export.codegen.context import Context
    from quadpilot.export.onnx_graph import Lowering


@dataclass(frozen=True)
class Square(Step):
    op = "square"            # the name in the generated C's comments
    in_place = True          # elementwise: may write over its dying input

    def reference(self, value: Value) -> np.ndarray:
        x = np.asarray(value(self.inputs[0]), F32)
        return x * x         # the real module calls its mirror: K.square(x)

    def emit(self, ctx: Context) -> list[str]:
        return [f"qp_square({ctx.buf(self.source)}, {ctx.buf(self.output)}, "
                f"{ctx.size(self.output)});"]


def lower(low: Lowering, node, attrs) -> None:
    x, shape = low.dynamic(node.input[0])        # refuses an input not computed from obs
    if attrs:
        raise low.refuse(f"attributes {sorted(attrs)}")
    low.emit(Square(low.node_name, (Operand(tensor=x),), node.output[0]), shape)


def fold(low: Lowering, args, attrs) -> np.ndarray:
    x = args[0].astype(F32)
    return x * x


LOWER = {"Square": lower}    # ONNX op type -> lowering (a computed input)
FOLD = {"Square": fold}      # ONNX op type -> folding (constant inputs)
