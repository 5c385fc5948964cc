"""ONNX -> C: read the ONNX file (never the checkpoint), lower it, write the policy's .h/.c.

One path for both back ends: `export_c` (float) and `export_c_quantized` (`--quantize
int8|int16x8`) build every file in memory, then write them atomically, so an unsupported op,
a bad file, a contract that does not fit or a refused quantisation leaves the output folder
untouched. Names (`--prefix`) apply to either. A quantised export also writes the QDQ model
(`<stem>_qdq.onnx`) and `[<prefix>_]quantization.json`, and reports its accuracy. With
`with_runtime`, the c_runtime sources the policy calls are written beside it, so the folder
compiles on its own (see c_runtime/README.md for the command line).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from quadpilot.base.artifacts import atomic_write_bytes, package_version
from quadpilot.export.codegen.generator import generate
from quadpilot.export.codegen.names import DEFAULT_PREFIX, Names
from quadpilot.export.onnx_graph import Program, load_program
from quadpilot.export.policy_contract import load_contract
from quadpilot.export.quantize import accuracy
from quadpilot.export.quantize.calibration import load_observations, split
from quadpilot.export.quantize.qdq_onnx import qdq_model
from quadpilot.export.quantize.qprogram import QProgram, quantize_program
from quadpilot.export.quantize.saved import SAVED_NAME, saved_bytes
from quadpilot.base.resources import c_runtime_dir


def runtime_files() -> dict[str, bytes]:
    """The c_runtime's headers and sources by file name, for a folder that builds alone."""
    root = c_runtime_dir()
    paths = [*sorted((root / "include").glob("*.h")), *sorted((root / "src").glob("*.[ch]"))]
    return {p.name: p.read_bytes() for p in paths}


def c_files(target: Program | QProgram, source_name: str, names: Names) -> dict[str, bytes]:
    """policy.h and policy.c (named by `names`) of a float or a quantised program."""
    return {name: text.encode() for name, text in
            generate(target, source_name, package_version(), names).items()}


def write_files(files: dict[str, bytes], out_dir) -> list[Path]:
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise FileNotFoundError(f"output folder {str(out_dir)!r} does not exist")
    for name, data in files.items():
        atomic_write_bytes(out_dir / name, data)
    return [out_dir / name for name in files]


def qdq_name(names: Names) -> str:
    return f"{names.stem}_qdq.onnx"


def saved_name(names: Names) -> str:
    """quantization.json, or NAME_quantization.json with a prefix (a folder may hold more
    than one quantised policy)."""
    return SAVED_NAME if names.default else f"{names.prefix}_{SAVED_NAME}"


@dataclass(frozen=True)
class QuantizedExport:
    qprog: QProgram
    files: dict[str, bytes]          # file name -> contents
    report: accuracy.Accuracy


def build_quantized(program: Program, source_name: str, mode: str, calibration: np.ndarray,
                    held_out: np.ndarray, names: Names = Names()) -> QuantizedExport:
    qprog = quantize_program(program, calibration, mode)
    files = c_files(qprog, source_name, names)
    model = qdq_model(qprog)
    files[qdq_name(names)] = model.SerializeToString()
    files[saved_name(names)] = saved_bytes(qprog)
    return QuantizedExport(qprog, files,
                           accuracy.measure(program, qprog, calibration, held_out, model))


def export_c(onnx_path, out_dir, contract_path=None, prefix: str = DEFAULT_PREFIX, *,
             with_runtime: bool = False) -> list[Path]:
    onnx_path = Path(onnx_path)
    names = Names(prefix)
    contract = load_contract(contract_path) if contract_path is not None else None
    files = c_files(load_program(onnx_path, contract), onnx_path.name, names)
    return write_files(files | (runtime_files() if with_runtime else {}), out_dir)


def export_c_quantized(onnx_path, out_dir, mode: str, calibration_path=None,
                       sim_steps: int | None = None, prefix: str = DEFAULT_PREFIX, *,
                       with_runtime: bool = False) -> tuple[list[Path], accuracy.Accuracy]:
    """Calibrate from the .npy file calibration_path, or from sim_steps steps of flights;
    with_runtime also writes the c_runtime sources (integer kernels included) beside."""
    onnx_path = Path(onnx_path)
    names = Names(prefix)
    program = load_program(onnx_path)
    dropped = 0
    if sim_steps is not None:
        from quadpilot.export.quantize.sim_calibration import observations_from_sim
        obs = observations_from_sim(onnx_path, sim_steps)
    else:
        obs, dropped = load_observations(calibration_path, program.size(program.input))
    built = build_quantized(program, onnx_path.name, mode, *split(obs), names)
    files = built.files | (runtime_files() if with_runtime else {})
    return write_files(files, out_dir), replace(built.report, dropped_rows=dropped)
