"""The unary kernels: Tanh, Relu, LeakyRelu, Elu, Selu, HardSigmoid, HardSwish, Sigmoid,
Softplus (optionally thresholded: torch's Where(Greater(x, t), x, Softplus(x)), fused before
lowering), Exp, Neg, Abs; one C file each, float32 attributes passed as hexadecimal literals
in the ONNX attribute order."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Callable

import numpy as np
import onnx
from onnx import numpy_helper

from quadpilot.export.codegen.c_format import hex_float
from quadpilot.export.mirror import kernels as K
from quadpilot.export.ops.shape import literal
from quadpilot.export.ops.step import F32, Operand, Step, Value, node_attrs

if TYPE_CHECKING:
    from quadpilot.export.codegen.context import Context
    from quadpilot.export.onnx_graph import Lowering

FUSED_IDIOM = "Where(Greater(x, t), x, Softplus(x))"


@dataclass(frozen=True)
class UnaryKernel:
    onnx: str                                   # ONNX op type
    name: str                                   # qp_<name> in C, its name in the IR
    attrs: tuple[tuple[str, float], ...]        # ONNX attributes and defaults, kernel order
    mirror: Callable[..., np.ndarray]           # mirror(x, *attrs)


class UnaryFn(Enum):
    TANH = UnaryKernel("Tanh", "tanh", (), K.tanhf)
    RELU = UnaryKernel("Relu", "relu", (), K.relu)
    LEAKY_RELU = UnaryKernel("LeakyRelu", "leaky_relu", (("alpha", 0.01),), K.leaky_relu)
    ELU = UnaryKernel("Elu", "elu", (("alpha", 1.0),), K.elu)
    SELU = UnaryKernel("Selu", "selu", (("alpha", 1.67326319217681884765625),
                                        ("gamma", 1.05070102214813232421875)), K.selu)
    HARD_SIGMOID = UnaryKernel("HardSigmoid", "hard_sigmoid", (("alpha", 0.2), ("beta", 0.5)),
                               K.hard_sigmoid)
    HARD_SWISH = UnaryKernel("HardSwish", "hard_swish", (), K.hard_swish)
    SIGMOID = UnaryKernel("Sigmoid", "sigmoid", (), K.sigmoidf)
    SOFTPLUS = UnaryKernel("Softplus", "softplus", (), K.softplusf)
    EXP = UnaryKernel("Exp", "exp", (), K.expf)
    NEG = UnaryKernel("Neg", "neg", (), K.neg)
    ABS = UnaryKernel("Abs", "abs", (), K.abs_)


BY_ONNX = {f.value.onnx: f for f in UnaryFn}


@dataclass(frozen=True)
class Unary(Step):
    fn: UnaryFn
    params: tuple[np.float32, ...] = ()         # the kernel's float32 attributes, in order
    threshold: np.float32 | None = None         # Softplus only: x > threshold gives x
    in_place = True

    @property
    def op(self) -> str:
        return self.fn.value.name

    def apply(self, x: np.ndarray) -> np.ndarray:
        """The kernel on x (also on constants, when folding)."""
        if self.fn is UnaryFn.SOFTPLUS:
            return K.softplusf(x, self.threshold)
        return self.fn.value.mirror(np.asarray(x, F32), *self.params)

    def reference(self, value: Value) -> np.ndarray:
        return self.apply(value(self.inputs[0]))

    def emit(self, ctx: Context) -> list[str]:
        args = [ctx.buf(self.source), ctx.buf(self.output), ctx.size(self.output)]
        if self.fn is UnaryFn.SOFTPLUS:
            args.append("QP_SOFTPLUS_NO_THRESHOLD" if self.threshold is None
                        else hex_float(self.threshold))
        args += [hex_float(p) for p in self.params]
        return [f"qp_{self.op}({', '.join(args)});"]


def _step(node: str, x: str, output: str, op: str, attrs) -> Unary:
    fn = BY_ONNX[op]
    threshold = attrs.get("threshold")     # set by fuse_softplus_threshold only
    return Unary(node, (Operand(tensor=x),), output, fn,
                 tuple(F32(attrs.get(k, v)) for k, v in fn.value.attrs),
                 None if threshold is None else F32(threshold))


def lower(low: Lowering, node, attrs) -> None:
    x, shape = low.dynamic(node.input[0])
    low.emit(_step(low.node_name, x, node.output[0], node.op_type, attrs), shape)


def fold(op: str):
    def run(low, args, attrs):
        return _step("", "", "", op, attrs).apply(args[0].astype(F32))
    return run


LOWER = {f.value.onnx: lower for f in UnaryFn}
FOLD = {f.value.onnx: fold(f.value.onnx) for f in UnaryFn}


def fuse_softplus_threshold(graph) -> list:
    """The graph's nodes with each Where(Greater(x, t), x, Softplus(x)) replaced by one
    Softplus node carrying t as its `threshold` attribute (qp_softplus's threshold)."""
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
                     literal(node_attrs(consts[t_name])) if t_name in consts else None)
                if t is not None and t.size == 1:
                    nodes.append(onnx.helper.make_node(
                        "Softplus", [x], [n.output[0]], name=n.name,
                        threshold=float(np.asarray(t, F32).reshape(-1)[0])))
                    continue
        nodes.append(n)
    return nodes
