"""A foreign ONNX actor built with onnx.helper alone (no torch): obs[N, D] -> Gemm/Tanh layers ->
act[N, M], seeded weights. `python tests/onnx_mlp.py OUT.onnx` writes the 64-64 MLP (the core
install's smoke test uses it where only the core's packages are installed)."""

from __future__ import annotations

import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from quadpilot.sim.contract import ACT_DIM, OBS_DIM


def mlp(hidden=(64, 64), n_in: int = OBS_DIM, n_out: int = ACT_DIM,
        seed: int = 0) -> onnx.ModelProto:
    rng = np.random.default_rng(seed)
    sizes, nodes, inits, x = (n_in, *hidden, n_out), [], [], "obs"
    for k, (a, b) in enumerate(zip(sizes, sizes[1:])):
        w = rng.normal(0, a ** -0.5, (a, b)).astype(np.float32)
        inits += [numpy_helper.from_array(w, f"w{k}"),
                  numpy_helper.from_array(rng.normal(0, 0.1, b).astype(np.float32), f"b{k}")]
        last = k == len(sizes) - 2
        nodes.append(helper.make_node("Gemm", [x, f"w{k}", f"b{k}"], ["act" if last else f"g{k}"]))
        if not last:
            nodes.append(helper.make_node("Tanh", [f"g{k}"], [f"h{k}"]))
            x = f"h{k}"
    io = [helper.make_tensor_value_info(name, TensorProto.FLOAT, ["N", n])
          for name, n in (("obs", n_in), ("act", n_out))]
    graph = helper.make_graph(nodes, "mlp", io[:1], io[1:], inits)
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)])


if __name__ == "__main__":
    onnx.save(mlp(), sys.argv[1])
