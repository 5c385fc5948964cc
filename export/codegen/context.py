"""State shared by the steps' `emit` while one float policy.c is written: buffers, constants."""

from __future__ import annotations

import numpy as np

from quadpilot.base.c_text import c_comment
from quadpilot.export.codegen.c_format import float_array
from quadpilot.export.onnx_graph import Program


class Context:
    def __init__(self, program: Program, buffers: dict[str, str]):
        self.program = program
        self.buffers = buffers
        self.sizes: dict[str, str] = {}
        self.arrays: list[str] = []
        self._names: dict[bytes, str] = {}

    def buf(self, tensor: str) -> str:
        return self.buffers[tensor]

    def size(self, tensor: str) -> str:
        """C expression of a tensor's element count (a block size inside a stream)."""
        return self.sizes.get(tensor, str(self.program.size(tensor)))

    def constant(self, values: np.ndarray, comment: str) -> str:
        """Name of a static const array holding values (identical arrays are shared)."""
        flat = np.ascontiguousarray(values, dtype=np.float32).reshape(-1)
        key = flat.tobytes()
        if key not in self._names:
            name = f"qp_const{len(self._names)}"
            self._names[key] = name
            self.arrays += float_array(name, flat, c_comment(comment)) + [""]
        return self._names[key]
