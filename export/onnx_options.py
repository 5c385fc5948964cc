"""The ONNX export's options, apart from the exporter (which imports torch and onnx), so that
the command line can offer and check them without importing either."""

from __future__ import annotations

EXPORTERS = ("dynamo", "torchscript")
OPSETS = range(17, 21)
"""Opsets the exporters and our C generator are tested with (older ones lack the ops' current
forms; torch's dynamo exporter converts a request outside its own range to 18 by itself)."""
DEFAULT_OPSET = 18
FILE_OPSETS = range(13, 22)
"""Opsets an ONNX file read by `export c` may import: the ones the tests cover (13 and 21 in
tests/test_byop.py, 15 from skl2onnx, 17 to 20 from torch); older ones hold other op forms
(Slice's attributes before 10, Split's before 13), newer ones are untested."""


def check_opset(opset: int) -> int:
    if opset not in OPSETS:
        raise ValueError(f"opset must be in {OPSETS[0]}..{OPSETS[-1]}, got {opset!r}")
    return opset
