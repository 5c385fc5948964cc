"""Calibration observations: a .npy file of raw observations, split into the rows the scales
come from and held-out rows the accuracy report is measured on."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadpilot.base.budget import check_bytes
from quadpilot.export.onnx_graph import Program
from quadpilot.export.quantize.partition import QuantizeError, partition
from quadpilot.export.reference import run_step
from quadpilot.sim.contract import FIELD_BOUNDS

HELD_OUT_FRACTION = 0.2
SPLIT_SEED = 0


def load_observations(path, obs_dim: int) -> tuple[np.ndarray, int]:
    """(float32 (N, obs_dim), rows dropped) from a .npy file: rows not finite in float32 (NaN,
    inf, or beyond float32's range such as 1e300) are dropped and counted; anything else that
    is not such a file is refused with one line, its size checked before it is read."""
    path = Path(path)
    if not path.is_file():
        raise QuantizeError(f"calibration file {str(path)!r} does not exist")
    try:
        mapped = np.load(path, allow_pickle=False, mmap_mode="r")   # header only, no data read
    except Exception as exc:  # numpy raises several types for a file that is not .npy
        raise QuantizeError(f"cannot read calibration file {str(path)!r}: {exc}") from None
    if not isinstance(mapped, np.ndarray):
        raise QuantizeError(f"calibration file {str(path)!r} is not a .npy array (an .npz "
                            "archive?); save one array with numpy.save")
    if (mapped.ndim != 2 or mapped.shape[1] != obs_dim
            or not np.issubdtype(mapped.dtype, np.number)):
        raise QuantizeError(f"calibration file {str(path)!r} holds {mapped.dtype} "
                            f"{mapped.shape}, not observations (N, {obs_dim})")
    check_bytes(f"calibration file {str(path)!r}", mapped.size * 8)
    with np.errstate(over="ignore", invalid="ignore"):
        obs = np.array(mapped, dtype=np.float32)
    finite = np.all(np.isfinite(obs), axis=1)
    obs = obs[finite]
    if len(obs) < 2:
        raise QuantizeError(f"calibration file {str(path)!r} has fewer than 2 rows finite in "
                            "float32")
    return obs, int(np.count_nonzero(~finite))


def split(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(calibration rows, held-out rows): a fixed random fifth is held out."""
    order = np.random.default_rng(SPLIT_SEED).permutation(len(obs))
    n_held = max(1, int(round(len(obs) * HELD_OUT_FRACTION)))
    return obs[order[n_held:]], obs[order[:n_held]]


def _head_at(program: Program, rows: np.ndarray) -> np.ndarray:
    """The head's output (float64) for observation rows (the head is elementwise)."""
    parts = partition(program)
    buffers = {program.input: np.asarray(rows, np.float32)}
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for step in parts.head:
            buffers[step.output] = run_step(step, buffers)
    return np.asarray(buffers[parts.head_output], np.float64)


def contract_floor(program: Program) -> np.ndarray:
    """Per channel of the quantised input (the head's output): the magnitude the head gives
    the contract's bound of that observation component (sim.contract.FIELD_BOUNDS: position
    error on the saturation sphere, rotation entries, the integral clamp), or 0 where the
    contract bounds nothing (the velocities) or is not ours."""
    bound = np.zeros(program.size(program.input))
    if program.contract.source == "quadpilot metadata":
        at = 0
        for f in program.contract.inputs:
            bound[at:at + f.size] = FIELD_BOUNDS.get(f.name, 0.0)
            at += f.size
    edge = np.max(np.abs(_head_at(program, np.stack([-bound, bound]))), axis=0)
    return np.where(bound > 0, edge, 0.0)


def head_bound(program: Program) -> np.ndarray:
    """Per channel: the largest magnitude the head can output at all (its Clip's bound: the
    head at -inf and +inf), inf where it is unbounded."""
    n = program.size(program.input)
    edge = np.abs(_head_at(program, np.stack([np.full(n, -np.inf), np.full(n, np.inf)])))
    return np.where(np.all(np.isfinite(edge), axis=0), np.max(edge, axis=0), np.inf)


def input_ranges(program: Program, calibrated) -> np.ndarray:
    """The range of each quantised input channel: what the head can output at all where it
    is bounded (a Clip: our policies clip the normalised observation), else the calibration's
    largest magnitude, never below the contract's bound (contract_floor)."""
    wide = np.maximum(np.asarray(calibrated, np.float64), contract_floor(program))
    bounded = head_bound(program)
    return np.where(np.isfinite(bounded), bounded, wide)
