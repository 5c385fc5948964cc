"""Inference cost on the Cortex-M4F (qemu mps2-an386, arm-none-eabi-gcc -Os) of three models:
the shipped policy (21-64-64, Beta head), an 18-64-64-4 tanh MLP as torch exports it (CleanRL's
actor) and a scikit-learn MLPRegressor 18-64-64-4 tanh (skl2onnx). Prints one JSON line.

  python bench/mcu_inference.py [--out build/bench_mcu]

Per model and generator: instructions per inference (c_runtime/cross/count_insns.sh, the
project's own counter), estimated Cortex-M4 cycles and microseconds at 168 MHz
(c_runtime/cross/cycle_model.py), flash, static RAM and worst-case stack (m4_size.sh).
Peer in the same run, same counter: emlearn (the `mcu` extra) on the scikit-learn model,
skipped with one line on stderr when not installed. (onnx2c is not wired in yet.)
"""

from __future__ import annotations

import argparse
import contextlib
import json
import platform
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from quadpilot.base.artifacts import package_version
from quadpilot.base.resources import c_runtime_dir, shipped_policy
from quadpilot.export.c_export import export_c
from quadpilot.export.onnx_export import export_onnx
from quadpilot.sim.contract import OBS_DIM

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))   # the foreign models' recipes (tests/byop_clients.py)

RT = c_runtime_dir()
F32 = np.float32


def sklearn_mlp_18_64_64_4(folder: Path):
    """The issue's scikit-learn model: MLPRegressor 18-64-64-4 tanh, exported by skl2onnx."""
    from skl2onnx import convert_sklearn
    from skl2onnx.common.data_types import FloatTensorType
    from sklearn.neural_network import MLPRegressor
    rng = np.random.default_rng(0)
    x = rng.normal(0, 1, (400, OBS_DIM)).astype(F32)
    y = np.stack([np.sin(x[:, i]) + x[:, i + 1] * x[:, i + 2] for i in range(4)], axis=1)
    reg = MLPRegressor(hidden_layer_sizes=(64, 64), activation="tanh", max_iter=20,
                       random_state=0).fit(x, y)
    onx = convert_sklearn(reg, initial_types=[("X", FloatTensorType([1, OBS_DIM]))],
                          target_opset=15)
    drop_final_reshape(onx.graph)
    path = folder / "sklearn_mlp.onnx"
    path.write_bytes(onx.SerializeToString())
    return path, reg


def drop_final_reshape(graph) -> None:
    """skl2onnx 1.20 ends a multi-target MLPRegressor in Reshape(y, [-1, 1]), which moves the
    targets into the batch and which export c refuses (c_runtime/README.md): the graph output
    becomes y itself, [1, 4], the same numbers."""
    from onnx import TensorProto, helper
    last = graph.node[-1]
    if last.op_type != "Reshape" or last.output[0] != graph.output[0].name:
        return
    graph.node.remove(last)
    shape = [1, 4]
    graph.output.pop()
    graph.output.append(helper.make_tensor_value_info(last.input[0], TensorProto.FLOAT, shape))


def count(policy_dir: Path, build: Path) -> dict:
    out = subprocess.run(["sh", str(RT / "cross" / "count_insns.sh"), str(policy_dir), str(build),
                          "m4f"], capture_output=True, text=True, check=True).stdout
    cycles = json.loads((build / "cycles.json").read_text())
    assert str(cycles["instructions"]) in out
    return {"instructions": cycles["instructions"], "cycles_m4": cycles["cycles_m4"],
            "us_at_168mhz": cycles["us_at_168mhz"]}


def footprint(policy_dir: Path, build: Path) -> dict:
    out = subprocess.run(["sh", str(RT / "cross" / "m4_size.sh"), str(policy_dir), str(build),
                          "m4f"], capture_output=True, text=True, check=True).stdout
    return {"flash": int(re.search(r"policy flash: (\d+)", out).group(1)),
            "ram": int(re.search(r"policy static RAM: (\d+)", out).group(1)),
            "stack": int(re.search(r"stack quadpilot_policy: .* = (\d+) bytes", out).group(1))}


def quadpilot(onnx_path: Path, out: Path) -> dict:
    folder = out / "policy"
    folder.mkdir(parents=True, exist_ok=True)
    export_c(onnx_path, folder)
    return count(folder, out / "count") | footprint(folder, out / "size")


EMLEARN_MAIN = r"""
#include "eml_model.h"
int main(void)
{
    float obs[18], out[4];
    int i, status = 0;
    for (i = 0; i < 18; ++i) {
        obs[i] = 0.1f * (float)i;
    }
    for (i = 0; i < QP_COUNT_RUNS; ++i) {
        status |= eml_net_regress(&eml_model, obs, 18, out, 4) != EmlOk;
    }
    return status;
}
"""
M4 = ["-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-mthumb", "-Os"]


def emlearn_row(reg, out: Path) -> dict | None:
    """emlearn's C for the same scikit-learn model, counted by the same method as ours
    (1 and 11 inferences under qemu -d in_asm,exec,nochain, cycle_model.py): its MLP calls
    newlib's tanhf, linked with -lm."""
    try:
        import emlearn
    except ImportError:
        print("mcu_inference: emlearn not installed (pip install -e '.[mcu]'): skipped",
              file=sys.stderr)
        return None
    out.mkdir(parents=True, exist_ok=True)
    emlearn.convert(reg, method="loadable").save(file=str(out / "eml_model.h"), name="eml_model")
    (out / "main.c").write_text(EMLEARN_MAIN)
    include = Path(emlearn.__file__).parent
    logs = []
    for runs in (1, 11):
        elf, log = out / f"count_{runs}.elf", out / f"count_{runs}.log"
        subprocess.run(["arm-none-eabi-gcc", *M4, "-nostartfiles", "--specs=nano.specs",
                        f"-L{RT / 'm4'}", "-T", "mps2_an386.ld", f"-DQP_COUNT_RUNS={runs}",
                        f"-I{include}", f"-I{out}", f"-I{RT / 'm4'}", str(out / "main.c"),
                        str(RT / "m4" / "startup.c"), str(RT / "m4" / "semihost.c"), "-lm",
                        "-o", str(elf)], check=True)
        log.unlink(missing_ok=True)
        subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-cpu", "cortex-m4", "-nographic",
                        "-monitor", "none", "-serial", "none", "-semihosting-config",
                        "enable=on,target=native", "-d", "in_asm,exec,nochain", "-D", str(log),
                        "-kernel", str(elf)], check=True, timeout=600)
        logs.append(str(log))
    cycles = json.loads(subprocess.run(
        ["python3", str(RT / "cross" / "cycle_model.py"), *logs, "10"], check=True,
        capture_output=True, text=True).stdout)
    size = subprocess.run(["arm-none-eabi-size", str(out / "count_1.elf")], check=True,
                          capture_output=True, text=True).stdout.splitlines()[1].split()
    return {"emlearn_version": emlearn.__version__, "instructions": cycles["instructions"],
            "cycles_m4": cycles["cycles_m4"], "us_at_168mhz": cycles["us_at_168mhz"],
            "image_flash_with_startup_and_libm": int(size[0]) + int(size[1])}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=REPO / "build" / "bench_mcu")
    args = parser.parse_args(argv)
    import byop_clients
    args.out.mkdir(parents=True, exist_ok=True)
    src = args.out / "onnx"
    src.mkdir(exist_ok=True)
    with contextlib.redirect_stdout(sys.stderr):   # torch's exporter prints progress
        sk_path, reg = sklearn_mlp_18_64_64_4(src)
        models = {"shipped": export_onnx(shipped_policy(), src / "shipped.onnx")[0],
                  "torch_mlp": byop_clients.cleanrl(src)[0], "sklearn_mlp": sk_path}
    result = {"bench": "mcu_inference", "target": "cortex-m4f qemu mps2-an386, -Os",
              "version": package_version(), "python": platform.python_version(),
              "command": " ".join(sys.argv), "models": {}}
    for name, path in models.items():
        row = {"quadpilot": quadpilot(path, args.out / name / "quadpilot")}
        if name == "sklearn_mlp" and (peer := emlearn_row(reg, args.out / name / "emlearn")):
            row["emlearn"] = peer
            row["quadpilot_over_emlearn_instructions"] = round(
                row["quadpilot"]["instructions"] / peer["instructions"], 3)
        result["models"][name] = row
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
