"""Quantised policies for the cross checks: beside each float SHAPE folder, SHAPE_int8 and
SHAPE_int16x8 with policy.c and the integer reference's expected.bin for the same inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadpilot.base.artifacts import atomic_write_bytes
from quadpilot.export.flight_states import recorded_observations
from quadpilot.export.onnx_graph import load_program
from quadpilot.export.quantize import qreference
from quadpilot.export.quantize.calibration import split
from quadpilot.export.c_export import build_quantized, write_files
from quadpilot.export.quantize.qprogram import MODES

CALIBRATION_ROWS, CALIBRATION_SEED = 4000, 1


def calibration_observations() -> tuple[np.ndarray, np.ndarray]:
    """Recorded flight states (another seed than the parity inputs'), split."""
    return split(recorded_observations(CALIBRATION_ROWS, CALIBRATION_SEED))


def prepare_quantized(onnx_path: Path, folder: Path, inputs: np.ndarray, records) -> list[Path]:
    """folder_MODE for each quantisation mode: policy files and expected.bin (via records)."""
    program = load_program(onnx_path)
    calibration, held_out = calibration_observations()
    made = []
    for mode in MODES:
        out = folder.parent / f"{folder.name}_{mode}"
        out.mkdir(parents=True, exist_ok=True)
        built = build_quantized(program, onnx_path.name, mode, calibration,
                                {"held-out recorded states": held_out})
        write_files(built.files, out)
        atomic_write_bytes(out / "expected.bin",
                           records(*qreference.execute(built.qprog, inputs)))
        made.append(out)
    return made
