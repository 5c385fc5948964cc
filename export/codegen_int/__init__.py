"""Quantised program -> policy.h / policy.c: the integer core and its two float boundaries.

quadpilot_policy_q() is the core alone (integers only: qp_qdense_*, qp_qlut_*);
quadpilot_policy() and quadpilot_policy_arena() keep the float API of a float policy.h: the
input check, the float head (the observation normalisation, emitted by the float generator's
emitters), qp_quantize_*, the core, qp_dequantize_* and the float tail (the Beta mean and PWM
mapping), then the output check and the contract's failsafe (the float generator's entry).
Buffers are planned by the float generator's allocator: one integer arena for the core (on
the stack), one float arena of QP_ARENA_FLOATS for the boundaries (on the stack, or the
caller's with quadpilot_policy_arena()).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from quadpilot.export.codegen import EMITTERS, Names, entry_function, policy_header
from quadpilot.export.codegen.buffers import allocate
from quadpilot.export.codegen.c_format import c_comment, hex_float
from quadpilot.export.codegen.context import Context
from quadpilot.export.codegen_int.c_int import int_array
from quadpilot.export.onnx_graph import Operand, Step
from quadpilot.export.quantize.qprogram import QProgram

GENERATOR_VERSION = "quadpilot-c-gen-int/2"
NO_OUTPUT = "#none"           # a program output no step writes: every tensor gets a buffer
QUANTIZED_INPUT = "#q_in"
PUBLIC_DECL = "int quadpilot_policy(const float obs[QP_OBS_DIM], float act[QP_ACT_DIM]);"
"""The float header's first entry declaration: the integer section goes in just before it."""


class _Arrays:
    """Integer constant arrays of policy.c (identical arrays are shared)."""

    def __init__(self):
        self.lines: list[str] = []
        self._names: dict[tuple[str, bytes], str] = {}

    def add(self, ctype: str, values: np.ndarray, comment: str) -> str:
        key = (ctype, np.ascontiguousarray(values).tobytes())
        if key not in self._names:
            self._names[key] = name = f"qp_q{len(self._names)}"
            self.lines += int_array(name, ctype, values, c_comment(comment)) + [""]
        return self._names[key]


def _suffix(qprog: QProgram) -> str:
    return "s8" if qprog.mode == "int8" else "s16"


def _core_buffers(qprog: QProgram) -> tuple[dict[str, str], int]:
    core = replace(qprog.program, input=qprog.parts.head_output, output=NO_OUTPUT,
                   steps=qprog.core)
    where, size = allocate(core)
    where[qprog.parts.head_output] = "in"
    for t, at in qprog.out_offsets().items():
        where[t] = f"out + {at}"
    return where, size


def _core_body(qprog: QProgram, arrays: _Arrays) -> tuple[list[str], int]:
    where, arena = _core_buffers(qprog)
    act, sfx, lines = ("int8_t" if qprog.mode == "int8" else "int16_t"), _suffix(qprog), []
    for step in qprog.core:
        x, y, p = where[step.inputs[0].tensor], where[step.output], step.params
        lines.append(f"    /* {c_comment(step.node)}: {step.op} -> {c_comment(step.output)} */")
        if step.kind == "dense":
            n_out, n_in = p["w_q"].shape
            w = arrays.add("int8_t", p["w_q"], f"{step.node}: weights [{n_out}][{n_in}], "
                           f"|partial sums| <= {int(p['bound'].max())}")
            b = arrays.add("int32_t", p["bias_q"], f"{step.node}: bias [{n_out}]")
            m = arrays.add("int32_t", p["mult"], f"{step.node}: Q31 multipliers")
            lines.append(f"    qp_qdense_{sfx}({x}, {n_in}, {w}, {b}, {m}, {p['shift']}, {n_out}, "
                         f"{y});")
        else:
            t = arrays.add(act, p["table"], f"{step.node}: {step.op} table "
                           f"[{len(p['table'])}]")
            lines.append(f"    qp_qlut_{sfx}({x}, {y}, {qprog.program.size(step.output)}, {t});")
    return lines, arena


def _boundary_program(qprog: QProgram):
    """Head, the quantiser, the dequantisers and the tail as one program for the allocator."""
    parts = qprog.parts
    quant = Step("quantize", "quantize", "input boundary",
                 (Operand(tensor=qprog.quant_source),), QUANTIZED_INPUT)
    dequant = [Step("dequantize", "dequantize", "output boundary", (), t) for t in parts.outputs]
    shapes = dict(qprog.program.shapes, **{QUANTIZED_INPUT: (0,)})
    return replace(qprog.program, shapes=shapes,
                   steps=qprog.head + [quant] + dequant + parts.tail)


def _boundary_body(qprog: QProgram, ctx: Context) -> list[str]:
    sfx, body = _suffix(qprog), []
    offsets = qprog.out_offsets()
    for step in ctx.program.steps:
        body.append(f"    /* {c_comment(step.node)}: {step.op} -> {c_comment(step.output)} */")
        if step.kind == "quantize":
            inv = ctx.constant(qprog.in_inv_scale, "input boundary: quantiser multipliers")
            n = qprog.program.size(step.inputs[0].tensor)
            body += [f"    qp_quantize_{sfx}({ctx.buf(step.inputs[0].tensor)}, {inv}, q_in, {n});",
                     "    (void)quadpilot_policy_q(q_in, q_out);"]
        elif step.kind == "dequantize":
            t = step.output
            body.append(f"    qp_dequantize_{sfx}(q_out + {offsets[t]}, "
                        f"{hex_float(qprog.out_scale[t])}, {ctx.buf(t)}, {qprog.program.size(t)});")
        else:
            body += ["    " + line for line in EMITTERS[step.kind](step, ctx)]
    return body


def _stamp(qprog: QProgram, source_name: str, version: str) -> list[str]:
    p = qprog.program
    return [
        f" * GENERATED by `quadpilot export c --quantize {qprog.mode}` ({GENERATOR_VERSION}, "
        f"quadpilot {version}).",
        " * Do not edit: regenerate from the ONNX file instead.",
        f" * Source: {c_comment(source_name)} sha256 {p.source_sha256}",
        f" * Contract: {c_comment(p.contract.source)}, hash {p.contract.hash}.",
    ]


def policy_header_q(qprog: QProgram, source_name: str, version: str, f_arena: int) -> str:
    act = "int8_t" if qprog.mode == "int8" else "int16_t"
    outs = [f" *   out[{at} .. {at + qprog.program.size(t) - 1}]: {c_comment(t)}, scale "
            f"{hex_float(qprog.out_scale[t])}" for t, at in qprog.out_offsets().items()]
    inv = [hex_float(v) for v in qprog.in_inv_scale]
    inv_lines = [" *     " + ", ".join(inv[i:i + 5]) + ("," if i + 5 < len(inv) else "}")
                 for i in range(0, len(inv), 5)]
    head = ", ".join(step.op for step in qprog.head) or "none"
    section = [
        f"/* Quantised policy ({qprog.mode}: int8 weights, {act} activations, int32 sums).",
        f" * quadpilot_policy() computes x = {c_comment(qprog.quant_source)} in float (steps "
        f"{c_comment(head)}), then",
        " * in[k] = round_half_away(clamp(x[k] * inv_scale[k], -QP_Q_MAX, QP_Q_MAX)), runs",
        " * quadpilot_policy_q() (integers only) and maps its out[] to act[] in float. The",
        " * arena (QP_ARENA_FLOATS) holds those float boundaries; the integer activations are",
        " * always on the stack. Callers with fixed-point sensors can call quadpilot_policy_q()",
        " * directly:",
        " *   inv_scale[] = {",
        *inv_lines,
        " * and the value of out[i] is out[i] * scale of its tensor:",
        *outs,
        " * It always returns QP_STATUS_OK. */",
        "#include <stdint.h>",
        "#define QP_QUANTIZED 1",
        f"#define QP_Q_MAX {qprog.qmax}",
        f"#define QP_Q_IN_DIM {qprog.program.size(qprog.parts.head_output)}",
        f"#define QP_Q_OUT_DIM {qprog.out_dim}",
        f"typedef {act} qp_q_t;",
        "int quadpilot_policy_q(const qp_q_t in[QP_Q_IN_DIM], qp_q_t out[QP_Q_OUT_DIM]);",
        "",
    ]
    text = policy_header(qprog.program, source_name, version, Names(), f_arena)
    if PUBLIC_DECL not in text:
        raise AssertionError("the float header no longer declares quadpilot_policy")
    return text.replace(PUBLIC_DECL, "\n".join(section + [PUBLIC_DECL]))


def policy_source_q(qprog: QProgram, source_name: str, version: str) -> tuple[str, int]:
    """(policy.c, its float arena size: QP_ARENA_FLOATS of the header)."""
    arrays = _Arrays()
    core, q_arena = _core_body(qprog, arrays)
    boundary = _boundary_program(qprog)
    where, f_arena = allocate(boundary)
    ctx = Context(boundary, where)
    body = _boundary_body(qprog, ctx)
    names, program = Names(), qprog.program
    obs, act = "const float obs[QP_OBS_DIM]", "float act[QP_ACT_DIM]"
    q_bufs = "    qp_q_t q_in[QP_Q_IN_DIM], q_out[QP_Q_OUT_DIM];"
    stack = (["    float arena[QP_ARENA_FLOATS];"] if f_arena else []) + [q_bufs]
    caller = [q_bufs] + ([] if f_arena else ["    (void)arena;"])
    lines = [
        "/* policy.c - the deployed quadpilot policy, quantised: integer core, float boundaries.",
        " *",
        *_stamp(qprog, source_name, version),
        f" * ONNX opset {program.opset}; {len(qprog.core)} integer steps. Build with",
        " * -ffp-contract=off (the boundaries are float; see c_runtime/README.md).",
        " * Both float entries hold the same body, as in a float policy.c.",
        " */",
        "#include <float.h>",
        "#include <stddef.h>",
        "#include <stdint.h>",
        "",
        "#include \"policy.h\"",
        "#include \"qp_kernels.h\"",
        "#include \"qp_qkernels.h\"",
        "",
        f"#define QP_Q_ARENA {q_arena} /* integer activations, on the stack */",
        "",
        *arrays.lines,
        *ctx.arrays,
        "int quadpilot_policy_q(const qp_q_t in[QP_Q_IN_DIM], qp_q_t out[QP_Q_OUT_DIM])",
        "{",
        *(["    qp_q_t arena[QP_Q_ARENA];"] if q_arena else []),
        *core,
        "    return QP_STATUS_OK;",
        "}",
        "",
        *entry_function(program, names, f"int quadpilot_policy({obs}, {act})", stack, body),
        *entry_function(program, names, f"int quadpilot_policy_arena({obs}, {act}, "
                        "float arena[QP_ARENA_FLOATS])", caller, body),
    ]
    return "\n".join(lines), f_arena


def generate(qprog: QProgram, source_name: str, version: str) -> dict[str, str]:
    """{file name: text} of the generated quantised policy."""
    source, f_arena = policy_source_q(qprog, source_name, version)
    return {"policy.h": policy_header_q(qprog, source_name, version, f_arena),
            "policy.c": source}
