"""ONNX -> C: read the ONNX file (never the checkpoint), lower it, write the policy's .h/.c.

Everything is generated in memory first; the two files are then written atomically, so an
unsupported op, a bad file or a contract that does not fit leaves the output folder untouched.
"""

from __future__ import annotations

from pathlib import Path

from quadpilot.artifacts import atomic_write_bytes
from quadpilot.export.codegen import DEFAULT_PREFIX, Names, generate
from quadpilot.export.onnx_export import project_version
from quadpilot.export.onnx_graph import load_program
from quadpilot.export.policy_contract import load_contract


def export_c(onnx_path, out_dir, contract_path=None, prefix: str = DEFAULT_PREFIX) -> list[Path]:
    onnx_path, out_dir = Path(onnx_path), Path(out_dir)
    names = Names(prefix)
    contract = load_contract(contract_path) if contract_path is not None else None
    program = load_program(onnx_path, contract)
    files = generate(program, onnx_path.name, project_version(), names)
    if not out_dir.is_dir():
        raise FileNotFoundError(f"output folder {str(out_dir)!r} does not exist")
    written = []
    for name, text in files.items():
        atomic_write_bytes(out_dir / name, text.encode())
        written.append(out_dir / name)
    return written
