"""The C generator: a float or a quantised program -> {policy.h, policy.c}, by its back end."""

from __future__ import annotations

from typing import Protocol

from quadpilot.export.codegen.floating import FloatBackend
from quadpilot.export.codegen.frame import policy_header, stamp
from quadpilot.export.codegen.integer import IntegerBackend
from quadpilot.export.codegen.names import Names
from quadpilot.export.onnx_graph import Program
from quadpilot.export.quantize.qprogram import QProgram


class Backend(Protocol):
    program: Program          # the float program: contract, metadata, source digest
    arena: int                # floats of activation memory (0: none)
    generator: str            # generator version in the stamp
    command: str              # the command in the stamp

    def header_section(self, names: Names) -> list[str]:
        """Declarations of the back end's own, before the entries in policy.h."""

    def source(self, names: Names, stamp_lines: list[str]) -> list[str]:
        """The lines of policy.c."""


def generate(target: Program | QProgram, source_name: str, version: str,
             names: Names = Names()) -> dict[str, str]:
    """{file name: text} of the generated policy: float for a Program, integer for a
    QProgram. The program is scheduled and its memory planned once, in the back end."""
    backend: Backend = (IntegerBackend(target) if isinstance(target, QProgram)
                        else FloatBackend(target))
    lines = stamp(backend.program, source_name, version, backend.command, backend.generator)
    header = policy_header(backend.program, names, lines, backend.arena,
                           backend.header_section(names))
    return {f"{names.stem}.h": header, f"{names.stem}.c": "\n".join(backend.source(names, lines))}
