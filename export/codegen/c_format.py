"""C99 spelling of float32 constants: hexadecimal literals, exact by construction."""

from __future__ import annotations

import numpy as np

VALUES_PER_LINE = 4


def hex_float(value) -> str:
    """A float32 value as a C float literal that converts back to exactly the same bits."""
    v = float(np.float32(value))
    if not np.isfinite(v):
        raise ValueError(f"non-finite constant {v!r} cannot be a C literal")
    if v == 0.0:
        return "-0.0f" if np.signbit(v) else "0.0f"
    mantissa, exponent = v.hex().split("p")
    if "." in mantissa:
        mantissa = mantissa.rstrip("0").rstrip(".")
    return f"{mantissa}p{exponent}f"


def float_array(name: str, values: np.ndarray, comment: str) -> list[str]:
    flat = np.asarray(values, dtype=np.float32).reshape(-1)
    lines = [f"/* {comment} */", f"static const float {name}[{flat.size}] = {{"]
    for i in range(0, flat.size, VALUES_PER_LINE):
        lines.append("    " + ", ".join(hex_float(v) for v in flat[i:i + VALUES_PER_LINE]) + ",")
    lines.append("};")
    return lines
