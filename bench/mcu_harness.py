"""The one Cortex-M harness bench/mcu_inference.py runs every generator's C through.

A generator's output is a `Generated` (its C sources, include folders and the body of
`bench_infer`, the call into it). `measure` builds it with bench/mcu/bench_main.c for a
`Target` (arm-none-eabi-gcc -Os, newlib-nano, libm linked for whoever calls it) and runs it
under qemu-system-arm:

* instructions: the method of c_runtime/cross/count_insns.sh (1 and 1 + RUNS_MORE inferences
  traced with `-d in_asm,exec,nochain`, the difference per inference), estimated cycles by
  c_runtime/cross/cycle_model.py (the project's model, whose table is the Cortex-M4's);
* flash and static RAM: the difference between an image that calls the model once and one that
  does not, both linked with --gc-sections (the method of c_runtime/cross/m4_size.sh, so libm's
  functions count for the generator that calls them);
* stack: measured, not summed from -fstack-usage (a peer's libm frames have no .su file): the
  stack below main painted, one inference, the deepest overwritten word;
* the outputs of that inference, as float32 bits, for the bench to check against the reference.
"""

from __future__ import annotations

import json
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadpilot.base.resources import c_runtime_dir

RT = c_runtime_dir()
HERE = Path(__file__).resolve().parent / "mcu"
OPT = "-Os"
SECTIONS = ("-ffunction-sections", "-fdata-sections")
QEMU_TIMEOUT_S = 600
# count_insns.sh traces 1 and 11 inferences; here every inference has the same input, so 1 and 2
# give its count from a trace a fifth the size (quadpilot: the same count; the peers' differ by
# up to 2 instructions from one inference to the next)
RUNS_MORE = 1


@dataclass(frozen=True)
class Target:
    """A Cortex-M CPU as qemu emulates it and as arm-none-eabi-gcc builds for it."""
    name: str
    arch: tuple[str, ...]
    board: str
    cpu: str
    ldscript: Path
    cycles: bool = False   # the cycle model's table is the Cortex-M4's: quoted on m4f only

    def qemu(self, elf: Path, *trace: str) -> list[str]:
        return ["qemu-system-arm", "-M", self.board, "-cpu", self.cpu, "-nographic",
                "-monitor", "none", "-serial", "none", "-semihosting-config",
                "enable=on,target=native", *trace, "-kernel", str(elf)]


TARGETS = {t.name: t for t in (
    Target("m4f", ("-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"), "mps2-an386",
           "cortex-m4", RT / "m4" / "mps2_an386.ld", cycles=True),
    Target("m33", ("-mcpu=cortex-m33", "-mfpu=fpv5-sp-d16", "-mfloat-abi=hard"), "mps2-an505",
           "cortex-m33", RT / "m4" / "mps2_an505.ld"),
    Target("m3", ("-mcpu=cortex-m3", "-mfloat-abi=soft"), "mps2-an385", "cortex-m3",
           RT / "m4" / "mps2_an385.ld"),
)}


@dataclass(frozen=True)
class Generated:
    """One generator's C for one model: compiled as is, called as `call` from bench_infer."""
    generator: str
    sources: tuple[Path, ...]   # C files, or objects and archives linked as they are
    includes: tuple[Path, ...]
    declarations: str   # C before bench_infer: the generator's header or its entry's prototype
    call: str           # bench_infer's body, over `const float *obs` and `float *out`
    libs: tuple[str, ...] = ()   # linked before libm (a C++ peer: -lstdc++ -lc -lnosys)


def c_float(value: np.float32) -> str:
    return float(value).hex() + "f"


def write_infer_header(gen: Generated, obs: np.ndarray, out_dim: int, folder: Path) -> None:
    (folder / "bench_infer.h").write_text(
        f"/* bench_infer.h - written by bench/mcu_harness.py for {gen.generator} */\n"
        f"{gen.declarations}\n"
        f"#define BENCH_IN_DIM {len(obs)}\n#define BENCH_OUT_DIM {out_dim}\n"
        f"#define BENCH_OBS {{{', '.join(map(c_float, obs))}}}\n"
        "static int bench_infer(const float *obs, float *out)\n"
        f"{{\n    {gen.call}\n}}\n")


def gcc(*args: str) -> None:
    """arm-none-eabi-gcc; its diagnostics (a peer's C warns) shown only when it fails."""
    run = subprocess.run(["arm-none-eabi-gcc", *args], capture_output=True, text=True)
    if run.returncode != 0:
        raise RuntimeError(f"arm-none-eabi-gcc {' '.join(args)}: {run.stderr.strip()}")


class Build:
    """The objects of one Generated for one Target, linked into the bench's images."""

    def __init__(self, gen: Generated, target: Target, folder: Path):
        self.gen, self.target, self.folder = gen, target, folder
        folder.mkdir(parents=True, exist_ok=True)
        self.flags = ["-std=c99", "-ffp-contract=off", *target.arch, "-mthumb", OPT,
                      *(f"-I{d}" for d in (*gen.includes, folder, RT / "m4"))]
        self.objects = {sections: self.compile(sections) for sections in (False, True)}

    def compile(self, sections: bool) -> list[Path]:
        out = self.folder / ("obj_sections" if sections else "obj")
        out.mkdir(exist_ok=True)
        sources = (*self.gen.sources, RT / "m4" / "startup.c", RT / "m4" / "semihost.c")
        objects = []
        for i, src in enumerate(sources):
            if src.suffix in (".o", ".a"):   # built by the bench itself (a C++ peer)
                objects.append(src)
                continue
            obj = out / f"{i:03d}_{src.stem}.o"
            gcc(*self.flags, *(SECTIONS if sections else ()), "-c", str(src), "-o", str(obj))
            objects.append(obj)
        return objects

    def link(self, name: str, defines: tuple[str, ...], sections: bool = False) -> Path:
        elf = self.folder / f"{name}.elf"
        extra = (*SECTIONS, "-Wl,--gc-sections") if sections else ()
        gcc(*self.flags, *extra, *defines, "-nostartfiles", "--specs=nano.specs",
            f"-L{RT / 'm4'}", "-T", str(self.target.ldscript), str(HERE / "bench_main.c"),
            *map(str, self.objects[sections]), *self.gen.libs, "-lm", "-o", str(elf))
        return elf

    def instructions(self) -> dict:
        logs = []
        for runs in (1, 1 + RUNS_MORE):
            elf, log = self.link(f"count_{runs}", (f"-DBENCH_RUNS={runs}",)), \
                self.folder / f"count_{runs}.log"
            log.unlink(missing_ok=True)
            subprocess.run(self.target.qemu(elf, "-d", "in_asm,exec,nochain", "-D", str(log)),
                           check=True, timeout=QEMU_TIMEOUT_S)
            logs.append(str(log))
        model = json.loads(subprocess.run(
            ["python3", str(RT / "cross" / "cycle_model.py"), *logs, str(RUNS_MORE)], check=True,
            capture_output=True, text=True).stdout)
        for log in logs:
            Path(log).unlink()   # tens of MB each
        if not self.target.cycles:
            return {"instructions": model["instructions"]}
        return {k: v for k, v in model.items() if not k.startswith("by_")}   # by class, function

    def footprint(self) -> dict:
        base, called = (self.size(self.link(name, defines, sections=True)) for name, defines in
                        (("size_base", ()), ("size_policy", ("-DBENCH_RUNS=1",))))
        return {"flash": called[0] - base[0], "ram": called[1] - base[1]}

    @staticmethod
    def size(elf: Path) -> tuple[int, int]:
        """(flash, static RAM) = (text + data, data + bss) of an image."""
        text, data, bss = map(int, subprocess.run(
            ["arm-none-eabi-size", str(elf)], check=True, capture_output=True,
            text=True).stdout.splitlines()[1].split()[:3])
        return text + data, data + bss

    def stack_and_outputs(self) -> tuple[int, np.ndarray]:
        run = subprocess.run(self.target.qemu(self.link("stack", ("-DBENCH_STACK",))),
                             capture_output=True, text=True, timeout=QEMU_TIMEOUT_S)
        found = re.search(r"stack (\d+) out((?: [0-9a-f]{8})+)", run.stderr + run.stdout)
        if run.returncode != 0 or not found:
            raise RuntimeError(f"{self.gen.generator} on {self.target.name}: the stack image "
                               f"failed (exit {run.returncode}): {run.stderr.strip()[-200:]}")
        bits = np.array([int(h, 16) for h in found.group(2).split()], dtype=np.uint32)
        return int(found.group(1)), bits.view(np.float32)


def measure(gen: Generated, target: Target, obs: np.ndarray, out_dim: int,
            folder: Path) -> tuple[dict, np.ndarray]:
    """The generator's figures on the target and the outputs of its one inference."""
    folder.mkdir(parents=True, exist_ok=True)
    write_infer_header(gen, obs, out_dim, folder)
    build = Build(gen, target, folder)
    stack, outputs = build.stack_and_outputs()
    return build.instructions() | build.footprint() | {"stack": stack}, outputs
