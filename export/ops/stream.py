"""Streamed hidden layers (a C schedule, not an ONNX op): Dense -> elementwise activations ->
Dense, a block of hidden neurons at a time, so the hidden layer is never stored whole (stack
on microcontrollers).

For each block: the first layer's neurons of the block (a column block of its weights), the
activations on them, then the second layer's sums continued over those inputs
(qp_dense_acc). Every neuron of both layers performs the same operations in the same order
as the unfused steps, so the result is bit-identical; only the schedule changes. One C block
with a local hidden buffer of QP_STREAM_NEURONS floats.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from quadpilot.export.ops.clip import Clip
from quadpilot.export.ops.dense import Dense
from quadpilot.export.ops.step import Step, Value
from quadpilot.export.ops.unary import Unary

if TYPE_CHECKING:
    from quadpilot.export.codegen.context import Context
    from quadpilot.export.onnx_graph import Program


@dataclass(frozen=True)
class Stream(Step):
    first: Dense
    acts: tuple[Unary | Clip, ...]
    second: Dense
    op = "stream"

    def reference(self, value: Value) -> np.ndarray:
        """The unfused steps (the same bits)."""
        buffers = {}
        for step in (self.first, *self.acts, self.second):
            buffers[step.output] = step.reference(
                lambda o: buffers[o.tensor] if o.tensor in buffers else value(o))
        return buffers[self.output]

    def emit(self, ctx: Context) -> list[str]:
        first, second = self.first, self.second
        n_in, n_hidden, n_out = first.n_in, first.n_out, second.n_out
        w1, w2 = first.weights(ctx), second.weights(ctx)
        b1 = "NULL" if first.bias is None else first.bias_array(ctx) + " + j"
        x, y = ctx.buf(self.source), ctx.buf(self.output)
        for tensor in [first.output] + [a.output for a in self.acts]:
            ctx.buffers[tensor], ctx.sizes[tensor] = "hidden", "nb"
        acts = [line for act in self.acts for line in act.emit(ctx)]
        lines = [
            "{",
            "    float hidden[QP_STREAM_NEURONS];",
            "    size_t j;",
            f"    for (j = 0; j < {n_hidden}; j += QP_STREAM_NEURONS) {{",
            f"        const size_t nb = {n_hidden} - j < QP_STREAM_NEURONS ? {n_hidden} - j : "
            "QP_STREAM_NEURONS;",
            f"        qp_dense({x}, {n_in}, {w1} + j, {n_hidden}, {b1}, nb, hidden);",
            *["        " + line for line in acts],
            "        if (j == 0) {",
            f"            qp_dense(hidden, nb, {w2}, {n_out}, NULL, {n_out}, {y});",
            "        } else {",
            f"            qp_dense_acc(hidden, nb, {w2} + j * {n_out}, {n_out}, {n_out}, {y});",
            "        }",
            "    }",
        ]
        if second.bias is not None:
            lines.append(f"    qp_binary(QP_ADD, {y}, 1, {second.bias_array(ctx)}, 1, {y}, "
                         f"{n_out});")
        return lines + ["}"]


def _consumers(program: Program) -> dict[str, int]:
    count: dict[str, int] = {}
    for step in program.steps:
        for operand in step.inputs:
            if operand.tensor is not None:
                count[operand.tensor] = count.get(operand.tensor, 0) + 1
    return count


def fuse_streams(program: Program) -> Program:
    """The program with each Dense -> activations -> Dense chain replaced by a Stream."""
    uses = _consumers(program)
    steps, i = [], 0
    src = program.steps
    while i < len(src):
        j = i + 1
        if isinstance(src[i], Dense):
            while j < len(src) and isinstance(src[j], (Unary, Clip)):
                j += 1
        chain = src[i:j + 1]
        linked = all(nxt.inputs[0].tensor == cur.output and uses.get(cur.output) == 1
                     and cur.output != program.output for cur, nxt in zip(chain, chain[1:]))
        if (isinstance(src[i], Dense) and j < len(src) and isinstance(src[j], Dense)
                and linked):
            steps.append(Stream(f"{src[i].node} .. {src[j].node}", src[i].inputs,
                                src[j].output, src[i], tuple(src[i + 1:j]), src[j]))
            i = j + 1
        else:
            steps.append(src[i])
            i += 1
    return replace(program, steps=steps)


def stream_width(program: Program) -> int:
    """The widest streamed hidden layer (0: none): QP_STREAM_NEURONS on vector targets."""
    return max((s.first.n_out for s in program.steps if isinstance(s, Stream)), default=0)
