"""The integer back end: a quantised program as the integer core and its two boundaries.

`<prefix>_policy_q()` is the core alone (integers only: qp_qdense_*, qp_qlut_*);
`<prefix>_policy()` and `<prefix>_policy_arena()` keep the float API of a float policy.h
(frame.py writes both for either back end): qp_quantize_* (the observation normalisation
and the quantiser, on the float's bits, which is also the input check), the core,
qp_qaffine_* or qp_qratio_* (the tail, such as the Beta mean and PWM mapping, written as
float bits), then the output check and the contract's failsafe. No float arithmetic
anywhere, so a target without an FPU links no soft-float library. The core's integer arena,
planned by the float back end's allocator, is on the stack; the boundaries need no float
arena (ARENA_FLOATS is 1, unused).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from quadpilot.export.codegen.buffers import allocate
from quadpilot.base.c_text import c_comment
from quadpilot.export.codegen.c_format import hex_float, int_array
from quadpilot.export.codegen.frame import entries, preamble
from quadpilot.export.codegen.names import Names
from quadpilot.export.codegen.qpack import word_array
from quadpilot.export.quantize.boundary import AffineOut
from quadpilot.export.ops.qdense import QDense
from quadpilot.export.ops.qlut import QLut
from quadpilot.export.quantize.qprogram import QProgram

# /6: packed Cortex-M layouts; /5: int16x8's first layer has int16 weights
GENERATOR_VERSION = "quadpilot-c-gen-int/7"
NO_OUTPUT = "#none"           # a program output no step writes: every tensor gets a buffer


def _suffix(mode: str) -> str:
    """The integer kernels' name suffix."""
    return "s8" if mode == "int8" else "s16"


def _act_type(mode: str) -> str:
    return "int8_t" if mode == "int8" else "int16_t"


def _in_suffix(qprog: QProgram) -> str:
    """The quantised observation's kernels: int16 wherever only dense layers read it."""
    return "s8" if qprog.in_dtype == np.int8 else "s16"


def _in_type(qprog: QProgram) -> str:
    return "int8_t" if qprog.in_dtype == np.int8 else "int16_t"


def _weights(qprog: QProgram) -> str:
    wide = qprog.core[0].w_q.dtype == np.int16
    return "int8 (the first layer's int16)" if wide else "int8"


class IntegerContext:
    """State shared by the integer steps' `emit` while one policy.c is written: buffers,
    integer constant arrays (identical arrays are shared), the kernels' type suffix and the
    quantised observation's (in_suffix, for the dense layers that read head_output)."""

    def __init__(self, qprog: QProgram, buffers: dict[str, str]):
        self.program = qprog.program
        self.buffers = buffers
        self.suffix = _suffix(qprog.mode)
        self.in_suffix = _in_suffix(qprog)
        self.head_output = qprog.parts.head_output
        self.act_type = _act_type(qprog.mode)
        self.lines: list[str] = []
        self._names: dict[tuple[str, bytes], str] = {}

    def buf(self, tensor: str) -> str:
        return self.buffers[tensor]

    def size(self, tensor: str) -> int:
        return self.program.size(tensor)

    def array(self, ctype: str, values: np.ndarray, comment: str,
              guard: str | None = None) -> str:
        """The name of a constant array (identical ones shared), compiled only where the
        preprocessor test guard holds (None: everywhere)."""
        key = (ctype, np.ascontiguousarray(values).tobytes(), guard)
        if key not in self._names:
            self._names[key] = name = f"qp_q{len(self._names)}"
            body = (word_array(name, values, c_comment(comment)) if ctype == "uint32_t"
                    else int_array(name, ctype, values, c_comment(comment)))
            self.lines += ([f"#if {guard}", *body, "#endif"] if guard else body) + [""]
        return self._names[key]


class IntegerBackend:
    generator = GENERATOR_VERSION
    arena = 0                 # no float arena

    def __init__(self, qprog: QProgram):
        self.qprog = qprog
        self.program = qprog.program
        self.command = f"quadpilot export c --quantize {qprog.mode}"

    def header_section(self, names: Names) -> list[str]:
        qprog, n = self.qprog, names
        outs = [f" *   out[{at} .. {at + qprog.program.size(t) - 1}]: {c_comment(t)}, scale "
                f"{hex_float(qprog.out_scale[t])}" for t, at in qprog.out_offsets().items()]
        inv = [hex_float(v) for v in (1.0 / qprog.scales[qprog.parts.head_output]).astype(
            np.float32)]
        inv_lines = [" *     " + ", ".join(inv[i:i + 5]) + ("," if i + 5 < len(inv) else "}")
                     for i in range(0, len(inv), 5)]
        head = ", ".join(step.op for step in qprog.parts.head) or "none"
        q_t, act = n.symbol("q_t"), _act_type(qprog.mode)
        q_in_t = n.symbol("q_in_t")
        return [
            f"/* Quantised policy ({qprog.mode}: {_weights(qprog)} weights, {act} activations, "
            "int32 sums,",
            f" * an {_in_type(qprog)} observation).",
            f" * {n.entry}() takes x = {c_comment(qprog.parts.head_output)} (steps "
            f"{c_comment(head)}) and",
            f" * in[k] = round_half_away(clamp(x[k] * inv_scale[k], -{n.m('Q_IN_MAX')}, "
            f"{n.m('Q_IN_MAX')})) in fixed",
            f" * point from the observation's bits (qp_quantize), runs {n.entry}_q() and maps",
            " * its out[] to act[] in fixed point, written as float bits: integers only; the",
            f" * arena ({n.m('ARENA_FLOATS')}) is unused. Callers with fixed-point sensors can "
            "call",
            f" * {n.entry}_q() directly, with (to float precision):",
            " *   inv_scale[] = {",
            *inv_lines,
            " * and the value of out[i] is out[i] * scale of its tensor:",
            *outs,
            f" * It always returns {n.m('STATUS_OK')}. */",
            "#include <stdint.h>",
            f"#define {n.m('QUANTIZED')} 1",
            f"#define {n.m('Q_MAX')} {qprog.qmax}",
            f"#define {n.m('Q_IN_MAX')} {qprog.in_qmax}",
            f"#define {n.m('Q_IN_DIM')} {qprog.program.size(qprog.parts.head_output)}",
            f"#define {n.m('Q_OUT_DIM')} {qprog.out_dim}",
            f"typedef {act} {q_t};",
            f"typedef {_in_type(qprog)} {q_in_t};",
            f"int {n.entry}_q(const {q_in_t} in[{n.m('Q_IN_DIM')}], "
            f"{q_t} out[{n.m('Q_OUT_DIM')}]);",
            "",
        ]

    def _core_buffers(self) -> tuple[dict[str, str], int]:
        qprog = self.qprog
        core = replace(qprog.program, input=qprog.parts.head_output, output=NO_OUTPUT,
                       steps=qprog.core)
        where, size = allocate(core)
        where[qprog.parts.head_output] = "in"
        for t, at in qprog.out_offsets().items():
            where[t] = f"out + {at}"
        return where, size

    def _fusable(self, step, after) -> bool:
        """A dense layer whose int8 output only an int8 table reads: the packed kernels apply
        the table on the way (they clamp to -128, so its entries 0 and 1 must be equal)."""
        core, qprog = self.qprog.core, self.qprog
        return (qprog.mode == "int8" and isinstance(step, QDense) and isinstance(after, QLut)
                and after.source == step.output and step.output not in qprog.parts.outputs
                and int(after.table[0]) == int(after.table[1])
                and sum(o.tensor == step.output for s in core for o in s.inputs) == 1)

    def _core_body(self, ctx: IntegerContext) -> list[str]:
        lines, steps, i = [], self.qprog.core, 0
        while i < len(steps):
            step = steps[i]
            after = steps[i + 1] if i + 1 < len(steps) else None
            lines.append(f"    /* {c_comment(step.node)}: {step.op} -> "
                         f"{c_comment(step.output)} */")
            if after is not None and self._fusable(step, after):
                lines.append(f"    /* {c_comment(after.node)}: {after.op} -> "
                             f"{c_comment(after.output)} (with the layer where packed) */")
                lines += ["    " + line for line in step.emit(ctx, after)]
                i += 2
                continue
            lines += ["    " + line for line in step.emit(ctx)]
            i += 1
        return lines

    def _qin_array(self) -> list[str]:
        p = self.qprog.qin
        rows = [f"    {{{o}, {m}u}}," for o, m in zip(p.offset, p.mult)]
        return ["/* input boundary: {offset, mult} per channel of qp_quantize */",
                f"static const qp_qin qp_qin0[{len(rows)}] = {{", *rows, "};",
                *int_array("qp_qin_frac", "int8_t", p.frac, "input boundary: frac per channel"),
                ""]

    def _qout_array(self) -> list[str]:
        p = self.qprog.qout
        if isinstance(p, AffineOut):
            return ["/* output boundary: {mult, offset, exp} of qp_qaffine */",
                    f"static const qp_qaffine qp_qout0 = {{{p.mult}, {p.offset}, {p.exp}}};", ""]
        return ["/* output boundary: {mult_a, offset_a, mult_b, offset_b, gain, exp} of "
                "qp_qratio */",
                f"static const qp_qratio qp_qout0 = {{{p.mult_a}, {p.offset_a}, {p.mult_b}, "
                f"{p.offset_b}, {p.gain}u, {p.exp}}};", ""]

    def _input_check(self, names: Names) -> str:
        """The input boundary (observation bits -> integers), true when obs is finite."""
        qprog = self.qprog
        return (f"qp_quantize_{_in_suffix(qprog)}(obs, qp_qin0, qp_qin_frac, "
                f"{qprog.qin.shift}, q_in, {names.m('Q_IN_DIM')})")

    def _boundary_body(self, names: Names) -> list[str]:
        qprog = self.qprog
        sfx = _suffix(qprog.mode)
        offsets, p = qprog.out_offsets(), qprog.qout
        n_out = qprog.program.contract.act_dim
        body = [f"    (void){names.entry}_q(q_in, q_out);",
                "    /* output boundary: integers -> action bits */"]
        if isinstance(p, AffineOut):
            body.append(f"    qp_qaffine_{sfx}(q_out + {offsets[p.tensor]}, &qp_qout0, act, "
                        f"{n_out});")
        else:
            body.append(f"    qp_qratio_{sfx}(q_out + {offsets[p.tensor_a]}, q_out + "
                        f"{offsets[p.tensor_b]}, &qp_qout0, act, {n_out});")
        return body

    def source(self, names: Names, stamp_lines: list[str]) -> list[str]:
        qprog, n = self.qprog, names
        buffers, q_arena = self._core_buffers()
        ctx = IntegerContext(qprog, buffers)
        core = self._core_body(ctx)
        q_t, q_in_t = n.symbol("q_t"), n.symbol("q_in_t")
        notes = [
            f" * ONNX opset {qprog.program.opset}; {len(qprog.core)} integer steps; no float "
            "arithmetic (the",
            " * boundaries read and write IEEE-754 bits; see c_runtime/README.md).",
            " * Both float entries hold the same body, as in a float policy.c.",
        ]
        q_bufs = [f"    {q_in_t} q_in[{n.m('Q_IN_DIM')}];",
                  f"    {q_t} q_out[{n.m('Q_OUT_DIM')}];"]
        return [
            *preamble(n, "the deployed quadpilot policy, quantised: integers only, float API.",
                      stamp_lines, notes, ("stdint.h",), ("qp_qkernels.h",)),
            f"#define {n.m('Q_ARENA')} {q_arena} /* integer activations, on the stack */",
            "",
            *ctx.lines,
            *self._qin_array(),
            *self._qout_array(),
            f"int {n.entry}_q(const {q_in_t} in[{n.m('Q_IN_DIM')}], "
            f"{q_t} out[{n.m('Q_OUT_DIM')}])",
            "{",
            *([f"    {q_t} arena[{n.m('Q_ARENA')}];"] if q_arena else []),
            *core,
            f"    return {n.m('STATUS_OK')};",
            "}",
            "",
            *entries(qprog.program, n, self._boundary_body(n), q_bufs, float_arena=False,
                     input_check=self._input_check(n)),
        ]
