"""Sibling dense layers (two heads reading the same tensor) computed as one layer (a C
schedule, not an ONNX op).

The weights are concatenated along the outputs, so one kernel call keeps both heads'
accumulator chains in flight together (each head alone is bound by the add latency). Each
output neuron still performs exactly its own sum in its own order; only the schedule changes.
One qp_dense straight into the heads' buffers where the arena plan put them side by side,
else into a local buffer whose slices are then copied to each head's buffer.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from quadpilot.export.ops.dense import Dense
from quadpilot.export.ops.step import Step, Value

if TYPE_CHECKING:
    from quadpilot.export.codegen.context import Context
    from quadpilot.export.onnx_graph import Program

MAX_PAIR_OUTPUTS = 16
"""Widest pair (floats of a local buffer); wider heads are fast enough on their own."""


@dataclass(frozen=True)
class Pair(Step):
    first: Dense
    second: Dense
    op = "dense"

    def outputs(self) -> tuple[str, ...]:
        return (self.first.output, self.second.output)

    def reference(self, value: Value) -> np.ndarray:
        """The first head's output (the second is second.reference)."""
        return self.first.reference(value)

    def emit(self, ctx: Context) -> list[str]:
        a, b = self.first, self.second
        n_in, n_a, n_b = a.n_in, a.n_out, b.n_out
        n = n_a + n_b
        w = ctx.constant(np.concatenate([a.w_t, b.w_t], axis=1),
                         f"{a.node} + {b.node}: weights transposed [{n_in}][{n_a} + {n_b}]")
        bias = "NULL"
        if a.bias is not None:
            bias = ctx.constant(np.concatenate([a.bias, b.bias]),
                                f"{a.node} + {b.node}: bias [{n_a} + {n_b}]")
        ya, yb = ctx.buf(a.output), ctx.buf(b.output)
        if _adjacent(ya, n_a, yb):
            return [f"qp_dense({ctx.buf(self.source)}, {n_in}, {w}, {n}, {bias}, {n}, {ya});"]
        return [
            "{",
            f"    float pair[{n}];",
            "    size_t j;",
            f"    qp_dense({ctx.buf(self.source)}, {n_in}, {w}, {n}, {bias}, {n}, pair);",
            f"    for (j = 0; j < {n_a}; ++j) {{",
            f"        ({ya})[j] = pair[j];",
            "    }",
            f"    for (j = 0; j < {n_b}; ++j) {{",
            f"        ({yb})[j] = pair[{n_a} + j];",
            "    }",
            "}",
        ]


def _adjacent(ya: str, n_a: int, yb: str) -> bool:
    """Whether buffer yb starts where ya's n_a floats end (both arena offsets)."""
    head = "arena + "   # how codegen/buffers.py names an arena buffer
    if not (ya.startswith(head) and yb.startswith(head)):
        return False
    return int(yb[len(head):]) == int(ya[len(head):]) + n_a


def _pairable(a: Step, b: Step) -> bool:
    return (isinstance(a, Dense) and isinstance(b, Dense) and a.source == b.source
            and a.n_in == b.n_in and (a.bias is None) == (b.bias is None)
            and a.n_out + b.n_out <= MAX_PAIR_OUTPUTS)


def pair_dense(program: Program) -> Program:
    """The program with each dense step fused with the next sibling reading the same input."""
    steps = list(program.steps)
    out, used = [], set()
    for i, step in enumerate(steps):
        if i in used:
            continue
        partner = next((j for j in range(i + 1, len(steps))
                        if j not in used and _pairable(step, steps[j])), None)
        if partner is None:
            out.append(step)
            continue
        used.add(partner)
        out.append(Pair(f"{step.node} + {steps[partner].node}", step.inputs, step.output, step,
                        steps[partner]))
    return replace(program, steps=out)
