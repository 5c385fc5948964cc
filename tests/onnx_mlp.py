"""A foreign ONNX actor built with onnx.helper alone (no torch): obs[N, D] -> Gemm/Tanh layers ->
act[N, M], seeded weights. `python tests/onnx_mlp.py OUT.onnx` writes the 64-64 MLP (the core
install's smoke test uses it where only the core's packages are installed)."""

from __future__ import annotations

import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from quadpilot.sim.contract import ACT_DIM, OBS_DIM


def mlp(hidden=(64, 64), n_in: int = OBS_DIM, n_out: int = ACT_DIM, seed: int = 0) -> onnx.ModelProto:
    rng = np.random.default_rng(seed)
    sizes, nodes, inits, x = (n_in, *hidden, n_out), [], [], "obs"
    for k, (a, b) in enumerate(zip(sizes, sizes[1:])):
        inits += [numpy_helper.from_array(rng.normal(0, a ** -0.5, (a, b)).astype(np.float32), f"w{k}"),
                  numpy_helper.from_array(rng.normal(0, 0.1, b).astype(np.float32), f"b{k}")]
        y = "act" if k == len(sizes) - 2 else f"h{k}"
        nodes.append(helper.make_node("Gemm", [x, f"w{k}", f"b{k}"], [y if y == "act" else f"g{k}"]))
        if y != "act":
            nodes.append(helper.make_node("Tanh", [f"g{k}"], [y]))
        x = y
    graph = helper.make_graph(nodes, "mlp", [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", n_in])],
                              [helper.make_tensor_value_info("act", TensorProto.FLOAT, ["N", n_out])], inits)
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)])


if __name__ == "__main__":
    onnx.save(mlp(), sys.argv[1])
