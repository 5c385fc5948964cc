"""c_runtime/include/qp_numerics.h: the float semantics hold whatever flags the build passes.

Generated policies and the runtime include the header first; it switches contraction and
the value-changing math options off by pragma (GCC, Clang) and stops -ffast-math and excess
precision with an #error naming the flag. Two levels:

* probes (default suite, about 10 s): a few lines whose result reveals each unsafe option (a
  fused multiply-add, x / 3 -> x * (1/3), -0 + 0 -> -0, (x + 1) - 1 -> x, NaN != NaN
  folded away), built under the hostile flag sets with and without the guard: with it the
  bits are the IEEE ones, without it the same flags change them (so the probes can fail);
* policies (slow): the shipped policy and two foreign models (CleanRL's torch MLP, a
  scikit-learn MLP) built with each compiler's defaults and with the flags real firmware
  passes (../shared/firmware-flags.md), on the host and on the Cortex-M4F under qemu, compared
  with the numpy reference byte for byte; without the guard `gcc -O3 -march=native` changes
  most outputs (so the comparison can fail).
"""

from __future__ import annotations

import shutil
import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from quadpilot.base.resources import c_runtime_dir

F32 = np.float32
RT = c_runtime_dir()
PX4 = ("-std=gnu11", "-O2", "-fno-signed-zeros", "-fno-trapping-math", "-freciprocal-math",
       "-fno-math-errno")
CRAZYFLIE = ("-std=gnu11", "-Os", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard",
             "-mfpu=fpv4-sp-d16", "-fno-math-errno")
M4_DEFAULT = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")


@dataclass(frozen=True)
class Build:
    name: str
    cc: str
    flags: tuple[str, ...]
    m4: bool = False     # bare-metal Cortex-M4F under qemu-system-arm


HOST_BUILDS = [
    Build("gcc-default", "gcc", ()),
    Build("gcc-O3-march-native", "gcc", ("-O3", "-march=native")),
    Build("gcc-Os-march-native", "gcc", ("-Os", "-march=native")),
    Build("px4", "gcc", PX4),
    Build("gcc-gnu11-O2-mfma", "gcc", ("-std=gnu11", "-O2", "-mfma")),
    Build("gcc-unsafe-math", "gcc", ("-O2", "-mfma", "-funsafe-math-optimizations",
                                     "-ffinite-math-only")),
    Build("clang-default", "clang", ()),
    Build("clang-O3-ffp-contract-fast", "clang", ("-O3", "-ffp-contract=fast")),
    Build("clang-px4", "clang", PX4),
]
M4_BUILDS = [Build("m4-default", "arm-none-eabi-gcc", M4_DEFAULT, m4=True),
             Build("crazyflie", "arm-none-eabi-gcc", CRAZYFLIE, m4=True)]
# clang's -ffp-contract=fast contracts in the back end past every pragma (documented in
# qp_numerics.h): with FMA in the target this one build changes bits.
CLANG_FAST_FMA = Build("clang-O3-ffp-contract-fast-march-native", "clang",
                       ("-O3", "-ffp-contract=fast", "-march=native"))


def need(*tools: str) -> None:
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        pytest.skip(f"{', '.join(missing)} not installed")


def unguarded_dir(tmp: Path) -> Path:
    """An include folder whose empty qp_numerics.h shadows the real one (-I it first)."""
    d = tmp / "unguarded"
    d.mkdir(exist_ok=True)
    (d / "qp_numerics.h").write_text("/* no guard: shows what the flags do without it */\n")
    return d


def compile_cmd(build: Build, includes: list[Path], sources: list[Path], out: Path,
                defines: tuple[str, ...] = ()) -> list[str]:
    m4 = (["-nostartfiles", "--specs=nano.specs", f"-L{RT / 'm4'}", "-T", "mps2_an386.ld",
           f"-I{RT / 'm4'}"] if build.m4 else [])
    return [build.cc, *build.flags, *m4, *defines, *[f"-I{p}" for p in includes],
            *map(str, sources), "-o", str(out)]


def run_m4(elf: Path) -> None:
    subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-cpu", "cortex-m4", "-nographic",
                    "-monitor", "none", "-serial", "none", "-semihosting-config",
                    "enable=on,target=native", "-kernel", str(elf)], check=True, timeout=600)


# ---- probes ---------------------------------------------------------------------------------

PROBE_C = r"""
#include "qp_numerics.h"
#include <stdio.h>
#include <string.h>

/* volatile: the compiler sees operations, not constants it could fold exactly */
static volatile float va = 0x1.001p+0f, vc = -0x1.002p+0f, vx = %s, vz = -0.0f, vt = 0x1p-30f;
static volatile float vzero = 0.0f;

static unsigned bits(float f)
{
    unsigned u;
    memcpy(&u, &f, sizeof u);
    return u;
}

int main(void)
{
    const float a = va, c = vc, x = vx, z = vz, t = vt, n = vzero / vzero;
    printf("%%08x %%08x %%08x %%08x %%d\n", bits(a * a + c), bits(x / 3.0f), bits(z + 0.0f),
           bits((t + 1.0f) - 1.0f), n != n);
    return 0;
}
"""


def reciprocal_witness() -> np.float32:
    """The first integer x for which x / 3 and x * float32(1/3) round differently."""
    xs = np.arange(1, 1000, dtype=F32)
    return xs[xs / F32(3) != xs * (F32(1) / F32(3))][0]


def ieee_probe() -> str:
    """What the probe prints when every operation is rounded as written: (1 + 2^-12)^2
    rounds to 1 + 2^-11, so a a + c is 0 (a fused multiply-add gives 2^-24); -0 + 0 is +0;
    (2^-30 + 1) - 1 is 0; NaN != NaN."""
    def hexbits(v) -> str:
        return f"{struct.unpack('<I', struct.pack('<f', float(v)))[0]:08x}"
    a, c = F32(1 + 2.0**-12), F32(-(1 + 2.0**-11))
    t = F32(2.0**-30)
    return (f"{hexbits(a * a + c)} {hexbits(reciprocal_witness() / F32(3))} "
            f"{hexbits(F32(-0.0) + F32(0.0))} {hexbits((t + F32(1)) - F32(1))} 1")


def run_probe(tmp: Path, build: Build, guarded: bool) -> subprocess.CompletedProcess:
    src = tmp / "probe.c"
    src.write_text(PROBE_C % f"{float(reciprocal_witness()).hex()}f")
    exe = tmp / f"probe_{build.name}_{guarded}"
    includes = ([] if guarded else [unguarded_dir(tmp)]) + [RT / "include"]
    built = subprocess.run(compile_cmd(build, includes, [src], exe), capture_output=True,
                           text=True)
    if built.returncode != 0:
        return built
    return subprocess.run([str(exe)], capture_output=True, text=True, check=True)


PROBE_BUILDS = [b for b in HOST_BUILDS if b.name != "gcc-default" and b.name != "clang-default"]


@pytest.mark.parametrize("build", PROBE_BUILDS, ids=lambda b: b.name)
def test_probe_keeps_ieee_bits_under_hostile_flags(tmp_path, build):
    need(build.cc)
    out = run_probe(tmp_path, build, guarded=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ieee_probe()


@pytest.mark.parametrize("build", [b for b in PROBE_BUILDS if b.cc == "gcc"]
                         + [CLANG_FAST_FMA], ids=lambda b: b.name)
def test_probe_changes_without_the_guard(tmp_path, build):
    """The same flags without the header change at least one probe: the probe can fail."""
    need(build.cc)
    out = run_probe(tmp_path, build, guarded=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() != ieee_probe()


@pytest.mark.xfail(strict=True, reason="clang's -ffp-contract=fast fuses past every pragma "
                   "(qp_numerics.h); strict: passing means the gap closed, update the header")
def test_clang_fast_contraction_with_fma_is_the_documented_gap(tmp_path):
    need("clang")
    out = run_probe(tmp_path, CLANG_FAST_FMA, guarded=True)
    assert out.returncode == 0 and out.stdout.strip() == ieee_probe()


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("flags,named", [(("-O2", "-ffast-math"), "-ffast-math"),
                                         (("-Ofast",), "-Ofast"),
                                         (("-O2", "-mfpmath=387"), "FLT_EVAL_METHOD")])
def test_unguardable_flags_are_an_error_naming_them(tmp_path, cc, flags, named):
    need(cc)
    if cc == "clang" and "-mfpmath=387" in flags:
        pytest.skip("clang refuses -mfpmath=387 on x86-64 (no x87-only mode to test)")
    out = run_probe(tmp_path, Build(cc, cc, flags), guarded=True)
    assert out.returncode != 0
    assert "#error" in out.stderr and named in out.stderr


def test_the_header_comes_first_in_every_runtime_source_and_generated_file(tmp_path):
    import onnx
    from onnx import TensorProto, helper
    from quadpilot.export.c_export import export_c
    rng = np.random.default_rng(0)
    w = helper.make_tensor("w", TensorProto.FLOAT, [4, 3], rng.normal(size=12).astype(F32))
    graph = helper.make_graph(
        [helper.make_node("Gemm", ["x", "w"], ["h"]), helper.make_node("Tanh", ["h"], ["y"])],
        "g", [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["N", 4])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, ["N", 3])], [w])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)])
    onnx.save(model, tmp_path / "m.onnx")
    (tmp_path / "out").mkdir()
    files = [p for p in export_c(tmp_path / "m.onnx", tmp_path / "out") if p.suffix == ".c"]
    files += sorted((RT / "src").glob("*.c"))
    for path in files:
        includes = [ln for ln in path.read_text().splitlines() if ln.startswith("#include")]
        assert includes[0] == '#include "qp_numerics.h"', path


# ---- policies -------------------------------------------------------------------------------

ROWS = 2000


@pytest.fixture(scope="module")
def policies(tmp_path_factory):
    """{name: folder with policy.c, inputs.bin and the reference's expected.bin}."""
    import byop_clients
    from quadpilot.export.crosscheck import prepare_policy
    from quadpilot.export.onnx_export import export_onnx
    from quadpilot.base.resources import shipped_policy
    root = tmp_path_factory.mktemp("policies")
    src = root / "onnx"
    src.mkdir()
    models = {"shipped": export_onnx(shipped_policy(), src / "shipped.onnx")[0],
              "torch_mlp": byop_clients.cleanrl(src)[0],
              "sklearn_mlp": byop_clients.sklearn_mlp(src)[0]}
    for name, onnx_path in models.items():
        prepare_policy(onnx_path, root / name, ROWS)
    return {name: root / name for name in models}


def differing_outputs(folder: Path, out: Path) -> int:
    act = int(next(ln.split()[2] for ln in (folder / "policy.h").read_text().splitlines()
                   if ln.startswith("#define QP_ACT_DIM")))
    record = np.dtype([("status", "<i4"), ("act", "<u4", (act,))])
    want, got = (np.fromfile(p, record) for p in (folder / "expected.bin", out))
    assert len(got) == len(want) and np.array_equal(got["status"], want["status"])
    return int((got["act"] != want["act"]).sum())


def build_and_run(folder: Path, build: Build, tmp: Path, guarded: bool = True) -> Path:
    out = tmp / f"{folder.name}_{build.name}_{guarded}.bin"
    exe = tmp / f"{folder.name}_{build.name}_{guarded}"
    includes = ([] if guarded else [unguarded_dir(tmp)]) + [RT / "include", folder, RT / "cross"]
    runtime = sorted((RT / "src").glob("*.c"))
    if build.m4:
        harness = [RT / "m4" / "qp_harness_m4.c", RT / "m4" / "startup.c",
                   RT / "m4" / "semihost.c"]
        defines = (f'-DQP_INPUT_PATH="{folder / "inputs.bin"}"', f'-DQP_OUTPUT_PATH="{out}"')
        subprocess.run(compile_cmd(build, includes, [*harness, folder / "policy.c", *runtime],
                                   exe, defines), check=True)
        run_m4(exe)
    else:
        subprocess.run(compile_cmd(build, includes, [RT / "cross" / "qp_harness_host.c",
                                                     folder / "policy.c", *runtime], exe),
                       check=True)
        subprocess.run([str(exe), str(folder / "inputs.bin"), str(out)], check=True)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("build", HOST_BUILDS + M4_BUILDS, ids=lambda b: b.name)
def test_policies_bit_exact_under_firmware_flags(policies, tmp_path, build):
    need(build.cc, *(["qemu-system-arm"] if build.m4 else []))
    for folder in policies.values():
        assert differing_outputs(folder, build_and_run(folder, build, tmp_path)) == 0, folder


@pytest.mark.slow
def test_without_the_guard_march_native_changes_most_outputs(policies, tmp_path):
    need("gcc")
    build = HOST_BUILDS[1]
    changed = {name: differing_outputs(folder, build_and_run(folder, build, tmp_path, False))
               for name, folder in policies.items()}
    assert all(n > 0 for n in changed.values()), changed
