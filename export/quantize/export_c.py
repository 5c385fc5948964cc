"""ONNX -> quantised C: `quadpilot export c MODEL.onnx --out DIR --quantize int8|int16x8`.

Everything is computed in memory (program, quantisation, C, QDQ model, accuracy); then
policy.h, policy.c, policy_qdq.onnx and quantization.json are written atomically, so a bad
file, an unsupported graph or a refused quantisation leaves DIR untouched.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from quadpilot.base.artifacts import atomic_write_bytes, package_version
from quadpilot.export.c_export import runtime_files
from quadpilot.export.codegen_int import generate
from quadpilot.export.onnx_graph import Program, load_program
from quadpilot.export.quantize import accuracy
from quadpilot.export.quantize.calibration import load_observations, split
from quadpilot.export.quantize.qdq_onnx import qdq_model
from quadpilot.export.quantize.qprogram import QProgram, quantize_program
from quadpilot.export.quantize.saved import SAVED_NAME, saved_bytes

QDQ_NAME = "policy_qdq.onnx"


@dataclass(frozen=True)
class QuantizedExport:
    qprog: QProgram
    files: dict[str, bytes]          # file name -> contents
    report: accuracy.Accuracy

    def write(self, out_dir) -> list[Path]:
        out_dir = Path(out_dir)
        if not out_dir.is_dir():
            raise FileNotFoundError(f"output folder {str(out_dir)!r} does not exist")
        for name, data in self.files.items():
            atomic_write_bytes(out_dir / name, data)
        return [out_dir / name for name in self.files]


def build_quantized(program: Program, source_name: str, mode: str, calibration: np.ndarray,
                    held_out: np.ndarray) -> QuantizedExport:
    qprog = quantize_program(program, calibration, mode)
    files = {k: v.encode() for k, v in generate(qprog, source_name, package_version()).items()}
    model = qdq_model(qprog)
    files[QDQ_NAME] = model.SerializeToString()
    files[SAVED_NAME] = saved_bytes(qprog)
    return QuantizedExport(qprog, files,
                           accuracy.measure(program, qprog, calibration, held_out, model))


def export_c_quantized(onnx_path, out_dir, mode: str, calibration_path=None,
                       sim_steps: int | None = None, *,
                       with_runtime: bool = False) -> tuple[list[Path], accuracy.Accuracy]:
    """Calibrate from the .npy file calibration_path, or from sim_steps steps of flights;
    with_runtime also writes the c_runtime sources (integer kernels included) beside."""
    onnx_path = Path(onnx_path)
    program = load_program(onnx_path)
    dropped = 0
    if sim_steps is not None:
        from quadpilot.export.quantize.sim_calibration import observations_from_sim
        obs = observations_from_sim(onnx_path, sim_steps)
    else:
        obs, dropped = load_observations(calibration_path, program.size(program.input))
    built = build_quantized(program, onnx_path.name, mode, *split(obs))
    if with_runtime:
        built = replace(built, files=built.files | runtime_files())
    return built.write(out_dir), replace(built.report, dropped_rows=dropped)
