"""The float back end: a lowered program as straight-line calls into the float kernels, each
step's C from its own `emit` (export/ops/).

The program is scheduled once (ops/stream.py, ops/pair.py) and its arena planned once
(buffers.py); the header's arena size and the body come from that one schedule."""

from __future__ import annotations

from quadpilot.export.codegen.buffers import allocate
from quadpilot.base.c_text import c_comment
from quadpilot.export.codegen.context import Context
from quadpilot.export.codegen.frame import entries, preamble
from quadpilot.export.codegen.names import Names
from quadpilot.export.onnx_graph import Program
from quadpilot.export.ops.pair import pair_dense
from quadpilot.export.ops.stream import fuse_streams, stream_width

GENERATOR_VERSION = "quadpilot-c-gen/2"
MCU_STREAM_NEURONS = 8
"""Hidden neurons per block on targets without float SIMD built for size (-Os: stack);
vector targets take whole layers (speed). Either way the results are the same bits."""
MCU_SPEED_STREAM_NEURONS = 64
"""The same, built for speed (no -Os), at most: the Cortex-M4F loads and stores each
16-neuron block's accumulators once per stream block (shipped policy -O2: 39,640 -> 36,262
estimated cycles, +224 B of stack; c_runtime/README.md)."""


class FloatBackend:
    generator = GENERATOR_VERSION
    command = "quadpilot export c"

    def __init__(self, program: Program):
        self.program = program
        self.scheduled = pair_dense(fuse_streams(program))
        self.buffers, self.arena = allocate(self.scheduled)

    def header_section(self, names: Names) -> list[str]:
        return []

    def _stream_macro(self) -> list[str]:
        width = stream_width(self.scheduled)
        if not width:
            return []
        return [
            "/* Hidden neurons per block where one dense layer streams into the next: whole "
            "layers",
            " * on vector targets (speed), small blocks elsewhere built for size (stack), up "
            "to",
            f" * {MCU_SPEED_STREAM_NEURONS} built for speed. Same results either way. */",
            "#ifndef QP_STREAM_NEURONS",
            "#if defined(__SSE2__) || defined(__ARM_NEON__) || defined(__aarch64__)",
            f"#define QP_STREAM_NEURONS {width}",
            "#elif defined(__OPTIMIZE_SIZE__)",
            f"#define QP_STREAM_NEURONS {MCU_STREAM_NEURONS}",
            "#else",
            f"#define QP_STREAM_NEURONS {min(width, MCU_SPEED_STREAM_NEURONS)}",
            "#endif",
            "#endif",
            "",
        ]

    def source(self, names: Names, stamp_lines: list[str]) -> list[str]:
        program = self.scheduled
        ctx = Context(program, dict(self.buffers))
        body = []
        for step in program.steps:
            body.append(f"    /* {c_comment(step.node)}: {step.op} -> {c_comment(step.output)} */")
            body += ["    " + line for line in step.emit(ctx)]
        notes = [
            f" * ONNX opset {program.opset}; {len(program.steps)} steps; weights as hexadecimal",
            " * float literals (exact). Build with -ffp-contract=off (see c_runtime/README.md).",
            " * Both entries hold the same body (not one calling the other): each is a leaf over",
            " * the kernels, and a firmware linking one (--gc-sections) pays nothing for the "
            "other.",
        ]
        return [
            *preamble(names, "a deployed policy as straight-line kernel calls.", stamp_lines,
                      notes),
            *self._stream_macro(),
            *ctx.arrays,
            *entries(program, names, body, [], float_arena=self.arena > 0),
        ]
