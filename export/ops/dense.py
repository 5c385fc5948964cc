"""Gemm (transB, alpha, beta) and MatMul with a constant B: qp_dense, weights stored
transposed [in][out]; transA only on constants, Transpose of an initializer is folded."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from quadpilot.export.mirror import kernels as K
from quadpilot.export.ops.binary import Binary, BinaryFn, scalar
from quadpilot.export.ops.step import F32, Operand, Step, Value

if TYPE_CHECKING:
    from quadpilot.export.codegen.context import Context
    from quadpilot.export.onnx_graph import Lowering


@dataclass(frozen=True)
class Dense(Step):
    w_t: np.ndarray                 # float32 [in][out]: the weights transposed
    bias: np.ndarray | None         # float32 [out]
    op = "dense"

    @property
    def n_in(self) -> int:
        return self.w_t.shape[0]

    @property
    def n_out(self) -> int:
        return self.w_t.shape[1]

    def reference(self, value: Value) -> np.ndarray:
        return K.dense(value(self.inputs[0]), self.w_t, self.bias)

    def weights(self, ctx: Context) -> str:
        return ctx.constant(self.w_t, f"{self.node}: weights transposed "
                                      f"[{self.n_in}][{self.n_out}]")

    def bias_array(self, ctx: Context) -> str:
        return ctx.constant(self.bias, f"{self.node}: bias [{self.n_out}]")

    def emit(self, ctx: Context) -> list[str]:
        w = self.weights(ctx)
        b = "NULL" if self.bias is None else self.bias_array(ctx)
        return [f"qp_dense({ctx.buf(self.source)}, {self.n_in}, {w}, {self.n_out}, {b}, "
                f"{self.n_out}, {ctx.buf(self.output)});"]


def lower_gemm(low: Lowering, node, attrs) -> None:
    if attrs.get("transA", 0):
        raise low.refuse("transA=1 on a computed tensor")
    x, shape = low.dynamic(node.input[0], "A")
    b = low.float_const(node.input[1], "B")
    w_t = np.ascontiguousarray(b.T if attrs.get("transB", 0) else b)
    _lower(low, node, x, shape, w_t, float(attrs.get("alpha", 1.0)),
           node.input[2] if len(node.input) > 2 and node.input[2] else None,
           float(attrs.get("beta", 1.0)))


def lower_matmul(low: Lowering, node, attrs) -> None:
    x, shape = low.dynamic(node.input[0], "A")
    w = low.float_const(node.input[1], "B")
    if w.ndim != 2:
        raise low.refuse(f"B has rank {w.ndim}, not 2")
    _lower(low, node, x, shape, np.ascontiguousarray(w), 1.0, None, 1.0)


def _lower(low: Lowering, node, x, shape, w_t, alpha, c_name, beta) -> None:
    if len(shape) != 1 or w_t.ndim != 2 or w_t.shape[0] != shape[0]:
        raise low.refuse(f"input shape {shape} does not match weights {w_t.shape}")
    n_out = w_t.shape[1]
    bias = None
    if c_name is not None:
        c = low.float_const(c_name, "C")
        try:
            bias = np.broadcast_to(c, (1, n_out)).reshape(n_out).astype(F32)
        except ValueError:
            raise low.refuse(f"C of shape {c.shape}") from None
        if beta != 1.0:
            bias = bias * F32(beta)
    out, here = node.output[0], low.node_name
    if alpha == 1.0:
        low.emit(Dense(here, (Operand(tensor=x),), out, w_t.astype(F32), bias), (n_out,))
        return
    low.emit(Dense(here, (Operand(tensor=x),), out + "#acc", w_t.astype(F32), None), (n_out,))
    scaled = out if bias is None else out + "#scaled"
    low.emit(scalar(BinaryFn.MUL, here, out + "#acc", alpha, scaled), (n_out,))
    if bias is not None:
        low.emit(Binary(here, (Operand(tensor=scaled), Operand(const=bias)), out, BinaryFn.ADD),
                 (n_out,))


def fold(op: str):
    def run(low, args, attrs):
        a, b = args[0].astype(F32), args[1].astype(F32)
        if op == "Gemm":
            a = a.T if attrs.get("transA", 0) else a
            b = b.T if attrs.get("transB", 0) else b
        out = K.dense(a, b)
        if op == "Gemm":
            out = out * F32(attrs.get("alpha", 1.0))
            if len(args) > 2 and args[2] is not None:
                out = out + args[2].astype(F32) * F32(attrs.get("beta", 1.0))
        return out
    return run


LOWER = {"Gemm": lower_gemm, "MatMul": lower_matmul}
FOLD = {"Gemm": fold("Gemm"), "MatMul": fold("MatMul")}
