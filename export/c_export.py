"""ONNX -> C: read the ONNX file (never the checkpoint), lower it, write the policy's .h/.c.

Everything is generated in memory first; the files are then written atomically, so an
unsupported op, a bad file or a contract that does not fit leaves the output folder untouched.
With `with_runtime`, the c_runtime sources the policy calls are written beside it, so the
folder compiles on its own (see c_runtime/README.md for the command line).
"""

from __future__ import annotations

from pathlib import Path

from quadpilot.base.artifacts import atomic_write_bytes, package_version
from quadpilot.export.codegen import DEFAULT_PREFIX, Names, generate
from quadpilot.export.onnx_graph import load_program
from quadpilot.export.policy_contract import load_contract
from quadpilot.base.resources import c_runtime_dir


def runtime_files() -> dict[str, bytes]:
    """The c_runtime's headers and sources by file name, for a folder that builds alone."""
    root = c_runtime_dir()
    paths = [*sorted((root / "include").glob("*.h")), *sorted((root / "src").glob("*.[ch]"))]
    return {p.name: p.read_bytes() for p in paths}


def export_c(onnx_path, out_dir, contract_path=None, prefix: str = DEFAULT_PREFIX, *,
             with_runtime: bool = False) -> list[Path]:
    onnx_path, out_dir = Path(onnx_path), Path(out_dir)
    names = Names(prefix)
    contract = load_contract(contract_path) if contract_path is not None else None
    program = load_program(onnx_path, contract)
    files = {name: text.encode() for name, text in
             generate(program, onnx_path.name, package_version(), names).items()}
    if with_runtime:
        files |= runtime_files()
    if not out_dir.is_dir():
        raise FileNotFoundError(f"output folder {str(out_dir)!r} does not exist")
    written = []
    for name, data in files.items():
        atomic_write_bytes(out_dir / name, data)
        written.append(out_dir / name)
    return written
