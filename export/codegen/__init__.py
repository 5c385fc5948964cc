"""ONNX program -> dependency-free C99 (policy.h, policy.c) calling the c_runtime kernels.

One generator, two back ends: floating.py (a float program: straight-line float kernel calls)
and integer.py (a quantised program: the integer core and its fixed-point boundaries). Both
share, through frame.py, the stamp, policy.h with the float API and the contract's macros,
the preamble of policy.c and the two public entries; `Names` (names.py) spells every public
symbol, macro and file name from one prefix (`--prefix NAME`), for either back end, so two
policies, float or integer, link into one firmware.
"""

from __future__ import annotations

from typing import Protocol

from quadpilot.export.codegen.floating import GENERATOR_VERSION, FloatBackend
from quadpilot.export.codegen.frame import policy_header, stamp
from quadpilot.export.codegen.integer import IntegerBackend
from quadpilot.export.codegen.names import DEFAULT_PREFIX, Names
from quadpilot.export.onnx_graph import Program
from quadpilot.export.quantize.qprogram import QProgram

__all__ = ["DEFAULT_PREFIX", "GENERATOR_VERSION", "Names", "generate"]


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
