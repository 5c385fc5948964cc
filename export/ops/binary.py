"""Add, Sub, Mul, Div (qp_binary) and Min, Max (qp_min, qp_max; variadic ones chained two at
a time, in input order). One side may be a constant broadcast to the other; a constant with
one value is passed with step 0."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Callable

import numpy as np
import onnx

from quadpilot.export.mirror import kernels as K
from quadpilot.export.ops.step import F32, Operand, Step, Value

if TYPE_CHECKING:
    from quadpilot.export.codegen.context import Context
    from quadpilot.export.onnx_graph import Lowering


@dataclass(frozen=True)
class BinaryKernel:
    onnx: str                                   # ONNX op type
    name: str                                   # its name in the IR and the C comments
    c_op: str | None                            # qp_binary's operation, else qp_<name>
    mirror: Callable[[np.ndarray, np.ndarray], np.ndarray]


class BinaryFn(Enum):
    ADD = BinaryKernel("Add", "add", "QP_ADD", np.add)
    SUB = BinaryKernel("Sub", "sub", "QP_SUB", np.subtract)
    MUL = BinaryKernel("Mul", "mul", "QP_MUL", np.multiply)
    DIV = BinaryKernel("Div", "div", "QP_DIV", np.divide)
    MIN = BinaryKernel("Min", "min", None, K.minimum)
    MAX = BinaryKernel("Max", "max", None, K.maximum)


BY_ONNX = {f.value.onnx: f for f in BinaryFn}


@dataclass(frozen=True)
class Binary(Step):
    fn: BinaryFn
    in_place = True

    @property
    def op(self) -> str:
        return self.fn.value.name

    def reference(self, value: Value) -> np.ndarray:
        a, b = (value(o) for o in self.inputs)
        return self.fn.value.mirror(a, b).astype(F32, copy=False)

    def emit(self, ctx: Context) -> list[str]:
        args = []
        for operand in self.inputs:
            if operand.tensor is not None:
                args.append(f"{ctx.buf(operand.tensor)}, 1")
            else:
                name = ctx.constant(operand.const, f"{self.node}: {self.op} operand")
                args.append(f"{name}, {1 if operand.const.size > 1 else 0}")
        n, c_op = ctx.size(self.output), self.fn.value.c_op
        call = f"qp_binary({c_op}, " if c_op else f"qp_{self.op}("
        return [f"{call}{args[0]}, {args[1]}, {ctx.buf(self.output)}, {n});"]


def scalar(fn: BinaryFn, node: str, x: str, value: float, output: str) -> Binary:
    """x (op) value, value one float32 constant."""
    return Binary(node, (Operand(tensor=x), Operand(const=np.array([value], F32))), output, fn)


def lower(low: Lowering, node, attrs) -> None:
    if len(node.input) != 2:   # variadic Min/Max: a chain of two-operand steps
        return _lower_variadic(low, node)
    a, b = node.input
    op = node.op_type
    dyn = [n for n in (a, b) if low.is_dynamic(n)]
    shape = low.shapes[dyn[0]]
    if len(dyn) == 2 and low.shapes[a] != low.shapes[b]:
        raise low.refuse(f"broadcast between computed tensors {low.shapes[a]} and "
                         f"{low.shapes[b]}", op)
    operands = []
    for name in (a, b):
        if low.is_dynamic(name):
            operands.append(Operand(tensor=low.base(name)))
            continue
        c = low.float_const(name, "operand")
        full = (1,) + shape
        try:
            if np.broadcast_shapes(full, c.shape) != full:
                raise ValueError
        except ValueError:
            raise low.refuse(f"constant of shape {c.shape} would change the shape {full}",
                             op) from None
        flat = np.broadcast_to(c, full).reshape(-1).astype(F32)
        bits = flat.view(np.uint32)
        operands.append(Operand(const=flat[:1] if np.all(bits == bits[0]) else flat))
    low.emit(Binary(low.node_name, tuple(operands), node.output[0], BY_ONNX[op]), shape)


def _lower_variadic(low: Lowering, node) -> None:
    if len(node.input) == 1:
        _, shape = low.dynamic(node.input[0])
        return low.set_alias(node.output[0], node.input[0], shape)
    acc = node.input[0]
    for i, name in enumerate(node.input[1:], 1):
        out = node.output[0] if i == len(node.input) - 1 else f"{node.output[0]}#{i}"
        lower(low, onnx.helper.make_node(node.op_type, [acc, name], [out]), {})
        acc = out


def fold(op: str):
    def run(low, args, attrs):
        out = args[0]
        for b in args[1:]:
            a = out
            if a.dtype == F32 or b.dtype == F32:
                a, b = a.astype(F32), b.astype(F32)
            out = BY_ONNX[op].value.mirror(a, b)
        return out
    return run


LOWER = {f.value.onnx: lower for f in BinaryFn}
FOLD = {f.value.onnx: fold(f.value.onnx) for f in BinaryFn}
