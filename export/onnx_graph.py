"""Load an ONNX policy graph and lower it to a short list of float32 steps.

The steps (`Program`, typed dataclasses of export/ops/) are what both the numpy reference
(reference.py) and the C generator (codegen/) execute, so the two cannot drift apart. This
module is the pass over the graph; each op's lowering and folding live in its module of
export/ops/ (ops.LOWER, ops.FOLD). Lowering folds initializers and constant subgraphs, turns
the static-shape ops (Identity, Flatten, Reshape, Squeeze, Unsqueeze) into aliases of flat
buffers, fuses torch's thresholded softplus idiom Where(Greater(x, t), x, Softplus(x)),
drops nodes the output does not need, and refuses anything else with one error that names
the op, the node and the supported set.

Any sizes: the graph's one input is float32[batch, N_in] (batch symbolic or 1) and its
first output float32[batch, N_out] (further outputs, such as SB3's value and log-prob, are
not part of the policy and are dropped). The policy's I/O contract comes from quadpilot
metadata (hash checked), a declared contract file, or the generic obs[N_in] -> act[N_out]
(policy_contract.py); its output mapping becomes the program's last steps.

Tensors that depend on the input have a batch dimension first; `Program.shapes` holds their
shape without it. Weights loaded from ONNX external data (the dynamo exporter's
.onnx.data file) are read by onnx.load from the model's folder. Every constant is sized
before numpy allocates it (quadpilot.base.budget), and the file's opset must be a tested one
(onnx_options.FILE_OPSETS).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnx
from onnx import numpy_helper

from quadpilot.base.artifacts import file_sha256
from quadpilot.base.budget import (activation_limit, budget_bytes, check_bytes, check_elements,
                                   elements_limit)
from quadpilot.export import ops
from quadpilot.export.onnx_options import FILE_OPSETS
from quadpilot.export.ops.binary import BY_ONNX as BINARY_OPS
from quadpilot.export.ops.binary import BinaryFn, scalar
from quadpilot.export.ops.clip import clip
from quadpilot.export.ops.step import Step, node_attrs
from quadpilot.export.ops.unary import FUSED_IDIOM, fuse_softplus_threshold
from quadpilot.export.policy_contract import (PolicyContract, check_fits, generic_contract,
                                              own_contract)
from quadpilot.sim.airframe import SHIPPED, AirframeId, shipped_airframe
from quadpilot.sim.contract import check_contract

F32 = np.float32
SUPPORTED_OPS = ops.SUPPORTED_OPS
META_CONTRACT_HASH = "contract_hash"


class UnsupportedOpError(ValueError):
    """The graph holds an op (or a use of one) that the C generator cannot emit."""


class GraphError(ValueError):
    """The file is not a policy graph this project can use."""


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


class Lowering:
    """One pass over the nodes in graph order; each op's handlers are in export/ops/."""

    def __init__(self, model: onnx.ModelProto):
        self.graph = model.graph
        self.alias: dict[str, str] = {}
        self.shapes: dict[str, tuple[int, ...]] = {}
        self.steps: list[Step] = []
        self.node_name = ""
        self.op = ""
        self.static_batch = False   # the input's batch dimension is a fixed 1, not symbolic
        self.uses: dict[str, int] = {}
        self.budget, self.const_bytes = budget_bytes(), 0
        self.consts: dict[str, np.ndarray] = {}
        for init in self.graph.initializer:
            self.node_name = f"initializer {init.name!r}"
            self.consts[init.name] = self.tensor_array(init, "its data")

    # -- what the op handlers use ---------------------------------------------------------
    def refuse(self, why: str, op: str | None = None) -> UnsupportedOpError:
        """The error naming the op (default: the node's), the node and the supported set."""
        return _err(op or self.op, self.node_name, why)

    def base(self, name: str) -> str:
        while name in self.alias:
            name = self.alias[name]
        return name

    def is_dynamic(self, name: str) -> bool:
        return name in self.shapes

    def const(self, name: str, what: str) -> np.ndarray:
        if name not in self.consts:
            raise self.refuse(f"{what} must be a constant")
        return self.consts[name]

    def float_const(self, name: str, what: str) -> np.ndarray:
        value = self.const(name, what)
        if value.dtype != F32:
            raise self.refuse(f"{what} has type {value.dtype}, not float32")
        if not np.all(np.isfinite(value)):
            raise GraphError(f"node {self.node_name!r}: {what} holds non-finite values")
        return value

    def dynamic(self, name: str, what: str = "input") -> tuple[str, tuple[int, ...]]:
        if name not in self.shapes:
            raise self.refuse(f"{what} {name!r} is not computed from obs")
        return self.base(name), self.shapes[name]

    def emit(self, step: Step, shape) -> None:
        self.steps.append(step)
        self.shapes[step.output] = self.computed_shape(shape)

    def set_alias(self, out: str, src: str, shape) -> None:
        self.alias[out] = self.base(src)
        self.shapes[out] = self.computed_shape(shape)

    def computed_shape(self, shape) -> tuple[int, ...]:
        shape = tuple(int(d) for d in shape)
        check_elements(f"node {self.node_name!r}: a tensor computed from the input",
                       math.prod(shape), activation_limit(self.budget))
        return shape

    # -- the memory budget: sizes checked before numpy allocates -----------------------
    def reserve(self, shape, itemsize: int, what: str) -> None:
        """Count a constant of `shape` against the budget before it is made."""
        dims = [int(d) for d in shape]
        if any(d < 0 for d in dims):
            raise GraphError(f"node {self.node_name!r}: {what} has a negative dimension {dims}")
        n = math.prod(dims)
        where = f"node {self.node_name!r}: {what}"
        check_elements(where, n, elements_limit(self.budget))
        check_bytes(f"the ONNX graph's constants (at {where})", self.const_bytes + n * itemsize,
                    self.budget)
        self.const_bytes += n * itemsize

    def tensor_array(self, tensor, what: str) -> np.ndarray:
        """A TensorProto as numpy, its declared size checked first."""
        try:
            itemsize = np.dtype(onnx.helper.tensor_dtype_to_np_dtype(tensor.data_type)).itemsize
        except (KeyError, TypeError, ValueError):
            raise GraphError(f"{what} has data type {tensor.data_type}, not a numeric "
                             "one") from None
        self.reserve(tensor.dims, itemsize, what)
        try:
            return numpy_helper.to_array(tensor)
        except (ValueError, TypeError) as exc:
            raise GraphError(f"{what} does not hold the data its shape declares "
                             f"({exc})") from None

    def broadcast_shape(self, shapes) -> tuple[int, ...]:
        try:
            return np.broadcast_shapes(*shapes)
        except ValueError:
            raise self.refuse(f"shapes {list(shapes)} do not broadcast") from None

    # -- the pass -------------------------------------------------------------------------
    def lower(self, node) -> None:
        self.node_name, self.op = node.name or node.output[0], node.op_type
        attrs = node_attrs(node)
        op = node.op_type
        if node.domain not in ("", "ai.onnx"):
            raise _err(f"{node.domain}.{op}", self.node_name, "not in the default ONNX domain")
        if op not in ops.LOWER and op not in ops.FOLD:
            raise self.refuse("not in the supported set")
        if not any(i and self.is_dynamic(i) for i in node.input):
            self.fold(node, attrs)
        elif op in ops.LOWER:
            ops.LOWER[op](self, node, attrs)
        else:
            raise self.refuse("on constants only (fold it before export)")

    def fold(self, node, attrs) -> None:
        """Evaluate a node whose inputs are all constants, with the reference kernels."""
        if node.op_type not in ops.FOLD:
            raise self.refuse("on constants only (fold it before export)")
        args = [self.consts[i] if i else None for i in node.input]
        self.reserve_fold(node.op_type, args, attrs)
        self.consts[node.output[0]] = np.asarray(ops.FOLD[node.op_type](self, args, attrs))

    def reserve_fold(self, op, args, attrs) -> None:
        """Size a folded node's result (and the dense product's temporary) before it is made."""
        present = [a for a in args if a is not None]
        if op in ("Identity", "Shape", "Reshape", "Flatten", "Squeeze", "Unsqueeze"):
            return   # a view of its input, or a handful of integers
        if op in ("ConstantOfShape", "Expand"):
            target = present[-1].reshape(-1)
            if target.dtype.kind not in "iu":
                raise GraphError(f"node {self.node_name!r}: {op} shape is {target.dtype}, "
                                 "not integers")
            shape = tuple(int(d) for d in target)
            if op == "Expand":
                shape = self.broadcast_shape([present[0].shape, shape])
            self.reserve(shape, 8, f"{op} result")
        elif op == "Concat":
            self.reserve((sum(a.size for a in present),), 8, "Concat result")
        elif op in ("Gemm", "MatMul"):
            if len(present) < 2 or present[0].ndim != 2 or present[1].ndim != 2:
                raise self.refuse("on constants of rank other than 2")
            (m, k), n = present[0].shape, present[1].shape[1 - attrs.get("transB", 0)]
            check_elements(f"node {self.node_name!r}: the {op} product", m * k * n,
                           elements_limit(self.budget))
            self.reserve((m, n), 4, f"{op} result")
        elif op in BINARY_OPS:
            self.reserve(self.broadcast_shape([a.shape for a in present]), 8, f"{op} result")
        elif present:
            itemsize = 8 if op == "Cast" else max(4, present[0].itemsize)
            self.reserve(present[0].shape, itemsize, f"{op} result")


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
        for fn, value, name in ((BinaryFn.MUL, m.scale, "#scaled"),
                                (BinaryFn.ADD, m.offset, "#shifted")):
            steps.append(scalar(fn, "output mapping", x, value, out + name))
            x = out + name
    lo, hi = m.bounds()
    steps.append(clip("output mapping", x, out + "#command", lo, hi))
    return steps


def lower_model(model: onnx.ModelProto, source_sha256: str,
                contract: PolicyContract | None = None) -> Program:
    metadata = {p.key: p.value for p in model.metadata_props}
    opset = max((o.version for o in model.opset_import if o.domain in ("", "ai.onnx")), default=0)
    if opset not in FILE_OPSETS:
        raise GraphError(f"the ONNX file imports opset {opset}; supported (tested): "
                         f"{FILE_OPSETS[0]} to {FILE_OPSETS[-1]}")
    in_name, n_in, static_batch, out_name, dropped = _check_io(model.graph)
    low = Lowering(model)
    low.node_name = f"graph input {in_name!r}"
    low.shapes[in_name] = low.computed_shape((n_in,))
    low.static_batch = static_batch
    nodes = _live_nodes(fuse_softplus_threshold(model.graph), [out_name])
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
    return lower_model(model, file_sha256(path), contract)
