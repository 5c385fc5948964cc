"""The project's one JSON writer: strict JSON, never a bare NaN or Infinity.

Non-finite numbers (a metric of a crashed flight, say) are written as null; numpy scalars and
arrays as plain numbers and lists; `json.dumps(..., allow_nan=False)` then guarantees the text
is JSON any reader accepts. Write the result with the atomic-write helper.
"""

from __future__ import annotations

import json
import math

import numpy as np


def plain(value):
    """`value` with numpy types made Python ones and non-finite floats made None."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def json_text(doc, *, indent: int | None = 1, default=None) -> str:
    """Strict JSON text of `doc` (non-finite numbers as null), with a final newline when
    indented."""
    text = json.dumps(plain(doc), indent=indent, allow_nan=False, default=default)
    return text + "\n" if indent is not None else text


def json_bytes(doc, *, default=None) -> bytes:
    """What a .json artefact holds: json_text(doc) encoded."""
    return json_text(doc, default=default).encode()
