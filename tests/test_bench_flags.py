"""The simulator benches refuse a bad flag before any work: one line naming it, exit 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"


@pytest.mark.parametrize("script, args, flag", [
    ("time_to_hover.py", ["--reward", "nope"], "--reward"),
    ("time_to_hover.py", ["--seeds", "0"], "--seeds"),
    ("time_to_hover.py", ["--max-steps", "1e6"], "--max-steps"),
    ("time_to_hover.py", ["--keep", __file__], "--keep"),
    ("sim_throughput.py", ["--seconds", "nan"], "--seconds"),
    ("step_1m.py", ["--band", "nan"], "--band"),
    ("step_1m.py", ["--at", "-1"], "--at"),
    ("step_1m.py", ["no_such_checkpoint.pt"], "CHECKPOINT"),
])
def test_a_bad_flag_is_one_line_and_exit_2(tmp_path, script, args, flag):
    res = subprocess.run([sys.executable, str(BENCH / script), *args], capture_output=True,
                         text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and flag in lines[0], res.stderr
    assert res.stdout == "" and not any(tmp_path.iterdir())


@pytest.mark.parametrize("what, why", [
    ("text", "corrupt or truncated"),
    ("another_airframe", "made for airframe 'ardrone2'"),
])
def test_step_bench_refuses_a_checkpoint_it_cannot_fly_with_one_line(tmp_path, what, why):
    from quadpilot.base.resources import shipped_policy
    if what == "text":
        ck = tmp_path / "policy.pt"
        ck.write_text("*/ not a checkpoint\n")
    else:
        ck = shipped_policy()   # ardrone2's, flown on PX4's SIH airframe
    res = subprocess.run([sys.executable, str(BENCH / "step_1m.py"), str(ck), "--airframe",
                          "px4_sihsim_quadx"], capture_output=True, text=True, timeout=120,
                         cwd=tmp_path)
    assert res.returncode == 2 and res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and why in lines[0], res.stderr
