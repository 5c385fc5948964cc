"""Load an ONNX policy graph and lower it to a short list of float32 steps.

The steps (`Program`) are what both the numpy reference (reference.py) and the C generator
(codegen/) execute, so the two cannot drift apart. Lowering folds initializers and constant
subgraphs, turns the static-shape ops (Identity, Flatten, Reshape, Squeeze, Unsqueeze) into
aliases of flat buffers, fuses torch's thresholded softplus idiom
Where(Greater(x, t), x, Softplus(x)), drops nodes the output does not need, and refuses
anything else with one error that names the op, the node and the supported set.

Tensors that depend on the input have a dynamic batch dimension first; `Program.shapes`
holds their shape without it. Weights loaded from ONNX external data (the dynamo exporter's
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
from quadpilot.sim.contract import ACT_DIM, check_contract, obs_dim

F32 = np.float32
SUPPORTED_OPS = ("Gemm", "MatMul", "Add", "Sub", "Mul", "Div", "Tanh", "Relu", "Sigmoid",
                 "Softplus", "Exp", "Clip", "Identity", "Constant", "Flatten", "Reshape",
                 "Squeeze", "Unsqueeze")
FUSED_IDIOM = "Where(Greater(x, t), x, Softplus(x))"
META_CONTRACT_HASH = "contract_hash"
UNARY_OPS = {"Tanh": "tanh", "Relu": "relu", "Sigmoid": "sigmoid", "Softplus": "softplus",
             "Exp": "exp"}
BINARY_OPS = {"Add": "add", "Sub": "sub", "Mul": "mul", "Div": "div"}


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
    kind: str          # "dense" | "binary" | "unary" | "clip"
    op: str            # dense / add sub mul div / tanh relu sigmoid softplus exp / clip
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
    layout: str = "base"   # observation layout of sim/contract.py (from the contract hash)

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
            fn = {"tanh": K.tanhf, "relu": K.relu, "sigmoid": K.sigmoidf,
                  "softplus": K.softplusf, "exp": K.expf}[UNARY_OPS[op]]
            out = fn(args[0])
        elif op in BINARY_OPS:
            a, b = args
            if a.dtype == F32 or b.dtype == F32:
                a, b = a.astype(F32), b.astype(F32)
            out = {"add": np.add, "sub": np.subtract, "mul": np.multiply,
                   "div": np.divide}[BINARY_OPS[op]](a, b)
        elif op in ("Identity",):
            out = args[0]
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
            self.emit("unary", UNARY_OPS[op], [Operand(tensor=x)], out, shape, threshold=None)
        elif op == "QpSoftplusThreshold":
            x, shape = self.dynamic(node.input[0])
            self.emit("unary", "softplus", [Operand(tensor=x)], out, shape,
                      threshold=F32(attrs["threshold"]))
        else:
            self.lower_binary(node)

    def lower_binary(self, node) -> None:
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
        outs = [_reshape_target((n,) + shape, target, attrs.get("allowzero", 0)) for n in (2, 3)]
        if outs[0][0] != 2 or outs[1][0] != 3 or outs[0][1:] != outs[1][1:]:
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


def _check_io(graph, n_obs: int) -> tuple[str, str]:
    inputs = [i for i in graph.input if i.name not in {t.name for t in graph.initializer}]
    if len(inputs) != 1 or len(graph.output) != 1:
        raise GraphError(f"the policy graph must have one input and one output, found "
                         f"{len(inputs)} and {len(graph.output)}")
    for value, dim, what in ((inputs[0], n_obs, "input"), (graph.output[0], ACT_DIM, "output")):
        t = value.type.tensor_type
        dims = [d.dim_value if d.HasField("dim_value") else None for d in t.shape.dim]
        if t.elem_type != onnx.TensorProto.FLOAT or len(dims) != 2 or dims[1] != dim:
            raise GraphError(f"graph {what} {value.name!r} must be float32[N, {dim}], found "
                             f"type {t.elem_type} shape {dims}")
    return inputs[0].name, graph.output[0].name


def lower_model(model: onnx.ModelProto, source_sha256: str) -> Program:
    metadata = {p.key: p.value for p in model.metadata_props}
    if META_CONTRACT_HASH not in metadata:
        raise GraphError("the ONNX file has no quadpilot contract_hash metadata; export it with "
                         "`quadpilot export onnx`")
    layout = check_contract(metadata[META_CONTRACT_HASH], "ONNX file")
    opset = max((o.version for o in model.opset_import if o.domain in ("", "ai.onnx")), default=0)
    in_name, out_name = _check_io(model.graph, obs_dim(layout))
    low = _Lowering(model)
    low.shapes[in_name] = (obs_dim(layout),)
    for node in _live_nodes(_fuse_softplus_threshold(model.graph), [out_name]):
        low.lower(node)
    if not low.is_dynamic(out_name) or low.base(out_name) == in_name:
        raise GraphError(f"graph output {out_name!r} is not computed from the input")
    base_out = low.base(out_name)
    shapes = dict(low.shapes)
    shapes[base_out] = low.shapes[out_name]
    if int(np.prod(shapes[base_out])) != ACT_DIM:
        raise GraphError(f"graph output has {int(np.prod(shapes[base_out]))} values, not {ACT_DIM}")
    return Program(in_name, base_out, shapes, low.steps, metadata, source_sha256, opset, layout)


def load_program(path) -> Program:
    """The lowered program of an ONNX policy file (with external data)."""
    path = Path(path)
    model = load_model(path)
    return lower_model(model, file_digest(path))

