"""Ops that move no data: on a computed tensor, Identity, Flatten, Reshape, Squeeze,
Unsqueeze, Cast (to float32), Expand (to its own shape) and Transpose (identity) become
aliases of its flat buffer, the batch kept first; on constants they, Shape, ConstantOfShape
and Constant are folded (Shape of a computed tensor only with a batch of 1). No steps."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import onnx
from onnx import numpy_helper

from quadpilot.export.ops.step import F32

if TYPE_CHECKING:
    from quadpilot.export.onnx_graph import Lowering


def literal(attrs) -> np.ndarray | None:
    """The value of a Constant node's attributes (None: not one of the numeric forms)."""
    if "value" in attrs:
        return numpy_helper.to_array(attrs["value"])
    for key, dtype in (("value_float", F32), ("value_floats", F32), ("value_int", np.int64),
                       ("value_ints", np.int64)):
        if key in attrs:
            return np.asarray(attrs[key], dtype=dtype)
    return None


def constant_value(low: Lowering, attrs) -> np.ndarray:
    if "value" in attrs:     # sized before numpy makes it
        return low.tensor_array(attrs["value"], f"Constant {low.node_name!r}")
    value = literal(attrs)
    if value is None:
        raise low.refuse(f"attributes {sorted(attrs)}")
    return value


def axes(args, attrs):
    if len(args) > 1 and args[1] is not None:
        return [int(a) for a in np.asarray(args[1]).reshape(-1)]
    return list(attrs["axes"]) if "axes" in attrs else None


def reshape_target(in_shape, target, allowzero) -> tuple[int, ...]:
    """ONNX Reshape's output shape, by arithmetic (nothing allocated)."""
    dims = [int(d) for d in np.asarray(target).reshape(-1)]
    if not allowzero:
        dims = [in_shape[i] if d == 0 and i < len(in_shape) else d for i, d in enumerate(dims)]
    total, known = math.prod(in_shape), math.prod(d for d in dims if d != -1)
    if dims.count(-1) == 1 and known > 0 and total % known == 0:
        dims = [total // known if d == -1 else d for d in dims]
    if any(d < 0 for d in dims) or math.prod(dims) != total:
        raise ValueError(f"cannot reshape {tuple(in_shape)} to {tuple(dims)}")
    return tuple(dims)


# -- on computed tensors: aliases -----------------------------------------------------------
def lower_identity(low: Lowering, node, attrs) -> None:
    _, shape = low.dynamic(node.input[0])
    low.set_alias(node.output[0], node.input[0], shape)


def lower_flatten(low: Lowering, node, attrs) -> None:
    _, shape = low.dynamic(node.input[0])
    if attrs.get("axis", 1) % (len(shape) + 1) != 1:
        raise low.refuse("axis other than 1 merges the batch dimension")
    low.set_alias(node.output[0], node.input[0], (int(np.prod(shape)),))


def lower_reshape(low: Lowering, node, attrs) -> None:
    _, shape = low.dynamic(node.input[0])
    target = low.const(node.input[1], "shape")
    probes = (1,) if low.static_batch else (2, 3)
    outs = [reshape_target((n,) + shape, target, attrs.get("allowzero", 0)) for n in probes]
    if any(o[0] != n or o[1:] != outs[0][1:] for o, n in zip(outs, probes)):
        raise low.refuse(f"target {target.tolist()} does not keep the batch first")
    low.set_alias(node.output[0], node.input[0], outs[0][1:])


def _squeeze_like(low: Lowering, node, attrs, squeeze: bool) -> None:
    _, shape = low.dynamic(node.input[0])
    args = [None] + [low.const(i, "axes") if i else None for i in node.input[1:]]
    picked = axes(args, attrs)
    if picked is None:
        raise low.refuse("axes must be given")
    probe = np.broadcast_to(np.zeros((), np.int8), (2,) + shape)   # a view: no memory
    rank = probe.ndim - 1 + (0 if squeeze else len(picked))
    picked = [int(a) % (rank + 1) for a in picked]
    if 0 in picked:
        raise low.refuse("axes include the batch dimension")
    try:
        out = (np.squeeze(probe, tuple(picked)) if squeeze
               else np.expand_dims(probe, tuple(picked)))
    except ValueError as exc:
        raise low.refuse(str(exc)) from None
    low.set_alias(node.output[0], node.input[0], out.shape[1:])


def lower_squeeze(low: Lowering, node, attrs) -> None:
    _squeeze_like(low, node, attrs, squeeze=True)


def lower_unsqueeze(low: Lowering, node, attrs) -> None:
    _squeeze_like(low, node, attrs, squeeze=False)


def lower_cast(low: Lowering, node, attrs) -> None:
    _, shape = low.dynamic(node.input[0])
    if attrs["to"] != onnx.TensorProto.FLOAT:
        raise low.refuse(f"cast of {node.input[0]!r} to "
                         f"{onnx.TensorProto.DataType.Name(attrs['to'])}; only float32 tensors")
    low.set_alias(node.output[0], node.input[0], shape)


def lower_transpose(low: Lowering, node, attrs) -> None:
    _, shape = low.dynamic(node.input[0])
    perm = list(attrs.get("perm", range(len(shape), -1, -1)))
    if perm != list(range(len(shape) + 1)):
        raise low.refuse(f"perm {perm} moves data of a computed tensor (Transpose of an "
                         "initializer is folded)")
    low.set_alias(node.output[0], node.input[0], shape)


def lower_shape(low: Lowering, node, attrs) -> None:
    _, shape = low.dynamic(node.input[0])
    if not low.static_batch:
        raise low.refuse("shape of a computed tensor with a symbolic batch")
    full = (1,) + shape
    low.consts[node.output[0]] = np.array(full[attrs.get("start", 0):attrs.get("end")],
                                          np.int64)


def lower_expand(low: Lowering, node, attrs) -> None:
    _, shape = low.dynamic(node.input[0])
    target = tuple(int(d) for d in low.const(node.input[1], "shape"))
    full = (1 if low.static_batch else 2,) + shape
    try:
        same = np.broadcast_shapes(full, target) == full
    except ValueError:
        same = False
    if not same:
        raise low.refuse(f"expanding {shape} to {target} copies data")
    low.set_alias(node.output[0], node.input[0], shape)


# -- on constants: folded ---------------------------------------------------------------------
def _fold_reshape_like(op: str):
    def run(low, args, attrs):
        x = args[0]
        if op == "Reshape":
            return x.reshape(reshape_target(x.shape, args[1], attrs.get("allowzero", 0)))
        if op == "Flatten":
            axis = attrs.get("axis", 1) % max(x.ndim, 1)
            return x.reshape(int(np.prod(x.shape[:axis])), -1)
        picked = axes(args, attrs)
        if op == "Squeeze":
            return np.squeeze(x, axis=tuple(picked)) if picked is not None else np.squeeze(x)
        return np.expand_dims(x, axis=tuple(picked))
    return run


def _fold_constant_of_shape(low, args, attrs):
    fill = numpy_helper.to_array(attrs["value"]) if "value" in attrs else np.zeros(1, F32)
    return np.full(tuple(int(d) for d in args[0]), fill.reshape(-1)[0], fill.dtype)


LOWER = {"Identity": lower_identity, "Cast": lower_cast, "Flatten": lower_flatten,
         "Reshape": lower_reshape, "Squeeze": lower_squeeze, "Unsqueeze": lower_unsqueeze,
         "Transpose": lower_transpose, "Shape": lower_shape, "Expand": lower_expand}
FOLD = {
    "Identity": lambda low, args, attrs: args[0],
    "Cast": lambda low, args, attrs: args[0].astype(
        onnx.helper.tensor_dtype_to_np_dtype(attrs["to"])),
    "Constant": lambda low, args, attrs: constant_value(low, attrs),
    **{op: _fold_reshape_like(op) for op in ("Flatten", "Reshape", "Squeeze", "Unsqueeze")},
    "Transpose": lambda low, args, attrs: np.transpose(args[0], attrs.get("perm")),
    "Shape": lambda low, args, attrs: np.array(
        args[0].shape[attrs.get("start", 0):attrs.get("end")], np.int64),
    "ConstantOfShape": _fold_constant_of_shape,
    "Expand": lambda low, args, attrs: args[0] * np.ones(tuple(int(d) for d in args[1]),
                                                          args[0].dtype),
}
