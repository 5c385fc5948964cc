"""Quantised program -> policy.h / policy.c: the integer core and its two integer boundaries.

quadpilot_policy_q() is the core alone (integers only: qp_qdense_*, qp_qlut_*);
quadpilot_policy() and quadpilot_policy_arena() keep the float API of a float policy.h: the
input check, qp_quantize_* (the observation normalisation and the quantiser, on the float's
bits), the core, qp_qaffine_* or qp_qratio_* (the tail, such as the Beta mean and PWM
mapping, written as float bits), then the output check and the contract's failsafe (the
float generator's entry). No float arithmetic anywhere, so a target without an FPU links no
soft-float library. The core's integer arena, planned by the float generator's allocator,
is on the stack; the boundaries need no float arena (QP_ARENA_FLOATS is 1 and unused).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from quadpilot.export.codegen import Names, entry_function, policy_header
from quadpilot.export.codegen.buffers import allocate
from quadpilot.base.c_text import c_comment
from quadpilot.export.codegen.c_format import hex_float
from quadpilot.export.codegen_int.c_int import int_array
from quadpilot.export.quantize.boundary import AffineOut
from quadpilot.export.quantize.qprogram import QProgram

GENERATOR_VERSION = "quadpilot-c-gen-int/3"
NO_OUTPUT = "#none"           # a program output no step writes: every tensor gets a buffer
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


def _qin_array(qprog: QProgram) -> list[str]:
    p = qprog.qin
    rows = [f"    {{{o}, {m}u}}," for o, m in zip(p.offset, p.mult)]
    return ["/* input boundary: {offset, mult} per channel of qp_quantize */",
            f"static const qp_qin qp_qin0[{len(rows)}] = {{", *rows, "};",
            *int_array("qp_qin_frac", "int8_t", p.frac, "input boundary: frac per channel"), ""]


def _qout_array(qprog: QProgram) -> list[str]:
    p = qprog.qout
    if isinstance(p, AffineOut):
        return ["/* output boundary: {mult, offset, exp} of qp_qaffine */",
                f"static const qp_qaffine qp_qout0 = {{{p.mult}, {p.offset}, {p.exp}}};", ""]
    return ["/* output boundary: {mult_a, offset_a, mult_b, offset_b, gain, exp} of qp_qratio */",
            f"static const qp_qratio qp_qout0 = {{{p.mult_a}, {p.offset_a}, {p.mult_b}, "
            f"{p.offset_b}, {p.gain}u, {p.exp}}};", ""]


def _boundary_body(qprog: QProgram) -> list[str]:
    sfx, offsets, p = _suffix(qprog), qprog.out_offsets(), qprog.qout
    n_out = qprog.program.contract.act_dim
    body = ["    /* input boundary: observation bits -> integers */",
            f"    qp_quantize_{sfx}(obs, qp_qin0, qp_qin_frac, {qprog.qin.shift}, q_in, "
            "QP_Q_IN_DIM);",
            "    (void)quadpilot_policy_q(q_in, q_out);",
            "    /* output boundary: integers -> action bits */"]
    if isinstance(p, AffineOut):
        body.append(f"    qp_qaffine_{sfx}(q_out + {offsets[p.tensor]}, &qp_qout0, act, {n_out});")
    else:
        body.append(f"    qp_qratio_{sfx}(q_out + {offsets[p.tensor_a]}, q_out + "
                    f"{offsets[p.tensor_b]}, &qp_qout0, act, {n_out});")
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


def policy_header_q(qprog: QProgram, source_name: str, version: str) -> str:
    act = "int8_t" if qprog.mode == "int8" else "int16_t"
    outs = [f" *   out[{at} .. {at + qprog.program.size(t) - 1}]: {c_comment(t)}, scale "
            f"{hex_float(qprog.out_scale[t])}" for t, at in qprog.out_offsets().items()]
    inv = [hex_float(v) for v in (1.0 / qprog.scales[qprog.parts.head_output]).astype(np.float32)]
    inv_lines = [" *     " + ", ".join(inv[i:i + 5]) + ("," if i + 5 < len(inv) else "}")
                 for i in range(0, len(inv), 5)]
    head = ", ".join(step.op for step in qprog.parts.head) or "none"
    section = [
        f"/* Quantised policy ({qprog.mode}: int8 weights, {act} activations, int32 sums).",
        f" * quadpilot_policy() takes x = {c_comment(qprog.parts.head_output)} (steps "
        f"{c_comment(head)}) and",
        " * in[k] = round_half_away(clamp(x[k] * inv_scale[k], -QP_Q_MAX, QP_Q_MAX)) in fixed",
        " * point from the observation's bits (qp_quantize), runs quadpilot_policy_q() and maps",
        " * its out[] to act[] in fixed point, written as float bits: integers only, and the",
        " * arena (QP_ARENA_FLOATS) is unused. Callers with fixed-point sensors can call",
        " * quadpilot_policy_q() directly, with (to float precision):",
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
    text = policy_header(qprog.program, source_name, version, Names(), 0)   # no float arena
    if PUBLIC_DECL not in text:
        raise AssertionError("the float header no longer declares quadpilot_policy")
    return text.replace(PUBLIC_DECL, "\n".join(section + [PUBLIC_DECL]))


def policy_source_q(qprog: QProgram, source_name: str, version: str) -> str:
    arrays = _Arrays()
    core, q_arena = _core_body(qprog, arrays)
    body = _boundary_body(qprog)
    names, program = Names(), qprog.program
    obs, act = "const float obs[QP_OBS_DIM]", "float act[QP_ACT_DIM]"
    q_bufs = "    qp_q_t q_in[QP_Q_IN_DIM], q_out[QP_Q_OUT_DIM];"
    stack, caller = [q_bufs], [q_bufs, "    (void)arena;"]
    lines = [
        "/* policy.c - the deployed quadpilot policy, quantised: integers only, float API.",
        " *",
        *_stamp(qprog, source_name, version),
        f" * ONNX opset {program.opset}; {len(qprog.core)} integer steps; no float arithmetic"
        " (the",
        " * boundaries read and write IEEE-754 bits; see c_runtime/README.md).",
        " * Both float entries hold the same body, as in a float policy.c.",
        " */",
        "#include \"qp_numerics.h\"",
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
        *_qin_array(qprog),
        *_qout_array(qprog),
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
    return "\n".join(lines)


def generate(qprog: QProgram, source_name: str, version: str) -> dict[str, str]:
    """{file name: text} of the generated quantised policy."""
    return {"policy.h": policy_header_q(qprog, source_name, version),
            "policy.c": policy_source_q(qprog, source_name, version)}
