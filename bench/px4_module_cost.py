"""Flash and stack of the PX4 module's C (policy, conversion, step core and the c_runtime it
calls) built for Cortex-M7 with PX4's flags, next to the policy alone built the same way (the
peer, same run). Prints one JSON line.

  python bench/px4_module_cost.py [--policy DIR|CHECKPOINT] [--out build/bench/px4_cost]

Objects: arm-none-eabi-gcc -mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard -Os with
PX4's common C flags and the module's own (export/px4/flags.py), -fstack-usage and
-fcallgraph-info=su. Flash: linked with --gc-sections from qp_px4_core_step (and _enter,
_check) as roots, .text + .rodata + .data (memcpy/memset left out: libc's, already in PX4).
Stack: the deepest call chain from qp_px4_core_step, summing the static frames GCC reports
(no function has a dynamic frame: checked). The C++ adapter (uORB, PX4 headers) is not built
for the board here, so it is not counted: it adds PX4's per-module costs (work item, uORB
subscriptions) on top.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from quadpilot.export.px4.flags import CORTEX_M7_FLAGS, MODULE_FLAGS, PX4_C_FLAGS  # noqa: E402
from quadpilot.export.px4.generate import MODULE, build_module, write_module  # noqa: E402
from quadpilot.base.resources import shipped_policy  # noqa: E402

CC = "arm-none-eabi-gcc"
ROOTS = ("qp_px4_core_step", "qp_px4_core_enter", "qp_px4_core_check")


def compile_objects(sources, includes, out: Path) -> list[Path]:
    objs = []
    for src in sources:
        obj = out / (src.stem + ".o")
        cmd = [CC, *PX4_C_FLAGS, *CORTEX_M7_FLAGS, *MODULE_FLAGS, "-fstack-usage",
               "-fcallgraph-info=su", *[f"-I{d}" for d in includes], "-c", str(src),
               "-o", str(obj)]
        subprocess.run(cmd, check=True, cwd=out)
        objs.append(obj)
    return objs


def linked_flash(objs, out: Path, roots) -> int:
    elf = out / "module.elf"
    cmd = [CC, *CORTEX_M7_FLAGS, "-nostdlib", "-nostartfiles", "-Wl,--gc-sections",
           f"-Wl,--entry={roots[0]}", *[f"-Wl,--undefined={r}" for r in roots[1:]],
           "-Wl,--unresolved-symbols=ignore-all", "-o", str(elf), *map(str, objs)]
    subprocess.run(cmd, check=True)
    text = subprocess.run(["arm-none-eabi-size", "-A", str(elf)], capture_output=True,
                          text=True, check=True).stdout
    sizes = {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\.\S+)\s+(\d+)", text, re.M)}
    return sum(sizes.get(s, 0) for s in (".text", ".rodata", ".data"))


def stack_depth(out: Path, root: str) -> int:
    frames, edges = {}, {}
    for ci in out.glob("*.ci"):
        text = ci.read_text()
        for m in re.finditer(r'node: \{ title: "([^"]+)" label: "([^"]*)"', text):
            su = re.search(r"(\d+) bytes \((\w+)\)", m.group(2))
            if su:
                if su.group(2) != "static":
                    raise RuntimeError(f"{m.group(1)} has a {su.group(2)} stack frame")
                frames[m.group(1)] = int(su.group(1))
        for m in re.finditer(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"', text):
            edges.setdefault(m.group(1), set()).add(m.group(2))

    def depth(fn, seen=()):
        if fn in seen:
            raise RuntimeError(f"recursion through {fn}")
        return frames.get(fn, 0) + max((depth(c, seen + (fn,)) for c in edges.get(fn, ())),
                                       default=0)
    return depth(root)


def core_state_bytes(mod: Path, out: Path) -> int:
    """sizeof(qp_px4_core): the module's state, the policy's arena included."""
    probe = out / "core_probe.c"
    probe.write_text('#include "qp_px4_core.h"\nqp_px4_core qp_px4_core_probe;\n')
    obj = out / "core_probe.o"
    subprocess.run([CC, *CORTEX_M7_FLAGS, "-fno-common", f"-I{mod}", f"-I{mod / 'policy'}",
                    "-c", str(probe), "-o", str(obj)], check=True)
    nm = subprocess.run(["arm-none-eabi-nm", "-S", str(obj)], capture_output=True, text=True,
                        check=True).stdout
    return int(re.search(r"^\S+ (\S+) \w qp_px4_core_probe$", nm, re.M).group(1), 16)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default=str(shipped_policy()))
    ap.add_argument("--out", default=str(REPO / "build" / "bench" / "px4_cost"))
    args = ap.parse_args()
    out = Path(args.out)
    files, record = build_module(args.policy)
    write_module(files, out / "module")
    mod = out / "module" / "src" / MODULE
    sources = [mod / "qp_px4_core.c", mod / "qp_px4_frames.c",
               *sorted((mod / "policy").glob("*.c"))]
    (out / "m7").mkdir(parents=True, exist_ok=True)
    objs = compile_objects(sources, [mod, mod / "policy"], out / "m7")
    module_flash = linked_flash(objs, out / "m7", ROOTS)
    policy_flash = linked_flash([o for o in objs if not o.stem.startswith("qp_px4_")],
                                out / "m7", ("quadpilot_policy_arena",))
    result = {
        "target": "cortex-m7 " + " ".join(CORTEX_M7_FLAGS[1:]),
        "policy": args.policy, "layout": record["layout"], "quantized": record["quantized"],
        "module_c_flash_bytes": module_flash,
        "policy_alone_flash_bytes": policy_flash,
        "module_over_policy_flash_ratio": module_flash / policy_flash,
        "step_stack_bytes": stack_depth(out / "m7", "qp_px4_core_step"),
        "policy_stack_bytes": stack_depth(out / "m7", "quadpilot_policy_arena"),
        "core_state_ram_bytes": core_state_bytes(mod, out / "m7"),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
