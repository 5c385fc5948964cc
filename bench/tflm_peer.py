"""PX4 mc_nn_control's network on Cortex-M7 two ways, measured in the same run: TensorFlow Lite
Micro (mc_nn_control's own model, op resolver and 10 KiB arena: the module's inference) and
quadpilot's C of the same network (15-64-32-4, ReLU, the same weights). Prints one JSON line.

  TFLM_DIR=/work/tflm/tflite-micro python bench/tflm_peer.py \\
      --model PX4/src/modules/mc_nn_control/control_net.cpp [--out build/bench/tflm_peer]

TFLM_DIR: a tflite-micro tree (the commit PX4 pins as src/lib/tensorflow_lite_micro/tflite_micro)
with flatbuffers, gemmlowp and ruy under tensorflow/lite/micro/tools/make/downloads/, where
TFLM's Makefile puts them. --model defaults to MC_NN_CONTROL_NET. Without TFLM_DIR or a model
the TFLM half is skipped with one line and ours runs on random weights of the same shape.

TFLM is compiled as PX4's src/lib/tensorflow_lite_micro/CMakeLists.txt does: its source list
(the same globs, tests left out), reference kernels (no CMSIS-NN), PX4's common and NuttX C++
flags (minus -Wcast-align, plus -Wno-float-equal -Wno-shadow, C++17) for the M7 at -Os, once
into the build cache (QUADPILOT_CACHE/tflm/DIGEST: the flags and the tree's files). Both go
through bench/mcu_harness.py on qemu mps2-an500 (Cortex-M7): instructions per inference (the
count_insns.sh method), flash and RAM of the image that calls the network minus one that does
not (libc pulled in counts: TFLM's DebugLog brings newlib's vfprintf), stack painted and
measured over the first call (TFLM's set-up, AllocateTensors, included), and Invoke's alone
(the peer built to paint and measure around it). The arena actually used
(interpreter.arena_used_bytes()) comes back as a fifth output of the same run. Flash is also
given the way bench/px4_module_cost.py counts the module: objects only, -nostdlib, so libc and
libgcc are left out (already in PX4's image), with the model's bytes separately.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import re
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import numpy as np

from mcu_harness import RT, Build, Generated, Target, measure, write_infer_header
from px4_module_cost import compile_objects, linked_flash
from quadpilot.base.artifacts import atomic_write_text, package_version
from quadpilot.base.resources import cache_dir
from quadpilot.export.c_export import export_c
from quadpilot.export.px4.flags import CORTEX_M7_FLAGS, PX4_C_FLAGS
from quadpilot.export.reference import ReferencePolicy

REPO = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent / "tflm"
F32 = np.float32
# mc_nn_control's network (PX4 3be0cb077c, "Neural Control Mode (#24366)"): position error,
# 6-D attitude, velocity, body rates -> 4 motors; FullyConnected + Add (fused ReLU) twice, then
# FullyConnected
SHAPE = (15, 64, 32, 4)
TFLM_GLOBS = (
    "tensorflow/lite", "tensorflow/lite/micro", "tensorflow/lite/micro/arena_allocator",
    "tensorflow/lite/micro/memory_planner", "tensorflow/lite/micro/tflite_bridge",
    "tensorflow/lite/micro/kernels", "tensorflow/lite/kernels", "tensorflow/lite/kernels/internal",
    "tensorflow/lite/kernels/internal/reference", "tensorflow/lite/core/api",
    "tensorflow/lite/core/c", "tensorflow/lite/schema", "tensorflow/compiler/mlir/lite/core/api",
    "tensorflow/compiler/mlir/lite/schema",
)
# PX4's cmake/px4_add_common_flags.cmake (C++ only: -Wreorder, -Wno-overloaded-virtual, -fno-rtti,
# GCC: -fcheck-new, -Wno-stringop-truncation) and platforms/nuttx/cmake/px4_impl_os.cmake;
# -nostdinc++ (NuttX's libcxx) is left out: the toolchain's headers stand in for it
PX4_CXX_FLAGS = ("-std=gnu++17", "-fno-exceptions", "-fno-rtti", "-fno-sized-deallocation",
                 "-fno-threadsafe-statics", "-fcheck-new", "-Wreorder", "-Wno-overloaded-virtual",
                 "-Wno-stringop-truncation")
TFLM_FLAGS = ("-Wno-float-equal", "-Wno-shadow")   # src/lib/tensorflow_lite_micro/CMakeLists.txt
# what the C++ objects reference, and newlib's system calls as stubs (a heap from the end of .bss)
CXX_LIBS = ("-lstdc++", "-lc", "-lnosys", "-Wl,--defsym=end=_ebss")
M7 = Target("m7", CORTEX_M7_FLAGS[:-1], "mps2-an500", "cortex-m7",
            RT / "m4" / "mps2_an386.ld")


@dataclass(frozen=True)
class Layer:
    weight: np.ndarray   # (out, in)
    bias: np.ndarray
    relu: bool


def tflm_tree() -> Path | None:
    tree = os.environ.get("TFLM_DIR")
    if not tree:
        print("tflm_peer: TFLM_DIR not set (a tflite-micro tree with its downloads): TFLM "
              "skipped", file=sys.stderr)
        return None
    root = Path(tree).resolve()
    if not (root / "tensorflow" / "lite" / "micro" / "micro_interpreter.h").is_file():
        print(f"tflm_peer: TFLM_DIR={tree} has no tensorflow/lite/micro/micro_interpreter.h",
              file=sys.stderr)
        sys.exit(2)
    return root


def refuse(message: str) -> NoReturn:
    print(f"tflm_peer: {message}", file=sys.stderr)
    sys.exit(2)


def model_bytes(path: Path) -> bytes:
    """The flatbuffer in mc_nn_control's control_net.cpp (its one byte array), read as data."""
    text = path.read_text(errors="replace")
    start, end = text.find("{"), text.rfind("}")
    if start < 0 or end < start:
        refuse(f"--model {path} holds no byte array")
    data = bytes(int(h, 16) for h in re.findall(r"0x([0-9a-fA-F]{2})", text[start:end]))
    if data[4:8] != b"TFL3":
        refuse(f"--model {path} is not a TFLite flatbuffer")
    return data


def model_layers(tree: Path, data: bytes) -> list[Layer]:
    """model_layers_of, with a flatbuffer that does not hold together refused in one line."""
    try:
        layers = model_layers_of(tree, data)
    except (AttributeError, IndexError, ValueError, TypeError, struct.error) as exc:
        refuse(f"--model: the flatbuffer does not hold together ({type(exc).__name__}: {exc})")
    if not all(np.isfinite(x).all() for layer in layers for x in (layer.weight, layer.bias)):
        refuse("--model: the flatbuffer has non-finite weights")
    return layers


def model_layers_of(tree: Path, data: bytes) -> list[Layer]:
    """The dense layers of the flatbuffer, through TFLM's generated Python schema: each
    FullyConnected (weights, optional bias), then an Add of a constant bias whose fused
    activation is ReLU; anything else is refused."""
    sys.path.insert(0, str(tree / "tensorflow" / "lite" / "python"))
    import schema_py_generated as schema
    model = schema.Model.GetRootAsModel(data, 0)
    graph = model.Subgraphs(0)
    codes = [max(c.BuiltinCode(), c.DeprecatedBuiltinCode())
             for c in (model.OperatorCodes(i) for i in range(model.OperatorCodesLength()))]

    def constant(index: int) -> np.ndarray:
        tensor = graph.Tensors(index)
        raw = model.Buffers(tensor.Buffer()).DataAsNumpy()
        return np.frombuffer(raw.tobytes(), "<f4").reshape(tensor.ShapeAsNumpy()).astype(F32)

    layers: list[Layer] = []
    for op in (graph.Operators(i) for i in range(graph.OperatorsLength())):
        inputs, code = op.InputsAsNumpy(), codes[op.OpcodeIndex()]
        if code == schema.BuiltinOperator.FULLY_CONNECTED:
            weight = constant(inputs[1])
            bias = constant(inputs[2]) if inputs[2] >= 0 else np.zeros(len(weight), F32)
            layers.append(Layer(weight, bias, False))
        elif code == schema.BuiltinOperator.ADD and layers:
            options = schema.AddOptions()
            table = op.BuiltinOptions()
            options.Init(table.Bytes, table.Pos)
            last = layers.pop()
            layers.append(Layer(last.weight, last.bias + constant(inputs[1]).reshape(-1),
                                options.FusedActivationFunction()
                                == schema.ActivationFunctionType.RELU))
        else:
            refuse(f"the model has an operator ({code}) this bench does not map onto a dense "
                   "layer")
    shape = (layers[0].weight.shape[1], *(layer.weight.shape[0] for layer in layers))
    if shape != SHAPE or [layer.relu for layer in layers] != [True, True, False]:
        refuse(f"the model is {shape}, not mc_nn_control's {SHAPE} ReLU")
    return layers


def random_layers(seed: int = 0) -> list[Layer]:
    rng = np.random.default_rng(seed)
    return [Layer(rng.normal(0, 0.3, (n_out, n_in)).astype(F32),
                  rng.normal(0, 0.1, n_out).astype(F32), i < len(SHAPE) - 2)
            for i, (n_in, n_out) in enumerate(zip(SHAPE[:-1], SHAPE[1:]))]


def torch_onnx(layers: list[Layer], path: Path) -> Path:
    """The network as torch builds it (Linear, ReLU), exported to ONNX for `export c`."""
    import torch
    from torch import nn
    modules: list[nn.Module] = []
    for layer in layers:
        linear = nn.Linear(layer.weight.shape[1], layer.weight.shape[0])
        with torch.no_grad():
            linear.weight.copy_(torch.from_numpy(layer.weight))
            linear.bias.copy_(torch.from_numpy(layer.bias))
        modules += [linear, nn.ReLU()] if layer.relu else [linear]
    path.parent.mkdir(parents=True, exist_ok=True)
    with contextlib.redirect_stdout(sys.stderr):
        torch.onnx.export(nn.Sequential(*modules).eval(), torch.zeros(1, SHAPE[0]), str(path),
                          opset_version=17, input_names=["obs"], output_names=["pwm"],
                          dynamo=False)
    return path


def gxx(*args: str) -> None:
    run = subprocess.run(["arm-none-eabi-g++", *args], capture_output=True, text=True)
    if run.returncode != 0:
        raise RuntimeError(f"arm-none-eabi-g++ {' '.join(args)}: {run.stderr.strip()[-2000:]}")


def tflm_objects(tree: Path, model_src: Path, out: Path) -> tuple[Path, Path, Path, Path]:
    """(libtflm.a, the model's object, the peer's object, the peer's object that measures
    Invoke's stack), built with PX4's flags."""
    downloads = tree / "tensorflow" / "lite" / "micro" / "tools" / "make" / "downloads"
    flags = [*CORTEX_M7_FLAGS, *(f for f in PX4_C_FLAGS if f not in ("-std=gnu11",
                                                                  "-Wcast-align")),
             *PX4_CXX_FLAGS, *TFLM_FLAGS,
             *(f"-I{d}" for d in (tree, downloads, downloads / "flatbuffers" / "include",
                                  downloads / "ruy", downloads / "gemmlowp", HERE))]
    sources = [src for folder in TFLM_GLOBS for src in sorted((tree / folder).glob("*.cc"))
               if "_test" not in src.name]
    # the library is built once per tree (its files' paths, sizes and times) and flags
    stamp = hashlib.sha256(repr((flags, [(str(s), s.stat().st_size, s.stat().st_mtime_ns)
                                         for s in sources])).encode()).hexdigest()[:16]
    objs = cache_dir("tflm", stamp)
    library = objs / "libtflm.a"
    if not library.exists():
        members = []
        for src in sources:
            obj = objs / (str(src.relative_to(tree)).replace("/", "_") + ".o")
            if not obj.exists():
                gxx(*flags, "-c", str(src), "-o", str(obj))
            members.append(str(obj))
        subprocess.run(["arm-none-eabi-ar", "rcs", str(objs / "libtflm.a.tmp"), *members],
                       check=True)
        os.replace(objs / "libtflm.a.tmp", library)
    out.mkdir(parents=True, exist_ok=True)
    model_obj, peer_obj = out / "control_net.o", out / "tflm_peer.o"
    stack_obj = out / "tflm_peer_invoke_stack.o"
    gxx(*flags, "-c", str(model_src), "-o", str(model_obj))
    gxx(*flags, "-c", str(HERE / "tflm_peer.cc"), "-o", str(peer_obj))
    gxx(*flags, "-DTFLM_PEER_INVOKE_STACK", "-c", str(HERE / "tflm_peer.cc"), "-o",
        str(stack_obj))
    return library, model_obj, peer_obj, stack_obj


def invoke_stack(gen: Generated, obs: np.ndarray, folder: Path) -> int:
    """The stack of Invoke alone: the peer built to paint and measure around it."""
    folder.mkdir(parents=True, exist_ok=True)
    write_infer_header(gen, obs, SHAPE[-1] + 1, folder)
    return int(Build(gen, M7, folder).stack_and_outputs()[1][-1])


def symbol_size(obj: Path, name: str) -> int:
    nm = subprocess.run(["arm-none-eabi-nm", "-S", str(obj)], capture_output=True, text=True,
                        check=True).stdout
    return int(re.search(rf"^\S+ (\S+) \w {name}$", nm, re.M).group(1), 16)


def ours_objects_flash(folder: Path) -> int:
    """Our policy's C with PX4's C flags (the module's), objects only, as px4_module_cost."""
    objs = folder / "px4_obj"
    objs.mkdir(parents=True, exist_ok=True)
    built = compile_objects([folder / "policy.c", *sorted((RT / "src").glob("*.c"))],
                            [folder, RT / "include"], objs)
    return linked_flash(built, objs, ("quadpilot_policy",))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    model = os.environ.get("MC_NN_CONTROL_NET")
    parser.add_argument("--model", type=Path, default=Path(model) if model else None,
                        help="mc_nn_control's control_net.cpp (PX4 v1.17+; default: the "
                        "environment's MC_NN_CONTROL_NET)")
    parser.add_argument("--out", type=Path, default=REPO / "build" / "bench" / "tflm_peer")
    args = parser.parse_args(argv)
    tree = tflm_tree()
    if tree and not args.model:
        print("tflm_peer: --model not given (mc_nn_control's control_net.cpp): TFLM skipped",
              file=sys.stderr)
        tree = None
    if args.model and not args.model.is_file():
        print(f"tflm_peer: --model {args.model}: no such file", file=sys.stderr)
        return 2
    data = model_bytes(args.model) if tree else b""
    layers = model_layers(tree, data) if tree else random_layers()
    ours_dir = args.out / "quadpilot"
    onnx_path = torch_onnx(layers, args.out / "mc_nn_shape.onnx")
    ours_dir.mkdir(parents=True, exist_ok=True)
    with contextlib.redirect_stdout(sys.stderr):
        export_c(onnx_path, ours_dir)
    obs = (F32(0.1) * np.arange(SHAPE[0], dtype=F32)).astype(F32)
    ref = ReferencePolicy(onnx_path)(obs[None, :])[0].astype(F32)
    ours_gen = Generated("quadpilot", (ours_dir / "policy.c", *sorted((RT / "src").glob("*.c"))),
                         (ours_dir, RT / "include"), '#include "policy.h"',
                         "return quadpilot_policy(obs, out);")
    ours, ours_out = measure(ours_gen, M7, obs, SHAPE[-1], args.out / "m7_quadpilot")
    if ours_out.view(np.uint32).tolist() != ref.view(np.uint32).tolist():
        raise SystemExit("tflm_peer: quadpilot's C on the M7 is not bit-exact with the reference")
    ours["flash_objects_only"] = ours_objects_flash(ours_dir)
    result = {"bench": "tflm_peer", "target": f"{M7.cpu} qemu {M7.board}",
              "flags": " ".join(CORTEX_M7_FLAGS), "shape": "-".join(map(str, SHAPE)) + " relu",
              "weights": str(args.model) if tree else "random (seed 0)",
              "version": package_version(), "command": " ".join(sys.argv),
              "tflm_dir": str(tree) if tree else None, "quadpilot": ours, "tflm": None}
    if tree:
        library, model_obj, peer_obj, stack_obj = tflm_objects(tree, args.model,
                                                               args.out / "tflm")
        tflm_gen = Generated("tflm", (peer_obj, model_obj, library), (HERE,),
                             '#include "tflm_peer.h"',
                             "int status = tflm_peer_infer(obs, out);\n"
                             "    out[4] = (float)tflm_peer_arena_used();\n    return status;",
                             CXX_LIBS)
        tflm, tflm_out = measure(tflm_gen, M7, obs, SHAPE[-1] + 1, args.out / "m7_tflm")
        tflm["stack_invoke_only"] = invoke_stack(
            Generated("tflm_invoke_stack", (stack_obj, model_obj, library), (HERE,),
                      '#include "tflm_peer.h"',
                      "int status = tflm_peer_infer(obs, out);\n"
                      "    out[4] = (float)tflm_peer_invoke_stack();\n    return status;",
                      CXX_LIBS), obs, args.out / "m7_tflm_invoke_stack")
        model_size = symbol_size(model_obj, "control_net_tflite")
        tflm |= {"arena_used_bytes": int(tflm_out[-1]), "arena_reserved_bytes": 10 * 1024,
                 "model_bytes": model_size,
                 "flash_objects_only": linked_flash([peer_obj, model_obj, library],
                                                    args.out / "tflm", ("tflm_peer_infer",)),
                 "max_abs_diff_vs_ours": float(np.max(np.abs(tflm_out[:-1] - ours_out)))}
        tflm["flash_objects_only_without_model"] = tflm["flash_objects_only"] - model_size
        result["tflm"] = tflm
        result["ours_over_tflm"] = {
            key: ours[key] / tflm[key]
            for key in ("instructions", "flash", "flash_objects_only", "stack")}
        result["ours_over_tflm"]["stack_vs_invoke_only"] = ours["stack"] / \
            tflm["stack_invoke_only"]
        result["ours_over_tflm"]["ram_plus_stack"] = \
            (ours["ram"] + ours["stack"]) / (tflm["ram"] + tflm["stack"])
    atomic_write_text(args.out / "tflm_peer.json", json.dumps(result) + "\n")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
