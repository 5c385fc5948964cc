"""A quantised dense layer: int8 weights, int32 bias and sums, one Q31 multiplier per neuron
and one shift per layer (qp_qdense_s8 / qp_qdense_s16, or qp_qdense_s16_s8 for an int8
policy's first layer reading the int16 observation, qp_qdense_s16_w16 for an int16x8 policy's
first layer with int16 weights; quantize/qprogram.py makes it from a Dense step)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadpilot.export.codegen import qpack
from quadpilot.export.mirror import qkernels as QK
from quadpilot.export.ops.step import IntegerStep
from quadpilot.export.quantize.scales import ACT_QMAX


@dataclass(frozen=True)
class QDense(IntegerStep):
    w_q: np.ndarray          # int8 [out][in] (int16: qp_qdense_s16_w16)
    bias_q: np.ndarray       # int32 [out]
    mult: np.ndarray         # int32 [out], Q31
    shift: int
    w_scale: np.ndarray      # float64 [out]: the weights' scales (for the QDQ model)
    bound: np.ndarray        # int64 [out]: max |partial sum| of each neuron (<= INT32_MAX)

    @property
    def op(self) -> str:
        return "dense"

    def reference(self, x: np.ndarray, mode: str) -> np.ndarray:
        return QK.qdense(x, self.w_q, self.bias_q, self.mult, self.shift, ACT_QMAX[mode])

    def kernel(self, ctx) -> str:
        """qp_qdense_s8/s16, qp_qdense_s16_s8 for an int8 policy's int16 observation,
        qp_qdense_s16_w16 for int16 weights."""
        if self.w_q.dtype == np.int16:
            return "qp_qdense_s16_w16"
        if self.source == ctx.head_output and ctx.in_suffix != ctx.suffix:
            return f"qp_qdense_{ctx.in_suffix}_{ctx.suffix}"
        return f"qp_qdense_{ctx.suffix}"

    def emit(self, ctx, lut=None) -> list[str]:
        """The call; with lut (a QLut reading only this layer's int8 output, its entries 0
        and 1 equal) also the table: on targets with a packed layout for the layer
        (qpack.packings) one packed kernel applies it on the way, elsewhere qp_qlut_s8
        follows the row-major kernel."""
        n_out, n_in = self.w_q.shape
        kernel = self.kernel(ctx)
        packed = [] if lut is None else qpack.packings(kernel, self.w_q, self.bias_q,
                                                       self.shift, self.mult, self.bound)
        plain = " && ".join(f"QP_QPACK != {p.value}" for p, _ in packed) or None
        w_type = "int16_t" if self.w_q.dtype == np.int16 else "int8_t"
        w = ctx.array(w_type, self.w_q, f"{self.node}: weights [{n_out}][{n_in}], "
                      f"|partial sums| <= {int(self.bound.max())}", plain)
        b = ctx.array("int32_t", self.bias_q, f"{self.node}: bias [{n_out}]")
        m = ctx.array("int32_t", self.mult, f"{self.node}: Q31 multipliers")
        src, dst = ctx.buf(self.source), ctx.buf(self.output)
        calls = [f"{self.kernel(ctx)}({src}, {n_in}, {w}, {b}, {m}, {self.shift}, {n_out}, "
                 f"{dst});"]
        if lut is not None:
            calls += lut.emit(ctx)
        if not packed:
            return calls
        table, out = lut.table_name(ctx), ctx.buf(lut.output)
        lines = []
        for k, (layout, words) in enumerate(packed):
            pw = ctx.array("uint32_t", words,
                           f"{self.node}: weights packed for {layout.guard}", layout.guard)
            lines += [f"#{'el' if k else ''}if {layout.guard}",
                      f"{kernel}_pk({src}, {n_in}, {pw}, {b}, {m}, {self.shift}, {n_out}, "
                      f"{table}, {out});"]
        return lines + ["#else", *calls, "#endif"]
