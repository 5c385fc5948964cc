"""Calibration observations: a .npy file of raw observations, split into the rows the scales
come from and held-out rows the accuracy report is measured on."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadpilot.export.quantize.partition import QuantizeError

HELD_OUT_FRACTION = 0.2
SPLIT_SEED = 0


def load_observations(path, obs_dim: int) -> np.ndarray:
    """float32 (N, obs_dim) from a .npy file; refuses anything else with one line."""
    path = Path(path)
    if not path.is_file():
        raise QuantizeError(f"calibration file {str(path)!r} does not exist")
    try:
        obs = np.load(path, allow_pickle=False)
    except Exception as exc:  # numpy raises several types for a file that is not .npy
        raise QuantizeError(f"cannot read calibration file {str(path)!r}: {exc}") from None
    if obs.ndim != 2 or obs.shape[1] != obs_dim or not np.issubdtype(obs.dtype, np.number):
        raise QuantizeError(f"calibration file {str(path)!r} holds {obs.dtype} {obs.shape}, "
                            f"not observations (N, {obs_dim})")
    obs = obs.astype(np.float32)[np.all(np.isfinite(obs), axis=1)]
    if len(obs) < 2:
        raise QuantizeError(f"calibration file {str(path)!r} has fewer than 2 finite rows")
    return obs


def split(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(calibration rows, held-out rows): a fixed random fifth is held out."""
    order = np.random.default_rng(SPLIT_SEED).permutation(len(obs))
    n_held = max(1, int(round(len(obs) * HELD_OUT_FRACTION)))
    return obs[order[n_held:]], obs[order[:n_held]]
