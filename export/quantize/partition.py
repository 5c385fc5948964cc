"""Split a lowered float program into the three parts of a quantised policy.

- head: the float program's steps that normalise the observation (a chain of Sub/Div/Mul/Add
  with a constant, and Clip) ending in the tensor that is quantised (boundary.py turns it
  into the integer input quantiser);
- core: every dense layer and activation (tanh, sigmoid, softplus, relu, clip) computed from
  the head's output through core steps only: integers, in the original order;
- tail: the rest (for the Beta actor: softplus + 1 of both heads, the mean, x 100), reading
  core tensors (boundary.py turns it into the integer output map).
A dense step that cannot be in the core (it reads a tail tensor) is refused: it would need
float weights on a target without an FPU.
"""

from __future__ import annotations

from dataclasses import dataclass

from quadpilot.export.onnx_graph import Program
from quadpilot.export.ops.binary import Binary
from quadpilot.export.ops.clip import Clip
from quadpilot.export.ops.dense import Dense
from quadpilot.export.ops.step import Step
from quadpilot.export.ops.unary import Unary

HEAD_KINDS = (Binary, Clip)
LUT_OPS = ("tanh", "sigmoid", "softplus", "relu", "clip")


class QuantizeError(ValueError):
    """The graph (or its calibration) cannot be turned into an integer policy."""


@dataclass(frozen=True)
class Parts:
    head: list[Step]
    head_output: str          # the tensor quantised at the input boundary
    core: list[Step]
    outputs: list[str]        # core tensors the tail reads (or the graph output), in order
    tail: list[Step]


def _tensors(step: Step) -> list[str]:
    return [o.tensor for o in step.inputs if o.tensor is not None]


def _uses(program: Program) -> dict[str, int]:
    count: dict[str, int] = {}
    for step in program.steps:
        for t in _tensors(step):
            count[t] = count.get(t, 0) + 1
    return count


def _is_core(step: Step) -> bool:
    return isinstance(step, Dense) or (isinstance(step, (Unary, Clip)) and step.op in LUT_OPS)


def partition(program: Program) -> Parts:
    uses = _uses(program)
    steps = program.steps
    i, cur = 0, program.input
    while (i < len(steps) and isinstance(steps[i], HEAD_KINDS) and _tensors(steps[i]) == [cur]
           and uses.get(cur) == 1):
        cur = steps[i].output
        i += 1
    core, tail, inside = [], [], {cur}
    for step in steps[i:]:
        if _is_core(step) and all(t in inside for t in _tensors(step)):
            core.append(step)
            inside.add(step.output)
        elif isinstance(step, Dense):
            raise QuantizeError(f"node {step.node!r}: a dense layer after a float-only step "
                                f"({step.inputs[0].tensor!r}) cannot be quantised")
        else:
            tail.append(step)
    if not any(isinstance(s, Dense) for s in core):
        raise QuantizeError("the graph has no dense layer on the normalised observation")
    if any(cur in _tensors(s) for s in tail) or program.input in sum(map(_tensors, tail), []):
        raise QuantizeError("a float step after the network reads the observation itself")
    outputs = []
    for step in tail:
        for t in _tensors(step):
            if t in inside and t != cur and t not in outputs:
                outputs.append(t)
    if program.output in inside:
        outputs.append(program.output)
    return Parts(steps[:i], cur, core, outputs, tail)
