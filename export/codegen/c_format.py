"""C99 spelling of constants: float32 as hexadecimal literals (exact by construction), and
integer arrays (weights, biases, multipliers, tables) as plain decimal literals: each fits
int32_t (|v| < 2^31), so whatever type the literal takes on the target, the initialiser
converts it to the element type exactly."""

from __future__ import annotations

import numpy as np

VALUES_PER_LINE = 4
INT_LINE_WIDTH = 96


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


def int_array(name: str, ctype: str, values: np.ndarray, comment: str) -> list[str]:
    flat = [str(int(v)) for v in np.asarray(values).reshape(-1)]
    lines = [f"/* {comment} */", f"static const {ctype} {name}[{len(flat)}] = {{"]
    line = "   "
    for text in flat:
        if len(line) + len(text) + 2 > INT_LINE_WIDTH:
            lines.append(line)
            line = "   "
        line += f" {text},"
    lines += [line, "};"]
    return lines
