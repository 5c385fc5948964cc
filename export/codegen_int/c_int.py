"""C99 spelling of integer constant arrays (weights, biases, multipliers, tables).

Values are plain decimal literals: each fits int32_t (|v| < 2^31), so whatever type the
literal takes on the target, the initialiser converts it to the element type exactly."""

from __future__ import annotations

import numpy as np

LINE_WIDTH = 96


def int_array(name: str, ctype: str, values: np.ndarray, comment: str) -> list[str]:
    flat = [str(int(v)) for v in np.asarray(values).reshape(-1)]
    lines = [f"/* {comment} */", f"static const {ctype} {name}[{len(flat)}] = {{"]
    line = "   "
    for text in flat:
        if len(line) + len(text) + 2 > LINE_WIDTH:
            lines.append(line)
            line = "   "
        line += f" {text},"
    lines += [line, "};"]
    return lines
