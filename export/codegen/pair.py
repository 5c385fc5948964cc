"""Sibling dense layers (two heads reading the same tensor) computed as one layer.

The weights are concatenated along the outputs, so one kernel call keeps both heads'
accumulator chains in flight together (each head alone is bound by the add latency). Each
output neuron still performs exactly its own sum in its own order; only the schedule changes.
"""

from __future__ import annotations

from dataclasses import replace

from quadpilot.export.onnx_graph import Program, Step

MAX_PAIR_OUTPUTS = 16
"""Widest pair (floats of a local buffer); wider heads are fast enough on their own."""


def step_outputs(step: Step) -> list[str]:
    return [step.output] + ([step.params["second"].output] if step.kind == "dense_pair" else [])


def _pairable(a: Step, b: Step) -> bool:
    return (a.kind == b.kind == "dense" and a.inputs[0].tensor == b.inputs[0].tensor
            and a.params["w_t"].shape[0] == b.params["w_t"].shape[0]
            and (a.params["bias"] is None) == (b.params["bias"] is None)
            and a.params["w_t"].shape[1] + b.params["w_t"].shape[1] <= MAX_PAIR_OUTPUTS)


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
        out.append(Step("dense_pair", "dense", f"{step.node} + {steps[partner].node}", step.inputs,
                        step.output, {"first": step, "second": steps[partner]}))
    return replace(program, steps=out)
