"""c_runtime's Makefile: C unit tests (host, sanitizers), cross bit-exactness, M4 footprint."""

import re
import shutil
import subprocess
import sys

import pytest

from quadpilot.c_runtime.ctypes_policy import RUNTIME

M4_TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-size")
CROSS_ROWS = 2_000  # inputs per shape and build in the slow suite (edge cases included)


def make(*args, timeout=600):
    return subprocess.run(["make", "-C", str(RUNTIME), f"PYTHON={sys.executable}", *args],
                          capture_output=True, text=True, timeout=timeout)


def test_make_test_runs_every_unit_test():
    result = make("test")
    assert result.returncode == 0, result.stdout + result.stderr
    tests = sorted(p.stem for p in (RUNTIME / "tests").glob("test_*.c"))
    assert len(tests) >= 10
    for name in tests:
        assert f"{name}: ok" in result.stdout


def test_default_target_builds_library_and_tests():
    result = make()
    assert result.returncode == 0, result.stderr
    assert (RUNTIME / "build" / "libqp_runtime.a").is_file()
    assert (RUNTIME / "build" / "tests" / "test_qp_tanh").is_file()


@pytest.mark.slow
def test_unit_tests_pass_under_asan_and_ubsan():
    result = make("sanitize")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "FAILED" not in result.stdout and result.stdout.count(": ok") >= 10


@pytest.mark.slow
@pytest.mark.timeout(1800)  # 13 builds x 15 policies, the soft-float ones under qemu-system
def test_make_cross_is_bit_exact_everywhere():
    missing = [t for t in ("arm-linux-gnueabihf-gcc", "aarch64-linux-gnu-gcc", "qemu-arm",
                           "qemu-aarch64", "qemu-system-arm", *M4_TOOLS) if not shutil.which(t)]
    if missing:
        pytest.skip(f"cross tools not installed: {', '.join(missing)}")
    # every build and shape on CROSS_ROWS inputs; plain `make cross` (100,000) is the release
    # check (c_runtime/README.md; the soft-float M3 and RV32 builds take most of its time)
    result = make("cross", f"CROSS_ROWS={CROSS_ROWS}", timeout=7200)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    passed = re.findall(r"^PASS (\S+) (\S+): (\d+) rows bit-exact", result.stdout, re.M)
    targets = {t for t, _, _ in passed}
    assert {"armv7hf-O2", "aarch64-O3", "cortex-m4f", "cortex-m3", "gcc-O2", "clang-O2"} <= targets
    if shutil.which("riscv64-unknown-elf-gcc") and shutil.which("qemu-riscv32"):
        assert "rv32imc" in targets
    shapes = {s for _, s, _ in passed}
    assert len(shapes) >= 12 and all(int(n) >= CROSS_ROWS for *_, n in passed)
    for target in targets:   # every build checks the float and both integer policies
        done = {s for t, s, _ in passed if t == target}
        assert {"tanh_64x64", "tanh_64x64_int8", "tanh_64x64_int16x8"} <= done, target
    assert "FAIL" not in result.stdout


@pytest.mark.slow
def test_m4_footprint_within_budget():
    if any(shutil.which(t) is None for t in M4_TOOLS):
        pytest.skip("arm-none-eabi-gcc (gcc-arm-none-eabi) not installed")
    result = make("size")
    assert result.returncode == 0, result.stdout + result.stderr
    out = result.stdout
    flash = int(re.search(r"policy flash: (\d+)", out).group(1))
    weights = int(re.search(r"weight bytes: (\d+)", out).group(1))
    ram = int(re.search(r"policy static RAM: (\d+)", out).group(1))
    stack = int(re.search(r"stack quadpilot_policy: .* = (\d+) bytes", out).group(1))
    # code 2,340 B since the Cortex-M dense blocks and inlined tanh e^x (1,952 B before)
    assert flash <= weights + 2400 and ram <= 1024 and stack <= 512, out
    int8_m4f = out[out.index("== tanh_64x64_int8 on m4f =="):]
    flash = int(re.search(r"policy flash: (\d+)", int8_m4f).group(1))
    weights = int(re.search(r"weight bytes: (\d+)", int8_m4f).group(1))
    ram = int(re.search(r"policy static RAM: (\d+)", int8_m4f).group(1))
    stack = int(re.search(r"stack quadpilot_policy: .* = (\d+) bytes", int8_m4f).group(1))
    # issue 14's budget was weights + 3 KiB; it moves by 256 B for issue 22's packed SMLAD
    # kernels (+84 B, half the instructions) and the int16 observation's own first-layer
    # kernel (issue 23: int8's PWM error 3.2 -> 1.7 points): c_runtime/README.md
    int8_budget = weights + 3072 + 256
    # on the DSP targets the int16-observation layer's weights are int16 pairs (one SMLAD per
    # two products; issue 22: M4F 8,517 -> 7,979 instructions for these 18 x 64 = 1,152 B)
    dsp_pairs = 18 * 64
    assert weights == 18 * 64 + 64 * 64 + 2 * 64 * 4 and flash <= int8_budget + dsp_pairs, out
    assert ram == 0 and stack <= 512, out
    int8_m3 = out[out.index("== tanh_64x64_int8 on m3 =="):]   # soft float: no libgcc float
    flash = int(re.search(r"policy flash: (\d+)", int8_m3).group(1))
    stack = int(re.search(r"stack quadpilot_policy: .* = (\d+) bytes", int8_m3).group(1))
    assert flash <= int8_budget and stack <= 512, out
    assert int(re.search(r"policy static RAM: (\d+)", int8_m3).group(1)) == 0, out
    insns = dict(re.findall(r"instructions per inference on (\S+ \(\S+\)): (\d+)", out))
    # issue 22's figures: float 0.5x onnx2c's 39,667; int8 M4F <= 8,000 (7,943 with the
    # packed assembly kernels), M3 <= 15,000
    assert int(insns["m4f (tanh_64x64)"]) <= 20_000, out
    assert int(insns["m4f (tanh_64x64_int8)"]) <= 8_000, out
    assert int(insns["m3 (tanh_64x64_int8)"]) <= 15_000, out
