"""What `export c --quantize` reports: the largest PWM difference of the integer policy from
the float policy over the calibration rows and the held-out rows, and how close onnxruntime
runs the QDQ model to the integer reference."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import onnx

from quadpilot.export.onnx_graph import Program
from quadpilot.export.quantize import qreference
from quadpilot.export.quantize.qprogram import QProgram
from quadpilot.export.reference import execute


@dataclass(frozen=True)
class Accuracy:
    mode: str
    calibration_rows: int
    held_out_rows: int
    max_pwm_diff_calibration: float   # PWM percent
    max_pwm_diff_held_out: float
    max_pwm_diff_onnxruntime: float   # QDQ model vs the integer reference, held-out rows
    dropped_rows: int = 0             # calibration file rows not finite in float32

    def lines(self) -> list[str]:
        dropped = ([f"{self.mode}: {self.dropped_rows} calibration rows not finite in float32 "
                    "dropped"] if self.dropped_rows else [])
        return dropped + [
            f"{self.mode}: largest |PWM - float PWM| {self.max_pwm_diff_calibration:.3f} % over "
            f"{self.calibration_rows} calibration rows, {self.max_pwm_diff_held_out:.3f} % over "
            f"{self.held_out_rows} held-out rows",
            f"{self.mode}: onnxruntime on the QDQ model is within "
            f"{self.max_pwm_diff_onnxruntime:.4f} % of the integer reference (held-out rows)",
        ]


def largest_difference(program: Program, qprog: QProgram, obs: np.ndarray) -> float:
    return float(np.max(np.abs(qreference.execute(qprog, obs)[1] - execute(program, obs)[1])))


def onnxruntime_pwm(model: onnx.ModelProto, obs: np.ndarray) -> np.ndarray:
    """PWM of the QDQ model. Graph optimisations off: onnxruntime's fused int16 kernels
    (ORT_ENABLE_ALL) were measured 100x further from the reference than its plain ops."""
    import onnxruntime as ort
    options = ort.SessionOptions()
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    session = ort.InferenceSession(model.SerializeToString(), options,
                                   providers=["CPUExecutionProvider"])
    return session.run(None, {model.graph.input[0].name: obs})[0]


def measure(program: Program, qprog: QProgram, calibration: np.ndarray, held_out: np.ndarray,
            model: onnx.ModelProto) -> Accuracy:
    ort_diff = np.abs(onnxruntime_pwm(model, held_out) - qreference.execute(qprog, held_out)[1])
    return Accuracy(qprog.mode, len(calibration), len(held_out),
                    largest_difference(program, qprog, calibration),
                    largest_difference(program, qprog, held_out), float(np.max(ort_diff)))
