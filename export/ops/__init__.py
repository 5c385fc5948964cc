"""One module per op: its typed step (a dataclass), its lowering from ONNX, its numpy
reference and its C emission, in one place (the C kernel itself lives in c_runtime/src with
its C unit test in c_runtime/tests).

An op module defines
  - a frozen dataclass subclassing step.Step, with `reference` (the numpy mirror of the
    kernel, c_runtime/mirror/kernels.py) and `emit` (the C statements calling the kernel);
  - LOWER: {ONNX op type: lower(low, node, attrs)}, run on a node with a computed input:
    check attributes and shapes, then `low.emit(step, shape)` (or `low.set_alias`), or
    `raise low.refuse(why)`;
  - FOLD: {ONNX op type: fold(low, args, attrs) -> ndarray}, run on a node whose inputs are
    all constants (an op without one is refused there).
Adding an op touches two places: a module here (copy template.py, then list it in MODULES)
and its kernel in c_runtime (src/qp_<op>.c, its declaration in include/qp_kernels.h, its C
test in tests/, its numpy mirror in mirror/kernels.py); see c_runtime/README.md.

stream.py and pair.py are C schedules of dense layers (no ONNX op); qdense.py and qlut.py
are the integer core's steps, made by quantize/qprogram.py.
"""

from __future__ import annotations

from quadpilot.export.ops import (batch_norm, binary, clip, copy, dense, layer_norm, shape,
                                  unary)

MODULES = (dense, binary, unary, clip, batch_norm, layer_norm, copy, shape)
LOWER = {op: f for m in MODULES for op, f in m.LOWER.items()}
FOLD = {op: f for m in MODULES for op, f in m.FOLD.items()}
SUPPORTED_OPS = tuple(dict.fromkeys(op for m in MODULES for op in [*m.FOLD, *m.LOWER]))
