"""Emitter for paired sibling dense layers (see pair.py): one qp_dense over the concatenated
weights into a local buffer, then each head's slice copied to its own buffer."""

from __future__ import annotations

import numpy as np

from quadpilot.export.codegen.context import Context
from quadpilot.export.onnx_graph import Step


def emit(step: Step, ctx: Context) -> list[str]:
    a, b = step.params["first"], step.params["second"]
    n_in, n_a = a.params["w_t"].shape
    n_b = b.params["w_t"].shape[1]
    n = n_a + n_b
    w = ctx.constant(np.concatenate([a.params["w_t"], b.params["w_t"]], axis=1),
                     f"{a.node} + {b.node}: weights transposed [{n_in}][{n_a} + {n_b}]")
    bias = "NULL"
    if a.params["bias"] is not None:
        bias = ctx.constant(np.concatenate([a.params["bias"], b.params["bias"]]),
                            f"{a.node} + {b.node}: bias [{n_a} + {n_b}]")
    ya, yb = ctx.buf(a.output), ctx.buf(b.output)
    return [
        "{",
        f"    float pair[{n}];",
        "    size_t j;",
        f"    qp_dense({ctx.buf(step.inputs[0].tensor)}, {n_in}, {w}, {n}, {bias}, {n}, pair);",
        f"    for (j = 0; j < {n_a}; ++j) {{",
        f"        ({ya})[j] = pair[j];",
        "    }",
        f"    for (j = 0; j < {n_b}; ++j) {{",
        f"        ({yb})[j] = pair[{n_a} + j];",
        "    }",
        "}",
    ]
