"""Streamed hidden layers: Dense -> elementwise activations -> Dense, a block of hidden
neurons at a time, so the hidden layer is never stored whole (stack on microcontrollers).

For each block: the first layer's neurons of the block (a column block of its weights), the
activations on them, then the second layer's sums continued over those inputs
(qp_dense_acc). Every neuron of both layers performs the same operations in the same order
as the unfused steps, so the result is bit-identical; only the schedule changes.
"""

from __future__ import annotations

from dataclasses import replace

from quadpilot.export.onnx_graph import Program, Step

CHAIN_KINDS = ("unary", "clip")


def _consumers(program: Program) -> dict[str, int]:
    count: dict[str, int] = {}
    for step in program.steps:
        for operand in step.inputs:
            if operand.tensor is not None:
                count[operand.tensor] = count.get(operand.tensor, 0) + 1
    return count


def fuse_streams(program: Program) -> Program:
    """The program with each Dense -> activations -> Dense chain replaced by a "stream" step."""
    uses = _consumers(program)
    steps, i = [], 0
    src = program.steps
    while i < len(src):
        j = i + 1
        if src[i].kind == "dense":
            while j < len(src) and src[j].kind in CHAIN_KINDS:
                j += 1
        chain = src[i:j + 1]
        linked = all(nxt.inputs[0].tensor == cur.output and uses.get(cur.output) == 1
                     and cur.output != program.output for cur, nxt in zip(chain, chain[1:]))
        if src[i].kind == "dense" and j < len(src) and src[j].kind == "dense" and linked:
            steps.append(Step("stream", "stream", f"{src[i].node} .. {src[j].node}",
                              src[i].inputs, src[j].output,
                              {"first": src[i], "acts": list(src[i + 1:j]), "second": src[j]}))
            i = j + 1
        else:
            steps.append(src[i])
            i += 1
    return replace(program, steps=steps)
