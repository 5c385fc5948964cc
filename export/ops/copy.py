"""Static data movement along the feature axis of [N, D] tensors, with qp_copy: Slice and
Split (one strided copy each output), Concat (one copy per operand into its offset)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from quadpilot.export.mirror import kernels as K
from quadpilot.export.ops.step import F32, Operand, Step, Value

if TYPE_CHECKING:
    from quadpilot.export.codegen.context import Context
    from quadpilot.export.onnx_graph import Lowering


@dataclass(frozen=True)
class Slice(Step):
    """y[i] = x[start + i stride], i < count."""
    start: int
    stride: int
    count: int
    op = "slice"

    def reference(self, value: Value) -> np.ndarray:
        return K.strided_copy(value(self.inputs[0]), self.start, self.stride, self.count)

    def emit(self, ctx: Context) -> list[str]:
        return [f"qp_copy(({ctx.buf(self.source)}) + {self.start}, {self.stride}, "
                f"{ctx.buf(self.output)}, {self.count});"]


@dataclass(frozen=True)
class Concat(Step):
    op = "concat"

    def reference(self, value: Value) -> np.ndarray:
        rows = value(self.inputs[0]).shape[0]
        return np.concatenate([np.broadcast_to(value(o), (rows, value(o).size))
                               if o.tensor is None else value(o).reshape(rows, -1)
                               for o in self.inputs], axis=1)

    def emit(self, ctx: Context) -> list[str]:
        lines, offset = [], 0
        for operand in self.inputs:
            if operand.tensor is not None:
                src, n = ctx.buf(operand.tensor), ctx.program.size(operand.tensor)
            else:
                src = ctx.constant(operand.const, f"{self.node}: Concat operand")
                n = operand.const.size
            lines.append(f"qp_copy({src}, 1, ({ctx.buf(self.output)}) + {offset}, {n});")
            offset += n
        return lines


def _last_axis(low: Lowering, shape, axis, what: str) -> int:
    if len(shape) != 1 or axis not in (1, -1):
        raise low.refuse(f"{what} along axis {axis} of a tensor of shape {('N',) + shape}; "
                         "only the feature axis of [N, D] tensors")
    return shape[0]


def lower_concat(low: Lowering, node, attrs) -> None:
    operands, total = [], 0
    for name in node.input:
        if low.is_dynamic(name):
            x, shape = low.dynamic(name)
            total += _last_axis(low, shape, attrs["axis"], "Concat")
            operands.append(Operand(tensor=x))
        else:
            c = low.float_const(name, "Concat operand")
            if c.ndim != 2 or c.shape[0] != 1 or not low.static_batch:
                raise low.refuse(f"constant of shape {c.shape}")
            total += c.shape[1]
            operands.append(Operand(const=c.reshape(-1).astype(F32)))
    low.emit(Concat(low.node_name, tuple(operands), node.output[0]), (total,))


def lower_slice(low: Lowering, node, attrs) -> None:
    x, shape = low.dynamic(node.input[0])
    args = [low.const(i, "Slice bound").reshape(-1) if i else None
            for i in list(node.input[1:]) + [""] * (5 - len(node.input))]
    starts, ends, axes, steps = args[:4]
    axes = axes if axes is not None else np.arange(len(starts))
    steps = steps if steps is not None else np.ones(len(starts), np.int64)
    view = np.arange(2 * int(np.prod(shape))).reshape((2,) + shape)
    index = [slice(None)] * view.ndim
    for st, en, ax, sp in zip(starts, ends, axes, steps):
        index[int(ax) % view.ndim] = slice(int(st), int(en), int(sp))
    picked = view[tuple(index)]
    if picked.shape[0] != 2:
        raise low.refuse("slices the batch dimension")
    _strided(low, x, shape, picked[0], node.output[0])


def _strided(low: Lowering, x, shape, picked: np.ndarray, out: str) -> None:
    """A static selection of a computed tensor's elements as one strided copy."""
    flat = picked.reshape(-1)
    stride = int(flat[1] - flat[0]) if flat.size > 1 else 1
    if flat.size == 0 or np.any(flat != flat[0] + stride * np.arange(flat.size)):
        raise low.refuse(f"selection of {shape} is not one strided run")
    low.emit(Slice(low.node_name, (Operand(tensor=x),), out, int(flat[0]), stride,
                   int(flat.size)), picked.shape)


def lower_split(low: Lowering, node, attrs) -> None:
    x, shape = low.dynamic(node.input[0])
    axis = attrs.get("axis", 0)
    n = _last_axis(low, shape, axis, "Split")
    if len(node.input) > 1 and node.input[1]:
        sizes = [int(v) for v in low.const(node.input[1], "split")]
    elif "split" in attrs:
        sizes = list(attrs["split"])
    else:
        parts = attrs.get("num_outputs", len(node.output))
        chunk = -(-n // parts)
        sizes = [min(chunk, n - i * chunk) for i in range(parts)]
    if sum(sizes) != n or len(sizes) != len(node.output):
        raise low.refuse(f"sizes {sizes} of {n} features")
    start = 0
    for size, out in zip(sizes, node.output):
        if out:
            _strided(low, x, shape, np.arange(start, start + size), out)
        start += size


LOWER = {"Concat": lower_concat, "Slice": lower_slice, "Split": lower_split}
FOLD = {"Concat": lambda low, args, attrs: np.concatenate(args, axis=attrs["axis"])}
