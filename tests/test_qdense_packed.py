"""The packed int8 dense layouts (export/codegen/qpack.py, c_runtime/src/qp_qdense_*_{dsp,v7m}.c):
the C fast paths against the row-major specification under qemu on each Cortex-M they serve
(M4F, M7, M33: SMLAD; M3: SMLAL)
(c_runtime/tests/test_qp_qdense_packed.c, random layers and the extremes), and the layouts'
numpy side: what the SMLAD path sums from the packed words, and which layers are refused."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from quadpilot.export.codegen import qpack

RT = Path(__file__).resolve().parents[1] / "c_runtime"
TARGETS = {   # name: (arch flags, qemu board, qemu cpu, linker script)
    "m4f": ("-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard", "mps2-an386", "cortex-m4",
            "mps2_an386.ld"),
    "m3": ("-mcpu=cortex-m3 -mfloat-abi=soft", "mps2-an385", "cortex-m3", "mps2_an385.ld"),
    "m7": ("-mcpu=cortex-m7 -mfpu=fpv5-sp-d16 -mfloat-abi=hard", "mps2-an500", "cortex-m7",
           "mps2_an386.ld"),
    "m33": ("-mcpu=cortex-m33 -mfpu=fpv5-sp-d16 -mfloat-abi=hard", "mps2-an505", "cortex-m33",
            "mps2_an505.ld"),
}
KERNELS = ("qp_qdense.c", "qp_qdense_s16s8.c", "qp_qlut.c", "qp_qdense_s8_dsp.c",
           "qp_qdense_s8_v7m.c", "qp_qdense_s16s8_dsp.c", "qp_qdense_s16s8_v7m.c")


BUILDS = [pytest.param(t, o, marks=() if (t, o) == ("m4f", "-Os") else pytest.mark.slow)
          for t in sorted(TARGETS) for o in ("-Os", "-O2")]   # ~5 s each


@pytest.mark.parametrize("target,opt", BUILDS)
def test_packed_kernels_bit_exact_under_qemu(tmp_path, target, opt):
    missing = [t for t in ("arm-none-eabi-gcc", "qemu-system-arm") if not shutil.which(t)]
    if missing:
        pytest.skip(f"needs {', '.join(missing)}")
    arch, board, cpu, ld = TARGETS[target]
    elf = tmp_path / "test.elf"
    subprocess.run(["arm-none-eabi-gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                    *arch.split(), "-mthumb", opt, "-nostartfiles", "--specs=nano.specs",
                    f"-L{RT / 'm4'}", "-T", ld, f"-I{RT / 'include'}", f"-I{RT / 'm4'}",
                    str(RT / "tests" / "test_qp_qdense_packed.c"), str(RT / "m4" / "startup.c"),
                    str(RT / "m4" / "semihost.c"), *(str(RT / "src" / k) for k in KERNELS),
                    "-o", str(elf)], check=True)
    run = subprocess.run(["qemu-system-arm", "-M", board, "-cpu", cpu, "-nographic", "-monitor",
                          "none", "-serial", "none", "-semihosting-config",
                          "enable=on,target=native", "-kernel", str(elf)], timeout=300)
    assert run.returncode == 0, f"{target} {opt}: packed kernel differs from qp_qdense_s8"


def _weights(rng, n_out, n_in, kind):
    if kind == "random":
        return rng.integers(-127, 128, (n_out, n_in)).astype(np.int8)
    sign = np.where(np.arange(n_out) % 2 == 0, 1, -1)[:, None] if kind == "alternating" else 1
    return np.broadcast_to(127 * sign * (-1 if kind == "negative" else 1),
                           (n_out, n_in)).astype(np.int8)


@pytest.mark.parametrize("kind", ["random", "positive", "negative", "alternating"])
def test_dsp_layout_sums_equal_the_matrix_product(kind):
    rng = np.random.default_rng(7)
    w = _weights(rng, 8, 64, kind)
    x = np.concatenate([rng.integers(-127, 128, (50, 64)), np.full((1, 64), 127),
                        np.full((1, 64), -127)])
    assert qpack.layouts(w, np.zeros(8, np.int32), 42, 127) == [qpack.Layout.DSP,
                                                                  qpack.Layout.V7M]
    sums = qpack.mirror_dsp(x, qpack.pack(qpack.Layout.DSP, w), 8)
    assert np.array_equal(sums, x.astype(np.int64) @ w.astype(np.int64).T)


def test_layouts_refuse_what_the_kernels_cannot_do_exactly():
    w = np.full((8, 64), 127, np.int8)
    zero = np.zeros(8, np.int32)
    assert qpack.layouts(w, zero, 48, 127) == []                      # shift past 47
    assert qpack.layouts(w[:6], zero[:6], 42, 127) == []              # n_out % 4
    assert qpack.layouts(np.full((8, 68), 1, np.int8), zero, 42, 127) == []   # n_in > 64
    w128 = w.copy()
    w128[1, 0] = -128
    assert qpack.layouts(w128, zero, 42, 127) == []                   # DSP: |w_hi| <= 127
    big = np.full(8, 2**23, np.int32)                                 # 256 |bias| > 2^31
    assert qpack.layouts(w, big, 42, 127) == [qpack.Layout.V7M]
    assert qpack.layouts_s16(np.ones((4, 18), np.int8), 46) == [qpack.Layout.DSP,
                                                                 qpack.Layout.V7M]
    assert qpack.layouts_s16(np.ones((4, 21), np.int8), 46) == [qpack.Layout.DSP,
                                                                 qpack.Layout.V7M]
    assert qpack.layouts_s16(np.ones((6, 18), np.int8), 46) == []      # n_out % 4
    assert qpack.layouts_s16(np.ones((4, 18), np.int8), 48) == []      # shift past 47


def _half_away(p: int, shift: int) -> int:
    r = (abs(p) + 2 ** (shift - 1)) >> shift
    return -r if p < 0 else r


def test_dsp_layout_refused_where_its_half_up_rounding_could_meet_a_tie():
    # the DSP kernels round half up (SMMLA); a tie acc mult = (k + 1/2) 2^shift with acc < 0
    # rounds the other way: mult = 2^30 at shift 42 makes acc = -2^11 one
    acc, mult, shift = -2**11, 2**30, 42
    assert (acc * mult + 2 ** (shift - 1)) >> shift != _half_away(acc * mult, shift)
    w = np.full((8, 64), 1, np.int8)
    zero = np.zeros(8, np.int32)
    bound = np.full(8, 64 * 127, np.int64)
    tie = np.full(8, mult, np.int32)
    odd = tie + 1
    for kernel in ("qp_qdense_s8", "qp_qdense_s16_s8"):
        assert [k for k, _ in qpack.packings(kernel, w, zero, shift, tie, bound)] == \
            [qpack.Layout.V7M]
        assert [k for k, _ in qpack.packings(kernel, w, zero, shift, odd, bound)] == \
            [qpack.Layout.DSP, qpack.Layout.V7M]
    # the first acc that could tie is 2^(shift - 1 - v): reachable only at that bound
    assert qpack.ties_unreachable(tie, np.full(8, 2**11 - 1), shift)
    assert not qpack.ties_unreachable(tie, np.full(8, 2**11), shift)
    assert qpack.ties_unreachable(np.zeros(8, np.int32), bound, shift)
