"""`export all --with-runtime`: the output folder compiles and runs on its own with the
program and the cc line of c_runtime/README.md, and computes what the numpy reference does."""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from quadpilot.cli import main
from quadpilot.export.reference import ReferencePolicy
from quadpilot.base.resources import c_runtime_dir, shipped_policy

README = c_runtime_dir() / "README.md"


def readme_program_and_line() -> tuple[str, str]:
    text = README.read_text()
    program = re.search(r"```c\n(.*?)```", text, re.S).group(1)
    line = re.search(r"^    (cc .*-o policy_demo main\.c DIR/\*\.c.*)$", text, re.M).group(1)
    return program, line


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_with_runtime_folder_builds_alone_with_the_readme_line(tmp_path):
    out = tmp_path / "DIR"
    assert main(["export", "all", str(shipped_policy()), "--out", str(out), "--with-runtime",
                 "--exporter", "torchscript"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"policy.c", "policy.h", "qp_kernels.h", "qp_dense.c", "qp_tanh.c"} <= names
    program, line = readme_program_and_line()
    (tmp_path / "main.c").write_text(program)
    # Only DIR and main.c: nothing of the checkout or the installed package is on the line.
    res = subprocess.run(["sh", "-c", line], cwd=tmp_path, capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    assert "c_runtime" not in line and not any(w.startswith("-I") and w != "-IDIR"
                                               for w in shlex.split(line))
    pwm_c = np.array(res.stdout.split("PWM % ")[1].split(), dtype=np.float64)
    obs_dim = int(re.search(r"#define QP_OBS_DIM (\d+)", (out / "policy.h").read_text())[1])
    obs = np.zeros((1, obs_dim), np.float32)
    obs[0, [3, 7, 11]] = 1.0  # QP_OBS_ROTATION + 0, 4, 8: level
    pwm_ref = ReferencePolicy(out / "policy.onnx")(obs)[0]
    np.testing.assert_allclose(pwm_c, pwm_ref, atol=6e-5)
    assert res.stdout.startswith("status 0")


def test_without_runtime_only_the_policy_is_written(tmp_path):
    onnx_dir = tmp_path / "a"
    assert main(["export", "all", str(shipped_policy()), "--out", str(onnx_dir),
                 "--exporter", "torchscript"]) == 0
    assert sorted(p.name for p in onnx_dir.iterdir()) == ["policy.c", "policy.h", "policy.onnx"]
    assert Path(onnx_dir / "policy.c").read_text().count("#include") >= 2
