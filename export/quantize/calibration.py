"""Calibration observations: a .npy file of raw observations, split into the rows the scales
come from and held-out rows the accuracy report is measured on."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadpilot.base.budget import check_bytes
from quadpilot.export.quantize.partition import QuantizeError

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
