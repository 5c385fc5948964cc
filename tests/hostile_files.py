"""Helpers of the hostile-input tests (issue 19): tiny ONNX graphs, the command run in-process
with its one-line verdict, and a child process's peak memory."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from quadpilot.cli import main as quadpilot_main

F32 = np.float32


def graph(nodes, inits=None, *, opset=18, n_in=18, out_dim=4, metadata=None) -> onnx.ModelProto:
    """obs float32[N, n_in] -> y float32[N, out_dim] through `nodes`."""
    g = helper.make_graph(
        nodes, "hostile", [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", n_in])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, ["N", out_dim])],
        [numpy_helper.from_array(np.asarray(v), k) for k, v in (inits or {}).items()])
    model = helper.make_model(g, opset_imports=[helper.make_opsetid("", opset)])
    for key, value in (metadata or {}).items():
        model.metadata_props.add(key=key, value=value)
    return model


def dense_graph(**kw) -> onnx.ModelProto:
    w = np.random.default_rng(0).normal(0, 0.3, (kw.get("n_in", 18), 4)).astype(F32)
    return graph([helper.make_node("MatMul", ["obs", "w"], ["y"], name="mm")], {"w": w}, **kw)


def save(model: onnx.ModelProto, path: Path) -> Path:
    path.write_bytes(model.SerializeToString())
    return path


def refusal(capsys, argv: list[str]) -> str:
    """Run the command; assert exit 2 with exactly one line on stderr; return that line."""
    try:
        code = quadpilot_main([str(a) for a in argv])
    except SystemExit as exc:   # argparse's own refusals
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, (code, err)
    assert len(err) == 1, err
    return err[0]


def listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


MEASURE = """
import json, resource, subprocess, sys
done = subprocess.run(sys.argv[1:], capture_output=True, text=True)
peak_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
print(json.dumps({"rc": done.returncode, "stderr": done.stderr, "peak_kib": peak_kib}))
"""


def peak_rss_run(argv: list[str], env=None) -> tuple[int, list[str], float]:
    """Run `python -m quadpilot.cli ARGV` as the only child of a fresh interpreter; its exit
    status, stderr lines and peak RSS in MiB (ru_maxrss of that interpreter's children: Linux
    reports KiB)."""
    import json
    out = subprocess.run([sys.executable, "-c", MEASURE, sys.executable, "-m", "quadpilot.cli",
                          *map(str, argv)], capture_output=True, text=True, env=env,
                         timeout=600, check=True)
    got = json.loads(out.stdout)
    return got["rc"], got["stderr"].strip().splitlines(), got["peak_kib"] / 1024
