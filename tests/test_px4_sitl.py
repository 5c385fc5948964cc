"""PX4 SITL flights (marked px4): the policy's module inside PX4 with the SIH quadrotor, and the
same flight with PX4's stock controllers. They need a PX4-Autopilot tree that builds
px4_sitl_default (firmware_sim/PX4.md): QUADPILOT_PX4_ROOT=/path/to/PX4-Autopilot; optional
QUADPILOT_PX4_PYTHON, an interpreter with PX4's build requirements; QUADPILOT_PX4_POLICY, the
policy to fly (default: the shipped policy, made for another airframe: flown for the bit-exact
check, not for the figures)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from quadpilot.cli import main as quadpilot_main
from quadpilot.base.resources import shipped_policy

PX4_ROOT = os.environ.get("QUADPILOT_PX4_ROOT")
pytestmark = [pytest.mark.px4,
              pytest.mark.skipif(not PX4_ROOT, reason="QUADPILOT_PX4_ROOT is not set (PX4 tree)")]


def fly(tmp_path, scenario, controller="quadpilot", estimate="gps", policy=None) -> dict:
    out = tmp_path / f"{controller}-{scenario}-{estimate}.json"
    args = ["px4-sitl", "--px4", PX4_ROOT, "--scenario", scenario, "--controller", controller,
            "--estimate", estimate, "--json", str(out),
            "--run-dir", str(tmp_path / f"run-{controller}-{scenario}-{estimate}")]
    if controller == "quadpilot":
        args += ["--policy", policy or os.environ.get("QUADPILOT_PX4_POLICY",
                                                      str(shipped_policy()))]
    if os.environ.get("QUADPILOT_PX4_PYTHON"):
        args += ["--build-python", os.environ["QUADPILOT_PX4_PYTHON"]]
    code = quadpilot_main(args)
    assert out.is_file(), f"px4-sitl exited {code} without a report"
    return json.loads(out.read_text())


def test_module_hover_is_bit_exact_inside_px4(tmp_path):
    report = fly(tmp_path, "hover")
    m = report["module"]
    assert m["bit_exact_checked_steps"] > 100
    assert m["mismatches"] == 0, m["first_mismatch"]
    assert m["non_finite_logged"] == 0
    assert Path(report["run_dir"], "quadpilot_control.log").is_file()


def test_mocap_estimate_follows_the_truth_and_the_module_stays_bit_exact(tmp_path):
    """The airframe's step policy on the mocap feed: PX4's estimate within 3 cm of SIH's
    truth (4-15 cm with GPS), the module bit-exact. The 5 cm hover itself is not asserted:
    SIH's armed IMU noise holds EKF2's roll 0.7 deg off and every controller 10-20 cm off north
    (firmware_sim/PX4.md); with SIH's disarmed noise both controllers meet it."""
    report = fly(tmp_path, "hover", estimate="mocap", policy=str(shipped_policy("step_px4_sih")))
    f, m = report["figures"], report["module"]
    assert report["passed"] and m["mismatches"] == 0 and f["failsafes"] == 0
    assert report["mocap"]["poses_sent"] > 1000
    g = f["ground_truth"]["estimate_minus_truth_position_rms_m"]
    assert max(g) < 0.03, g
    assert f["rms_m"] < 0.1, f["rms_per_axis_m"]


def test_step_policy_steps_without_overshooting_in_px4(tmp_path):
    report = fly(tmp_path, "step", estimate="mocap", policy=str(shipped_policy("step_px4_sih")))
    assert report["passed"] and report["module"]["mismatches"] == 0
    for step in report["figures"]["steps"]:
        assert step["settling_s"] is not None and step["overshoot_pct"] <= 20.0, step


def test_stock_hover_flies(tmp_path):
    report = fly(tmp_path, "hover", "stock")
    assert report["figures"]["failsafes"] == 0 and report["figures"]["samples"] > 1000


def test_adapter_compiles_with_px4s_own_command_line(tmp_path):
    # The C++ adapter, compiled as PX4's build compiles the module (compile_commands.json of
    # the tree's SITL build, the module's flags appended as its CMakeLists.txt does).
    import shlex
    import subprocess
    from quadpilot.export.px4.flags import MODULE_FLAGS
    commands = Path(PX4_ROOT, "build", "px4_sitl_default", "compile_commands.json")
    if not commands.is_file():
        pytest.skip("the PX4 tree has no SITL build yet (compile_commands.json)")
    entries = json.loads(commands.read_text())
    cmd = next((e["command"] for e in entries
                if e["file"].endswith("src/quadpilot_control/quadpilot_control.cpp")), None)
    if cmd is None:
        pytest.skip("the PX4 build was configured without the module")
    out = tmp_path / "mod"
    assert quadpilot_main(["export", "px4", str(shipped_policy()), "--out", str(out)]) == 0
    mod = out / "src" / "quadpilot_control"
    args = shlex.split(cmd)
    args = args[:args.index("-o")] + [*MODULE_FLAGS, f"-I{mod}", f"-I{mod / 'policy'}", "-o",
                                      str(tmp_path / "adapter.o"), "-c",
                                      str(mod / "quadpilot_control.cpp")]
    result = subprocess.run(args, capture_output=True, text=True, cwd=commands.parent)
    assert result.returncode == 0, result.stderr[-2000:]
