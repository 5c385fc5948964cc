"""ONNX -> C: read the ONNX file (never the checkpoint), lower it, write policy.h/policy.c.

Everything is generated in memory first; the two files are then written atomically, so an
unsupported op or a bad file leaves the output folder untouched.
"""

from __future__ import annotations

from pathlib import Path

from quadpilot.export.codegen import generate
from quadpilot.export.onnx_export import project_version
from quadpilot.export.onnx_graph import load_program
from quadpilot.artifacts import atomic_write_bytes


def export_c(onnx_path, out_dir) -> list[Path]:
    onnx_path, out_dir = Path(onnx_path), Path(out_dir)
    program = load_program(onnx_path)
    files = generate(program, onnx_path.name, project_version())
    if not out_dir.is_dir():
        raise FileNotFoundError(f"output folder {str(out_dir)!r} does not exist")
    written = []
    for name, text in files.items():
        atomic_write_bytes(out_dir / name, text.encode())
        written.append(out_dir / name)
    return written
