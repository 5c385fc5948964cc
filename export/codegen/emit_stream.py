"""Emitter for streamed layers (see stream.py): one C block with a local hidden buffer of
QP_STREAM_NEURONS floats, looping over blocks of the first layer's neurons."""

from __future__ import annotations

from quadpilot.export.codegen import emit_clip, emit_unary
from quadpilot.export.codegen.context import Context
from quadpilot.export.onnx_graph import Step

ACT_EMITTERS = {"unary": emit_unary.emit, "clip": emit_clip.emit}


def emit(step: Step, ctx: Context) -> list[str]:
    first, second = step.params["first"], step.params["second"]
    n_in, n_hidden = first.params["w_t"].shape
    n_out = second.params["w_t"].shape[1]
    w1 = ctx.constant(first.params["w_t"], f"{first.node}: weights transposed [{n_in}][{n_hidden}]")
    w2 = ctx.constant(
        second.params["w_t"], f"{second.node}: weights transposed [{n_hidden}][{n_out}]"
    )
    b1 = first.params["bias"]
    b1 = "NULL" if b1 is None else ctx.constant(b1, f"{first.node}: bias [{n_hidden}]") + " + j"
    x, y = ctx.buf(step.inputs[0].tensor), ctx.buf(step.output)
    for tensor in [first.output] + [a.output for a in step.params["acts"]]:
        ctx.buffers[tensor], ctx.sizes[tensor] = "hidden", "nb"
    acts = [line for act in step.params["acts"] for line in ACT_EMITTERS[act.kind](act, ctx)]
    lines = [
        "{",
        "    float hidden[QP_STREAM_NEURONS];",
        "    size_t j;",
        f"    for (j = 0; j < {n_hidden}; j += QP_STREAM_NEURONS) {{",
        f"        const size_t nb = {n_hidden} - j < QP_STREAM_NEURONS ? {n_hidden} - j"
        " : QP_STREAM_NEURONS;",
        f"        qp_dense({x}, {n_in}, {w1} + j, {n_hidden}, {b1}, nb, hidden);",
        *["        " + line for line in acts],
        "        if (j == 0) {",
        f"            qp_dense(hidden, nb, {w2}, {n_out}, NULL, {n_out}, {y});",
        "        } else {",
        f"            qp_dense_acc(hidden, nb, {w2} + j * {n_out}, {n_out}, {n_out}, {y});",
        "        }",
        "    }",
    ]
    if second.params["bias"] is not None:
        b2 = ctx.constant(second.params["bias"], f"{second.node}: bias [{n_out}]")
        lines.append(f"    qp_binary(QP_ADD, {y}, 1, {b2}, 1, {y}, {n_out});")
    return lines + ["}"]
