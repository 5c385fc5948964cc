"""Load an ONNX policy graph and lower it to a short list of float32 steps.

The steps (`Program`) are what both the numpy reference (reference.py) and the C generator
(codegen/) execute, so the two cannot drift apart. Lowering folds initializers and constant
subgraphs, turns the static-shape ops (Identity, Flatten, Reshape, Squeeze, Unsqueeze) into
aliases of flat buffers, fuses torch's thresholded softplus idiom
Where(Greater(x, t), x, Softplus(x)), drops nodes the output does not need, and refuses
anything else with one error that names the op, the node and the supported set.

Any sizes: the graph's one input is float32[batch, N_in] (batch symbolic or 1) and its
first output float32[batch, N_out] (further outputs, such as SB3's value and log-prob, are
not part of the policy and are dropped). The policy's I/O contract comes from quadpilot
metadata (hash checked), a declared contract file, or the generic obs[N_in] -> act[N_out]
(policy_contract.py); its output mapping becomes the program's last steps.

Tensors that depend on the input have a batch dimension first; `Program.shapes` holds their
shape without it. Weights loaded from ONNX external data (the dynamo exporter's
.onnx.data file) are read by onnx.load from the model's folder.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import onnx
from onnx import numpy_helper

from quadpilot.export import reference_kernels as K
from quadpilot.export.policy_contract import (PolicyContract, check_fits, generic_contract,
                                              own_contract)
from quadpilot.sim.airframe import SHIPPED, AirframeId, shipped_airframe
from quadpilot.sim.contract import check_contract

F32 = np.float32
ZERO = F32(0.0)
SUPPORTED_OPS = ("Gemm", "MatMul", "Add", "Sub", "Mul", "Div", "Min", "Max", "Tanh", "Relu",
                 "LeakyRelu", "Elu", "Selu", "HardSigmoid", "HardSwish", "Sigmoid", "Softplus",
                 "Exp", "Neg", "Abs", "Clip", "BatchNormalization", "LayerNormalization",
                 "Concat", "Slice", "Split", "Identity", "Cast", "Constant", "Flatten",
                 "Reshape", "Squeeze", "Unsqueeze", "Transpose", "Shape", "ConstantOfShape",
                 "Expand")
FUSED_IDIOM = "Where(Greater(x, t), x, Softplus(x))"
META_CONTRACT_HASH = "contract_hash"
UNARY_OPS = {"Tanh": "tanh", "Relu": "relu", "Sigmoid": "sigmoid", "Softplus": "softplus",
             "Exp": "exp", "LeakyRelu": "leaky_relu", "Elu": "elu", "Selu": "selu",
             "HardSigmoid": "hard_sigmoid", "HardSwish": "hard_swish", "Neg": "neg",
             "Abs": "abs"}
UNARY_PARAMS = {  # ONNX attribute defaults, as float32
    "leaky_relu": {"alpha": 0.01}, "elu": {"alpha": 1.0},
    "selu": {"alpha": 1.67326319217681884765625, "gamma": 1.05070102214813232421875},
    "hard_sigmoid": {"alpha": 0.2, "beta": 0.5}, "hard_swish": {}, "neg": {}, "abs": {},
    "tanh": {}, "relu": {}, "sigmoid": {}, "exp": {}, "softplus": {}}
BINARY_OPS = {"Add": "add", "Sub": "sub", "Mul": "mul", "Div": "div", "Min": "min", "Max": "max"}


class UnsupportedOpError(ValueError):
    """The graph holds an op (or a use of one) that the C generator cannot emit."""


class GraphError(ValueError):
    """The file is not a policy graph this project can use."""


@dataclass(frozen=True)
class Operand:
    """A step input: a dynamic tensor (by name) or a float32 constant (flat, or one value)."""
    tensor: str | None = None
    const: np.ndarray | None = None


@dataclass(frozen=True)
class Step:
    kind: str          # "dense" | "binary" | "unary" | "clip" | "concat" | "slice" | "layer_norm"
    op: str            # dense / add sub mul div min max / UNARY_OPS values / clip / ...
    node: str          # the ONNX node it came from (for comments and errors)
    inputs: tuple[Operand, ...]
    output: str
    params: dict = field(default_factory=dict)


@dataclass
class Program:
    input: str
    output: str
    shapes: dict[str, tuple[int, ...]]
    steps: list[Step]
    metadata: dict[str, str]
    source_sha256: str
    opset: int
    contract: PolicyContract
    dropped_outputs: tuple[str, ...] = ()

    def size(self, name: str) -> int:
        return int(np.prod(self.shapes[name], dtype=np.int64))


def _err(op: str, node: str, why: str) -> UnsupportedOpError:
    return UnsupportedOpError(
        f"unsupported ONNX op {op!r} in node {node!r} ({why}); supported: "
        f"{', '.join(SUPPORTED_OPS)}, and the fused idiom {FUSED_IDIOM}")


def file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def load_model(path) -> onnx.ModelProto:
    """Read the model and its external data (resolved beside the file); check it."""
    path = Path(path)
    if not path.is_file():
        raise GraphError(f"ONNX file {str(path)!r} does not exist")
    try:
        model = onnx.load(str(path), load_external_data=True)
        onnx.checker.check_model(model)
    except Exception as exc:  # onnx raises many types for corrupt or incomplete files
        raise GraphError(f"cannot load ONNX file {str(path)!r}: {exc}") from None
    return model


def _attrs(node) -> dict:
    return {a.name: onnx.helper.get_attribute_value(a) for a in node.attribute}


class _Lowering:
    """One pass over the nodes in graph order; a handler per op type."""

    def __init__(self, model: onnx.ModelProto):
        self.graph = model.graph
        self.consts: dict[str, np.ndarray] = {i.name: numpy_helper.to_array(i)
                                              for i in self.graph.initializer}
        self.alias: dict[str, str] = {}
        self.shapes: dict[str, tuple[int, ...]] = {}
        self.steps: list[Step] = []
        self.node_name = ""
        self.op = ""
        self.static_batch = False   # the input's batch dimension is a fixed 1, not symbolic
        self.uses: dict[str, int] = {}

    # -- helpers -----------------------------------------------------------------------
    def base(self, name: str) -> str:
        while name in self.alias:
            name = self.alias[name]
        return name

    def is_dynamic(self, name: str) -> bool:
        return name in self.shapes

    def const(self, name: str, what: str) -> np.ndarray:
        if name not in self.consts:
            raise _err(self.op, self.node_name, f"{what} must be a constant")
        return self.consts[name]

    def float_const(self, name: str, what: str) -> np.ndarray:
        value = self.const(name, what)
        if value.dtype != F32:
            raise _err(self.op, self.node_name, f"{what} has type {value.dtype}, not float32")
        if not np.all(np.isfinite(value)):
            raise GraphError(f"node {self.node_name!r}: {what} holds non-finite values")
        return value

    def dynamic(self, name: str, what: str = "input") -> tuple[str, tuple[int, ...]]:
        if name not in self.shapes:
            raise _err(self.op, self.node_name, f"{what} {name!r} is not computed from obs")
        return self.base(name), self.shapes[name]

    def emit(self, kind, op, inputs, output, shape, **params):
        self.steps.append(Step(kind, op, self.node_name, tuple(inputs), output, params))
        self.shapes[output] = tuple(int(d) for d in shape)

    def set_alias(self, out: str, src: str, shape) -> None:
        self.alias[out] = self.base(src)
        self.shapes[out] = tuple(int(d) for d in shape)

    # -- constant folding --------------------------------------------------------------
    def fold(self, node, attrs) -> None:
        """Evaluate a node whose inputs are all constants, with the reference kernels."""
        args = [self.consts[i] if i else None for i in node.input]
        op = node.op_type
        if op in UNARY_OPS:
            out = K.unary(UNARY_OPS[op], args[0].astype(F32), _unary_params(op, attrs))
        elif op in BINARY_OPS:
            out = args[0]
            for b in args[1:]:
                a = out
                if a.dtype == F32 or b.dtype == F32:
                    a, b = a.astype(F32), b.astype(F32)
                out = K.BINARY[BINARY_OPS[op]](a, b)
        elif op == "Identity":
            out = args[0]
        elif op == "Cast":
            out = args[0].astype(onnx.helper.tensor_dtype_to_np_dtype(attrs["to"]))
        elif op == "Transpose":
            out = np.transpose(args[0], attrs.get("perm"))
        elif op == "Shape":
            out = np.array(args[0].shape[attrs.get("start", 0):attrs.get("end")], np.int64)
        elif op == "ConstantOfShape":
            fill = numpy_helper.to_array(attrs["value"]) if "value" in attrs else np.zeros(1, F32)
            out = np.full(tuple(int(d) for d in args[0]), fill.reshape(-1)[0], fill.dtype)
        elif op == "Expand":
            out = args[0] * np.ones(tuple(int(d) for d in args[1]), args[0].dtype)
        elif op == "Concat":
            out = np.concatenate(args, axis=attrs["axis"])
        elif op in ("Slice", "Split", "BatchNormalization", "LayerNormalization"):
            raise _err(op, self.node_name, "on constants only (fold it before export)")
        elif op in ("Reshape", "Flatten", "Squeeze", "Unsqueeze"):
            out = self.fold_shape_op(op, args, attrs)
        elif op == "Clip":
            out = args[0]
            lo, hi = (args + [None, None])[1:3]
            out = K.clip(out, F32(-np.inf) if lo is None else lo, F32(np.inf) if hi is None else hi)
        else:  # Gemm, MatMul on constants only
            a, b = args[0].astype(F32), args[1].astype(F32)
            if op == "Gemm":
                a = a.T if attrs.get("transA", 0) else a
                b = b.T if attrs.get("transB", 0) else b
            out = K.dense(a, b)
            if op == "Gemm":
                out = out * F32(attrs.get("alpha", 1.0))
                if len(args) > 2 and args[2] is not None:
                    out = out + args[2].astype(F32) * F32(attrs.get("beta", 1.0))
        self.consts[node.output[0]] = np.asarray(out)

    @staticmethod
    def fold_shape_op(op, args, attrs):
        x = args[0]
        if op == "Reshape":
            return x.reshape(_reshape_target(x.shape, args[1], attrs.get("allowzero", 0)))
        if op == "Flatten":
            axis = attrs.get("axis", 1) % max(x.ndim, 1)
            return x.reshape(int(np.prod(x.shape[:axis])), -1)
        axes = _axes(args, attrs)
        if op == "Squeeze":
            return np.squeeze(x, axis=tuple(axes)) if axes is not None else np.squeeze(x)
        return np.expand_dims(x, axis=tuple(axes))

    # -- op handlers on dynamic tensors -------------------------------------------------
    def lower(self, node) -> None:
        self.node_name, self.op = node.name or node.output[0], node.op_type
        attrs = _attrs(node)
        op = node.op_type
        if op == "Constant":
            self.consts[node.output[0]] = _constant_value(node, attrs)
            return
        if op not in SUPPORTED_OPS and op != "QpSoftplusThreshold":
            raise _err(op, self.node_name, "not in the supported set")
        inputs = [i for i in node.input]
        if not any(i and self.is_dynamic(i) for i in inputs):
            if op == "QpSoftplusThreshold":
                self.consts[node.output[0]] = K.softplusf(self.consts[inputs[0]], attrs["threshold"])
            else:
                self.fold(node, attrs)
            return
        getattr(self, f"lower_{op.lower()}", self.lower_elementwise)(node, attrs)

    def lower_elementwise(self, node, attrs) -> None:
        op, out = node.op_type, node.output[0]
        if op in UNARY_OPS:
            x, shape = self.dynamic(node.input[0])
            self.emit("unary", UNARY_OPS[op], [Operand(tensor=x)], out, shape, threshold=None,
                      **_unary_params(op, attrs))
        elif op == "QpSoftplusThreshold":
            x, shape = self.dynamic(node.input[0])
            self.emit("unary", "softplus", [Operand(tensor=x)], out, shape,
                      threshold=F32(attrs["threshold"]))
        else:
            self.lower_binary(node)

    def lower_binary(self, node) -> None:
        if len(node.input) != 2:   # variadic Min/Max: a chain of two-operand steps
            return self.lower_variadic(node)
        a, b = node.input
        dyn = [n for n in (a, b) if self.is_dynamic(n)]
        shape = self.shapes[dyn[0]]
        if len(dyn) == 2 and self.shapes[a] != self.shapes[b]:
            raise _err(node.op_type, self.node_name,
                       f"broadcast between computed tensors {self.shapes[a]} and {self.shapes[b]}")
        operands = []
        for name in (a, b):
            if self.is_dynamic(name):
                operands.append(Operand(tensor=self.base(name)))
                continue
            c = self.float_const(name, "operand")
            full = (1,) + shape
            try:
                if np.broadcast_shapes(full, c.shape) != full:
                    raise ValueError
            except ValueError:
                raise _err(node.op_type, self.node_name,
                           f"constant of shape {c.shape} would change the shape {full}") from None
            flat = np.broadcast_to(c, full).reshape(-1).astype(F32)
            operands.append(Operand(const=flat[:1] if np.all(flat.view(np.uint32) == flat.view(np.uint32)[0]) else flat))
        self.emit("binary", BINARY_OPS[node.op_type], operands, node.output[0], shape)

    def lower_variadic(self, node) -> None:
        if len(node.input) == 1:
            _, shape = self.dynamic(node.input[0])
            return self.set_alias(node.output[0], node.input[0], shape)
        acc = node.input[0]
        for i, name in enumerate(node.input[1:], 1):
            out = node.output[0] if i == len(node.input) - 1 else f"{node.output[0]}#{i}"
            self.lower_binary(onnx.helper.make_node(node.op_type, [acc, name], [out]))
            acc = out

    def lower_min(self, node, attrs) -> None:
        self.lower_binary(node)

    lower_max = lower_min

    def lower_clip(self, node, attrs) -> None:
        x, shape = self.dynamic(node.input[0])
        bounds = []
        for pos, key, default in ((1, "min", -np.inf), (2, "max", np.inf)):
            name = node.input[pos] if len(node.input) > pos else ""
            if name:
                value = self.float_const(name, f"Clip {key}")
                if value.size != 1:
                    raise _err("Clip", self.node_name, f"{key} is not a scalar")
                bounds.append(F32(value.reshape(-1)[0]))
            else:
                bounds.append(F32(attrs.get(key, default)))
        lo, hi = bounds
        self.emit("clip", "clip", [Operand(tensor=x)], node.output[0], shape, lo=lo, hi=hi)

    def lower_gemm(self, node, attrs) -> None:
        if attrs.get("transA", 0):
            raise _err("Gemm", self.node_name, "transA=1 on a computed tensor")
        x, shape = self.dynamic(node.input[0], "A")
        b = self.float_const(node.input[1], "B")
        w_t = np.ascontiguousarray(b.T if attrs.get("transB", 0) else b)
        self.dense(node, x, shape, w_t, float(attrs.get("alpha", 1.0)),
                   node.input[2] if len(node.input) > 2 and node.input[2] else None,
                   float(attrs.get("beta", 1.0)))

    def lower_matmul(self, node, attrs) -> None:
        x, shape = self.dynamic(node.input[0], "A")
        w = self.float_const(node.input[1], "B")
        if w.ndim != 2:
            raise _err("MatMul", self.node_name, f"B has rank {w.ndim}, not 2")
        self.dense(node, x, shape, np.ascontiguousarray(w), 1.0, None, 1.0)

    def dense(self, node, x, shape, w_t, alpha, c_name, beta) -> None:
        if len(shape) != 1 or w_t.ndim != 2 or w_t.shape[0] != shape[0]:
            raise _err(node.op_type, self.node_name,
                       f"input shape {shape} does not match weights {w_t.shape}")
        n_out = w_t.shape[1]
        bias = None
        if c_name is not None:
            c = self.float_const(c_name, "C")
            try:
                bias = np.broadcast_to(c, (1, n_out)).reshape(n_out).astype(F32)
            except ValueError:
                raise _err(node.op_type, self.node_name, f"C of shape {c.shape}") from None
            if beta != 1.0:
                bias = bias * F32(beta)
        out = node.output[0]
        if alpha == 1.0:
            self.emit("dense", "dense", [Operand(tensor=x)], out, (n_out,), w_t=w_t.astype(F32),
                      bias=bias)
            return
        self.emit("dense", "dense", [Operand(tensor=x)], out + "#acc", (n_out,),
                  w_t=w_t.astype(F32), bias=None)
        scaled = out if bias is None else out + "#scaled"
        self.emit("binary", "mul", [Operand(tensor=out + "#acc"),
                                    Operand(const=np.array([alpha], F32))], scaled, (n_out,))
        if bias is not None:
            self.emit("binary", "add", [Operand(tensor=scaled), Operand(const=bias)], out, (n_out,))

    def lower_identity(self, node, attrs) -> None:
        x, shape = self.dynamic(node.input[0])
        self.set_alias(node.output[0], node.input[0], shape)

    def lower_flatten(self, node, attrs) -> None:
        _, shape = self.dynamic(node.input[0])
        if attrs.get("axis", 1) % (len(shape) + 1) != 1:
            raise _err("Flatten", self.node_name, "axis other than 1 merges the batch dimension")
        self.set_alias(node.output[0], node.input[0], (int(np.prod(shape)),))

    def lower_reshape(self, node, attrs) -> None:
        _, shape = self.dynamic(node.input[0])
        target = self.const(node.input[1], "shape")
        probes = (1,) if self.static_batch else (2, 3)
        outs = [_reshape_target((n,) + shape, target, attrs.get("allowzero", 0)) for n in probes]
        if any(o[0] != n or o[1:] != outs[0][1:] for o, n in zip(outs, probes)):
            raise _err("Reshape", self.node_name, f"target {target.tolist()} does not keep the batch first")
        self.set_alias(node.output[0], node.input[0], outs[0][1:])

    def lower_squeeze(self, node, attrs) -> None:
        self.squeeze_like(node, attrs, squeeze=True)

    def lower_unsqueeze(self, node, attrs) -> None:
        self.squeeze_like(node, attrs, squeeze=False)

    def squeeze_like(self, node, attrs, squeeze: bool) -> None:
        _, shape = self.dynamic(node.input[0])
        args = [None] + [self.const(i, "axes") if i else None for i in node.input[1:]]
        axes = _axes(args, attrs)
        if axes is None:
            raise _err(node.op_type, self.node_name, "axes must be given")
        probe = np.zeros((2,) + shape)
        rank = probe.ndim - 1 + (0 if squeeze else len(axes))
        axes = [int(a) % (rank + 1) for a in axes]
        if 0 in axes:
            raise _err(node.op_type, self.node_name, "axes include the batch dimension")
        try:
            out = np.squeeze(probe, tuple(axes)) if squeeze else np.expand_dims(probe, tuple(axes))
        except ValueError as exc:
            raise _err(node.op_type, self.node_name, str(exc)) from None
        self.set_alias(node.output[0], node.input[0], out.shape[1:])

    # -- shape-only ops on computed tensors ------------------------------------------------
    def lower_cast(self, node, attrs) -> None:
        x, shape = self.dynamic(node.input[0])
        if attrs["to"] != onnx.TensorProto.FLOAT:
            raise _err("Cast", self.node_name, f"cast of {node.input[0]!r} to "
                       f"{onnx.TensorProto.DataType.Name(attrs['to'])}; only float32 tensors")
        self.set_alias(node.output[0], node.input[0], shape)

    def lower_transpose(self, node, attrs) -> None:
        _, shape = self.dynamic(node.input[0])
        perm = list(attrs.get("perm", range(len(shape), -1, -1)))
        if perm != list(range(len(shape) + 1)):
            raise _err("Transpose", self.node_name, f"perm {perm} moves data of a computed "
                       "tensor (Transpose of an initializer is folded)")
        self.set_alias(node.output[0], node.input[0], shape)

    def lower_shape(self, node, attrs) -> None:
        _, shape = self.dynamic(node.input[0])
        if not self.static_batch:
            raise _err("Shape", self.node_name, "shape of a computed tensor with a symbolic batch")
        full = (1,) + shape
        self.consts[node.output[0]] = np.array(full[attrs.get("start", 0):attrs.get("end")],
                                               np.int64)

    def lower_expand(self, node, attrs) -> None:
        _, shape = self.dynamic(node.input[0])
        target = tuple(int(d) for d in self.const(node.input[1], "shape"))
        full = (1 if self.static_batch else 2,) + shape
        try:
            same = np.broadcast_shapes(full, target) == full
        except ValueError:
            same = False
        if not same:
            raise _err("Expand", self.node_name, f"expanding {shape} to {target} copies data")
        self.set_alias(node.output[0], node.input[0], shape)

    # -- data movement: static slices of the last axis -------------------------------------
    def last_axis(self, shape, axis, what: str) -> int:
        if len(shape) != 1 or axis not in (1, -1):
            raise _err(self.op, self.node_name, f"{what} along axis {axis} of a tensor of "
                       f"shape {('N',) + shape}; only the feature axis of [N, D] tensors")
        return shape[0]

    def lower_concat(self, node, attrs) -> None:
        operands, total = [], 0
        for name in node.input:
            if self.is_dynamic(name):
                x, shape = self.dynamic(name)
                total += self.last_axis(shape, attrs["axis"], "Concat")
                operands.append(Operand(tensor=x))
            else:
                c = self.float_const(name, "Concat operand")
                if c.ndim != 2 or c.shape[0] != 1 or not self.static_batch:
                    raise _err("Concat", self.node_name, f"constant of shape {c.shape}")
                total += c.shape[1]
                operands.append(Operand(const=c.reshape(-1).astype(F32)))
        self.emit("concat", "concat", operands, node.output[0], (total,))

    def lower_slice(self, node, attrs) -> None:
        x, shape = self.dynamic(node.input[0])
        args = [self.const(i, "Slice bound").reshape(-1) if i else None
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
            raise _err("Slice", self.node_name, "slices the batch dimension")
        self.slice_step(x, shape, picked[0], node.output[0])

    def slice_step(self, x, shape, picked: np.ndarray, out: str) -> None:
        """A static selection of a computed tensor's elements as one strided copy."""
        flat = picked.reshape(-1)
        stride = int(flat[1] - flat[0]) if flat.size > 1 else 1
        if flat.size == 0 or np.any(flat != flat[0] + stride * np.arange(flat.size)):
            raise _err(self.op, self.node_name, f"selection of {shape} is not one strided run")
        self.emit("slice", "slice", [Operand(tensor=x)], out, picked.shape, start=int(flat[0]),
                  stride=stride, count=int(flat.size))

    def lower_split(self, node, attrs) -> None:
        x, shape = self.dynamic(node.input[0])
        axis = attrs.get("axis", 0)
        n = self.last_axis(shape, axis, "Split")
        if len(node.input) > 1 and node.input[1]:
            sizes = [int(v) for v in self.const(node.input[1], "split")]
        elif "split" in attrs:
            sizes = list(attrs["split"])
        else:
            parts = attrs.get("num_outputs", len(node.output))
            chunk = -(-n // parts)
            sizes = [min(chunk, n - i * chunk) for i in range(parts)]
        if sum(sizes) != n or len(sizes) != len(node.output):
            raise _err("Split", self.node_name, f"sizes {sizes} of {n} features")
        start = 0
        for size, out in zip(sizes, node.output):
            if out:
                self.slice_step(x, shape, np.arange(start, start + size), out)
            start += size

    # -- normalisation ------------------------------------------------------------------------
    def lower_batchnormalization(self, node, attrs) -> None:
        """y = x * s + t per channel (axis 1), s = scale / sqrt(var + eps), t = B - mean * s;
        folded into the weights of a preceding Gemm/MatMul that only feeds it."""
        if len([o for o in node.output if o]) != 1 or attrs.get("training_mode", 0):
            raise _err("BatchNormalization", self.node_name, "training mode (running statistics)")
        x, shape = self.dynamic(node.input[0])
        scale, bias, mean, var = (self.float_const(i, "BatchNormalization parameter")
                                  for i in node.input[1:5])
        eps = F32(attrs.get("epsilon", 1e-5))
        s = (scale / np.sqrt(var + eps)).astype(F32)
        t = (bias - mean * s).astype(F32)
        prev = self.steps[-1] if self.steps else None
        if (prev is not None and prev.kind == "dense" and prev.output == x
                and self.uses.get(node.input[0]) == 1 and self.uses.get(x, 1) == 1
                and len(shape) == 1):
            b = prev.params["bias"]
            bias = ((ZERO if b is None else b) * s + t).astype(F32)
            w_t = (prev.params["w_t"] * s).astype(F32)
            self.steps[-1] = Step("dense", "dense", f"{prev.node} + {self.node_name}", prev.inputs,
                                  node.output[0], {"w_t": w_t, "bias": bias})
            self.shapes[node.output[0]] = shape
            return
        per_channel = (shape[0],) + (1,) * (len(shape) - 1)
        mul = node.output[0] + "#scaled"
        for what, c in (("s", s), ("t", t)):
            self.consts[f"{node.output[0]}#{what}"] = c.reshape(per_channel)
        make = onnx.helper.make_node
        self.lower_binary(make("Mul", [node.input[0], node.output[0] + "#s"], [mul]))
        self.lower_binary(make("Add", [mul, node.output[0] + "#t"], [node.output[0]]))

    def lower_layernormalization(self, node, attrs) -> None:
        if len([o for o in node.output if o]) != 1:
            raise _err("LayerNormalization", self.node_name, "Mean/InvStdDev outputs are used")
        x, shape = self.dynamic(node.input[0])
        axis = attrs.get("axis", -1) % (len(shape) + 1)
        if axis != len(shape):
            raise _err("LayerNormalization", self.node_name, f"axis {attrs.get('axis')}; only the "
                       "last axis")
        n = shape[-1]
        gamma = self.float_const(node.input[1], "Scale")
        beta = (self.float_const(node.input[2], "B") if len(node.input) > 2 and node.input[2]
                else None)
        params = {}
        for key, c in (("gamma", gamma), ("beta", beta)):
            if c is not None:
                try:
                    params[key] = np.broadcast_to(c, (n,)).astype(F32)
                except ValueError:
                    raise _err("LayerNormalization", self.node_name,
                               f"{key} of shape {c.shape}") from None
            else:
                params[key] = None
        self.emit("layer_norm", "layer_norm", [Operand(tensor=x)], node.output[0], shape,
                  cols=n, eps=F32(attrs.get("epsilon", 1e-5)), **params)


def _unary_params(op: str, attrs) -> dict:
    name = UNARY_OPS[op]
    return {k: F32(attrs.get(k, v)) for k, v in UNARY_PARAMS[name].items()}


def _constant_value(node, attrs) -> np.ndarray:
    if "value" in attrs:
        return numpy_helper.to_array(attrs["value"])
    for key, dtype in (("value_float", F32), ("value_floats", F32), ("value_int", np.int64),
                       ("value_ints", np.int64)):
        if key in attrs:
            return np.asarray(attrs[key], dtype=dtype)
    raise _err("Constant", node.name, f"attributes {sorted(attrs)}")


def _axes(args, attrs):
    if len(args) > 1 and args[1] is not None:
        return [int(a) for a in np.asarray(args[1]).reshape(-1)]
    return list(attrs["axes"]) if "axes" in attrs else None


def _reshape_target(in_shape, target, allowzero) -> tuple[int, ...]:
    dims = [int(d) for d in np.asarray(target).reshape(-1)]
    if not allowzero:
        dims = [in_shape[i] if d == 0 else d for i, d in enumerate(dims)]
    return tuple(np.zeros(in_shape).reshape(dims).shape)


def _fuse_softplus_threshold(graph) -> list:
    """Replace Where(Greater(x, t), x, Softplus(x)) by one thresholded-softplus node."""
    producer = {o: n for n in graph.node for o in n.output}
    inits = {i.name: i for i in graph.initializer}
    consts = {n.output[0]: n for n in graph.node if n.op_type == "Constant"}
    nodes = []
    for n in graph.node:
        if n.op_type == "Where" and len(n.input) == 3:
            cond, x, other = (producer.get(n.input[0]), n.input[1], producer.get(n.input[2]))
            if (cond is not None and other is not None and cond.op_type == "Greater"
                    and other.op_type == "Softplus" and cond.input[0] == x
                    and other.input[0] == x):
                t_name = cond.input[1]
                t = (numpy_helper.to_array(inits[t_name]) if t_name in inits else
                     _constant_value(consts[t_name], _attrs(consts[t_name])) if t_name in consts
                     else None)
                if t is not None and t.size == 1:
                    nodes.append(onnx.helper.make_node(
                        "QpSoftplusThreshold", [x], [n.output[0]], name=n.name,
                        threshold=float(np.asarray(t, F32).reshape(-1)[0])))
                    continue
        nodes.append(n)
    return nodes


def _live_nodes(nodes, outputs) -> list:
    """Drop nodes the graph outputs do not depend on (e.g. a fused idiom's leftovers)."""
    needed, keep = set(outputs), []
    for n in reversed(nodes):
        if any(o in needed for o in n.output):
            keep.append(n)
            needed.update(i for i in n.input if i)
    return keep[::-1]


def _dims(value) -> list:
    return [d.dim_value if d.HasField("dim_value") else (d.dim_param or None)
            for d in value.type.tensor_type.shape.dim]


def _needed_steps(steps: list[Step], final: str) -> list[Step]:
    """Drop steps the policy output does not read (the unused parts of a Split)."""
    needed, keep = {final}, []
    for step in reversed(steps):
        if step.output in needed:
            keep.append(step)
            needed.update(o.tensor for o in step.inputs if o.tensor is not None)
    return keep[::-1]


def _check_io(graph) -> tuple[str, int, bool, str, tuple[str, ...]]:
    """(input name, its width, batch fixed at 1?, policy output name, dropped outputs)."""
    inputs = [i for i in graph.input if i.name not in {t.name for t in graph.initializer}]
    if len(inputs) != 1:
        raise GraphError(f"the policy graph must have one input, found {len(inputs)} "
                         f"({', '.join(repr(i.name) for i in inputs)}); supported: one "
                         "float32[N, D] observation")
    if not graph.output:
        raise GraphError("the policy graph has no output")
    value = inputs[0]
    dims, elem = _dims(value), value.type.tensor_type.elem_type
    if elem != onnx.TensorProto.FLOAT:
        raise GraphError(f"graph input {value.name!r} is "
                         f"{onnx.TensorProto.DataType.Name(elem)}; supported: float32[N, D]")
    if len(dims) != 2:
        raise GraphError(f"graph input {value.name!r} has shape {dims}; supported: float32[N, D]")
    if not isinstance(dims[1], int) or dims[1] < 1:
        raise GraphError(f"graph input {value.name!r} has a dynamic dimension {dims[1]!r} at "
                         "position 1; only the batch (first) dimension may be dynamic")
    if isinstance(dims[0], int) and dims[0] not in (0, 1):
        raise GraphError(f"graph input {value.name!r} has a fixed batch of {dims[0]}; "
                         "supported: a symbolic batch or 1")
    out = graph.output[0]
    if out.type.tensor_type.elem_type != onnx.TensorProto.FLOAT:
        raise GraphError(f"graph output {out.name!r} is not float32")
    return (value.name, dims[1], dims[0] == 1, out.name,
            tuple(o.name for o in graph.output[1:]))


def metadata_airframe(metadata: dict):
    """The airframe our metadata names (files made before airframes name none: the default),
    by name and digest; the contract hash is then checked against them."""
    name = metadata.get("airframe")
    if name is None:
        return None
    if name in SHIPPED and shipped_airframe(name).digest() == metadata.get("airframe_digest"):
        return shipped_airframe(name)
    return AirframeId(name, str(metadata.get("airframe_digest")))


def _resolve_contract(metadata, n_in, n_out, declared: PolicyContract | None):
    """Quadpilot metadata is checked (hash and sizes); a declared file then describes the I/O;
    without either, the generic contract."""
    contract = generic_contract(n_in, n_out)
    if META_CONTRACT_HASH in metadata:
        airframe = metadata_airframe(metadata)
        layout = check_contract(metadata[META_CONTRACT_HASH], "ONNX file", airframe=airframe)
        contract = own_contract(layout, airframe)
        check_fits(contract, n_in, n_out)
    contract = declared or contract
    check_fits(contract, n_in, n_out)
    return contract


def _mapping_steps(contract: PolicyContract, out: str) -> list[Step]:
    """The contract's output mapping as the program's last steps."""
    m = contract.mapping
    if m.kind == "raw":
        return []
    steps, x = [], out
    if m.kind == "affine":
        for op, value, name in (("mul", m.scale, "#scaled"), ("add", m.offset, "#shifted")):
            steps.append(Step("binary", op, "output mapping", (Operand(tensor=x),
                              Operand(const=np.array([value], F32))), out + name))
            x = out + name
    lo, hi = m.bounds()
    steps.append(Step("clip", "clip", "output mapping", (Operand(tensor=x),), out + "#command",
                      {"lo": F32(lo), "hi": F32(hi)}))
    return steps


def lower_model(model: onnx.ModelProto, source_sha256: str,
                contract: PolicyContract | None = None) -> Program:
    metadata = {p.key: p.value for p in model.metadata_props}
    opset = max((o.version for o in model.opset_import if o.domain in ("", "ai.onnx")), default=0)
    in_name, n_in, static_batch, out_name, dropped = _check_io(model.graph)
    low = _Lowering(model)
    low.shapes[in_name] = (n_in,)
    low.static_batch = static_batch
    nodes = _live_nodes(_fuse_softplus_threshold(model.graph), [out_name])
    for n in nodes:
        for i in n.input:
            low.uses[i] = low.uses.get(i, 0) + 1
    for node in nodes:
        low.lower(node)
    if not low.is_dynamic(out_name) or low.base(out_name) == in_name:
        raise GraphError(f"graph output {out_name!r} is not computed from the input")
    base_out = low.base(out_name)
    shapes = dict(low.shapes)
    shapes[base_out] = low.shapes[out_name]
    n_out = int(np.prod(shapes[base_out]))
    contract = _resolve_contract(metadata, n_in, n_out, contract)
    mapping = _mapping_steps(contract, base_out)
    for step in mapping:
        shapes[step.output] = (n_out,)
    final = mapping[-1].output if mapping else base_out
    steps = _needed_steps(low.steps + mapping, final)
    return Program(in_name, final, shapes, steps, metadata, source_sha256, opset, contract,
                   dropped)


def load_program(path, contract: PolicyContract | None = None) -> Program:
    """The lowered program of an ONNX policy file (with external data)."""
    path = Path(path)
    model = load_model(path)
    return lower_model(model, file_digest(path), contract)
