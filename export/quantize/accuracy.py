"""What `export c --quantize` reports: the largest PWM difference of the integer policy from
the float policy over the calibration rows and over each held-out set (flights of other
seeds and scenarios than the calibration's, closed_loop.py; or, for a calibration file, the
fifth of its rows held out), and how close onnxruntime runs the QDQ model to the integer
reference."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import onnx

from quadpilot.export.onnx_graph import Program
from quadpilot.export.quantize import qreference
from quadpilot.export.quantize.closed_loop import max_pwm_diff
from quadpilot.export.quantize.qprogram import QProgram

ORT_ROWS = 20_000        # held-out rows onnxruntime is compared on (the first of each set)


@dataclass(frozen=True)
class HeldOut:
    name: str
    rows: int
    max_pwm_diff: float              # PWM percent


@dataclass(frozen=True)
class Accuracy:
    mode: str
    calibration_rows: int
    max_pwm_diff_calibration: float   # PWM percent
    held_out: tuple[HeldOut, ...]
    max_pwm_diff_onnxruntime: float   # QDQ model vs the integer reference, held-out rows
    dropped_rows: int = 0             # calibration file rows not finite in float32

    @property
    def max_pwm_diff_held_out(self) -> float:
        return max((h.max_pwm_diff for h in self.held_out), default=0.0)

    def lines(self) -> list[str]:
        held = "; ".join(f"{h.max_pwm_diff:.3f} % over {h.rows} held-out rows ({h.name})"
                         for h in self.held_out)
        dropped = ([f"{self.mode}: {self.dropped_rows} calibration rows not finite in float32 "
                    "dropped"] if self.dropped_rows else [])
        return dropped + [
            f"{self.mode}: largest |PWM - float PWM| {self.max_pwm_diff_calibration:.3f} % over "
            f"{self.calibration_rows} calibration rows; {held}",
            f"{self.mode}: onnxruntime on the QDQ model is within "
            f"{self.max_pwm_diff_onnxruntime:.4f} % of the integer reference (held-out rows)",
        ]

    def doc(self) -> dict:
        return asdict(self) | {"max_pwm_diff_held_out": self.max_pwm_diff_held_out}


def onnxruntime_pwm(model: onnx.ModelProto, obs: np.ndarray) -> np.ndarray:
    """PWM of the QDQ model. Graph optimisations off: onnxruntime's fused int16 kernels
    (ORT_ENABLE_ALL) were measured 100x further from the reference than its plain ops."""
    import onnxruntime as ort
    options = ort.SessionOptions()
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    session = ort.InferenceSession(model.SerializeToString(), options,
                                   providers=["CPUExecutionProvider"])
    return session.run(None, {model.graph.input[0].name: obs})[0]


def measure(program: Program, qprog: QProgram, calibration: np.ndarray,
            held_out: dict[str, np.ndarray], model: onnx.ModelProto) -> Accuracy:
    sample = np.concatenate([obs[:ORT_ROWS] for obs in held_out.values()] or [calibration])
    sample = sample[np.all(np.isfinite(sample), axis=1)]
    ort_diff = np.abs(onnxruntime_pwm(model, sample) - qreference.execute(qprog, sample)[1])
    sets = tuple(HeldOut(name, len(obs), max_pwm_diff(program, qprog, obs))
                 for name, obs in held_out.items())
    return Accuracy(qprog.mode, len(calibration), max_pwm_diff(program, qprog, calibration),
                    sets, float(np.max(ort_diff, initial=0.0)))
