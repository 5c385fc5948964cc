"""`quadpilot px4-sitl`: one PX4 SITL flight (SIH quadrotor) with the policy's module or PX4's
stock controllers, and its JSON verdict.

quadpilot: export the module for the policy, stage and build PX4 with it, start PX4 headless,
start the module with its step log, take off with PX4's own controllers, hand over to the
module's mode, fly the scenario, replay the module's log through the Python reference (bit for
bit). stock: the same flight from the same build, handed over to PX4's Offboard mode instead.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import numpy as np

from quadpilot.base.artifacts import atomic_write_text, provenance
from quadpilot.firmware_sim import px4_flight, px4_mocap
from quadpilot.firmware_sim.px4_log import STEP_NAMES, read_log, replay
from quadpilot.firmware_sim.px4_process import (MODULE, Px4Error, Px4Process, build,
                                                check_tree, px4_revision)
from quadpilot.firmware_sim.px4_scenarios import SCENARIOS
from quadpilot.firmware_sim.px4_verdict import flight_figures
from quadpilot.base.resources import cache_dir

CONTROLLERS = ("quadpilot", "stock")
BOOT_TIMEOUT_S = 60.0


def _module_figures(run_dir: Path, record: dict, policy_dir: Path) -> dict:
    from quadpilot.export.px4.generate import module_reference
    from quadpilot.sim.contract import obs_dim
    log = read_log(run_dir / f"{MODULE}.log", obs_dim(record["layout"]))
    result = replay(log, module_reference(policy_dir), tuple(record["motor_sources"]),
                    record["command_scale"], record["layout"] == "integral")
    inf = log.inference_us.astype(float)
    counts = {name: int((log.status == i).sum()) for i, name in enumerate(STEP_NAMES)}
    return {
        "steps_logged": int(len(log.step)),
        "step_status_counts": {k: v for k, v in counts.items() if v},
        "bit_exact_checked_steps": result.checked_steps,
        "mismatches": result.mismatches,
        "first_mismatch": result.first_mismatch,
        "failsafe_steps": counts["policy_failsafe"] + counts["failsafe"],
        "non_finite_logged": int((~np.isfinite(np.concatenate(
            [log.obs, log.act, log.control], axis=1))).sum()),
        "inference_us": {"median": float(np.median(inf)), "p99": float(np.percentile(inf, 99)),
                         "max": float(inf.max())} if len(inf) else None,
        "step_us_median": float(np.median(log.step_us)) if len(inf) else None,
        "step_period_ms_median": float(np.median(np.diff(log.timestamp_us)) / 1e3)
        if len(inf) > 1 else None,
    }


def run_px4_sitl(px4_dir, policy, scenario_name: str, controller: str, *, instance: int = 0,
                 build_python: str | None = None, run_dir=None, estimate: str = "gps") -> dict:
    px4_dir = check_tree(px4_dir)
    scenario = SCENARIOS[scenario_name]
    run_dir = Path(run_dir) if run_dir else Path(tempfile.mkdtemp(
        prefix=f"{controller}-{scenario_name}-", dir=cache_dir("px4", "runs")))
    run_dir.mkdir(parents=True, exist_ok=True)
    record = None
    if controller == "quadpilot":
        from quadpilot.export.px4.generate import build_module
        files, record = build_module(policy)
        t0 = time.perf_counter()
        build(px4_dir, files, run_dir / "build.log", build_python)
        build_s = time.perf_counter() - t0
    else:
        build_s = None
        if not (px4_dir / "build" / "px4_sitl_default" / "bin" / "px4").exists():
            raise Px4Error(f"{px4_dir} has no SITL build: run once with --controller quadpilot "
                           f"(or make px4_sitl_default)")
    px4 = Px4Process(px4_dir, run_dir, instance)
    try:
        px4.start()
        px4.wait_for_log(r"Startup script returned successfully|Ready for takeoff", BOOT_TIMEOUT_S)
        mode_nav_state = None
        if controller == "quadpilot":
            px4.command(MODULE, "start", "-l", str(run_dir / f"{MODULE}.log"))
            m = px4.wait_for_log(r"registered: nav_state (\d+)", 20.0)
            mode_nav_state = int(m.group(1))
        link = px4_flight.Px4Link(px4.mavlink_port, estimate)
        px4_flight.take_off(link, BOOT_TIMEOUT_S)
        home = np.asarray(link.log.home_ned)
        hover = home + np.array([0.0, 0.0, -px4_flight.TAKEOFF_ALT_M])
        px4_flight.hand_over(link, controller, hover, mode_nav_state)
        t_switch = px4_flight.fly_targets(link, controller, scenario, hover)
        link.pump(0.2)
    finally:
        px4.stop()
    params = (px4_flight.FLIGHT_PARAMS + (px4_mocap.MOCAP_PARAMS if estimate == "mocap" else ())
              + (px4_flight.MODULE_PARAMS if controller == "quadpilot" else ()))
    report = {
        "controller": controller,
        "scenario": scenario_name,
        "estimate": estimate,
        "px4": {"tree": str(px4_dir), "revision": px4_revision(px4_dir), "instance": instance,
                "sim_model": "sihsim_quadx", "build_s": build_s,
                "params": {p.name: p.value for p in params}},
        "run_dir": str(run_dir),
        "takeoff_s": link.log.takeoff_s,
        "home_ned": list(link.log.home_ned),
        "hover_point_ned": [float(v) for v in hover],
        "figures": flight_figures(link.log, scenario, t_switch, hover),
        "provenance": provenance(),
    }
    if estimate == "mocap":
        o = link.mocap_origin
        report["mocap"] = {"rate_hz": px4_mocap.MOCAP_HZ, "poses_sent": link.mocap_sent,
                           "origin_lat_lon_alt": [o.lat_deg, o.lon_deg, o.alt_m]}
    if controller == "quadpilot":
        report["module"] = {k: record[k] for k in ("layout", "quantized", "policy_c_sha256",
                                                    "contract_hash", "failsafe_ms",
                                                    "setpoint_timeout_ms")}
        policy_dir = px4_dir / "build" / "quadpilot_external" / "src" / MODULE / "policy"
        report["module"] |= _module_figures(run_dir, record, policy_dir)
    report["passed"] = passed(report)
    return report


def passed(report: dict) -> bool:
    """Flown cleanly: no failsafe, no non-finite value; for the module also 0 mismatches and
    no step in its own failsafe (motors off: no accepted step for its failsafe time)."""
    f = report["figures"]
    ok = f["failsafes"] == 0 and f["non_finite_estimates"] == 0 and f["samples"] > 0
    if report["controller"] == "quadpilot":
        m = report["module"]
        ok = ok and m["mismatches"] == 0 and m["non_finite_logged"] == 0 \
            and m["bit_exact_checked_steps"] > 0 and m["failsafe_steps"] == 0
    return bool(ok)


def write_report(report: dict, path) -> None:
    atomic_write_text(path, json.dumps(report, indent=1, allow_nan=False) + "\n")
