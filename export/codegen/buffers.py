"""Activation memory: one float arena on the stack, offsets planned from lifetimes.

First, an elementwise step writes in place over an input of the same size that dies there
(the two tensors become one group). Then the groups are placed greedily by size, largest
first, each at the lowest offset that does not overlap a placed group alive at the same
time (the dense kernel's input and output are alive together, so they never overlap). The
graph output is written straight into the caller's act[] and the input read from obs[].
"""

from __future__ import annotations

from quadpilot.export.onnx_graph import Program


def _groups(program: Program) -> tuple[dict[str, int], dict[int, list[int]]]:
    """tensor -> group id; group id -> [first step, last step, size]."""
    last = {}
    for i, step in enumerate(program.steps):
        for operand in step.inputs:
            if operand.tensor is not None:
                last[operand.tensor] = i
    group: dict[str, int] = {}
    span: dict[int, list[int]] = {}
    for i, step in enumerate(program.steps):
        for out in step.outputs():
            if out == program.output:
                continue
            size = program.size(out)
            dying = [o.tensor for o in step.inputs if o.tensor in group and last[o.tensor] == i
                     and program.size(o.tensor) == size]
            if step.in_place and dying:
                group[out] = group[dying[0]]
            else:
                group[out] = len(span)
                span[group[out]] = [i, i, size]
            span[group[out]][1] = max(span[group[out]][1], last.get(out, i))
    return group, span


def allocate(program: Program) -> tuple[dict[str, str], int]:
    """{tensor: C expression of its buffer}, arena size in floats (0: no arena needed)."""
    group, span = _groups(program)
    offset: dict[int, int] = {}
    for g in sorted(span, key=lambda g: (-span[g][2], span[g][0])):
        first, last, size = span[g]
        busy = sorted((offset[h], offset[h] + span[h][2]) for h in offset
                      if span[h][0] <= last and first <= span[h][1])
        at = 0
        for start, end in busy:
            if start - at >= size:
                break
            at = max(at, end)
        offset[g] = at
    where = {program.input: "obs", program.output: "act"}
    where.update({t: f"arena + {offset[g]}" for t, g in group.items()})
    top = max((offset[g] + span[g][2] for g in span), default=0)
    return where, top
