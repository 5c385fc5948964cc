"""Fly a scenario in SITL: the flight, its end-to-end proof, and the JSON report (cli, demo,
bench)."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from quadpilot.firmware_sim.build import check_policy_airframe, firmware_binary
from quadpilot.firmware_sim.link import read_signing_key
from quadpilot.firmware_sim.reference import MessageReference
from quadpilot.firmware_sim.sitl import BitExactCheck, FirmwareController, SitlLink
from quadpilot.sim.flight import FlightTrace, fly
from quadpilot.sim.metrics import flight_metrics
from quadpilot.sim.scenarios import scenario_task
from quadpilot.sim.vehicle import VehicleParams


def percentile_ms(x: np.ndarray, q: float) -> float | None:
    return float(np.percentile(x, q) * 1e3) if len(x) else None


def scenario_steps_task(scenario: str, speed: float, steps: int | None, airframe=None):
    """The scenario's task on the airframe (None: ardrone2), optionally cut to `steps` steps."""
    if steps is not None and steps <= 0:
        raise ValueError(f"--steps must be positive, got {steps}")
    vehicle = VehicleParams() if airframe is None else VehicleParams(airframe=airframe)
    task = scenario_task(scenario, speed, vehicle=vehicle)
    return replace(task, max_steps=steps) if steps is not None else task


def fly_over_link(
    link, reference: MessageReference, task, seed: int, *, realtime: bool = False, before_step=None,
    step_timeout_s: float = 0.1, max_resends: int = 50, prove: bool = True,
    through_termination: bool = False
) -> tuple[dict, FlightTrace]:
    """Fly `task` with the firmware behind `link` (SITL over UDP, PIL over a serial stream) as
    the flight engine's controller, every command checked bit for bit -> (the report keys both
    share, the trace)."""
    firmware = FirmwareController(link, task.control_hz, realtime, step_timeout_s,
                                  max_resends, before_step)
    check = BitExactCheck(reference, firmware.period_us)
    t0 = time.perf_counter()
    trace = fly(firmware, task, seed, [check], through_termination)
    wall = time.perf_counter() - t0
    rtt = np.array(firmware.rtt_s)
    report = {
        "steps": trace.steps, "terminated_at_step": trace.terminated_step,
        "through_termination": through_termination, "bit_exact_steps": check.exact,
        "mismatches": check.mismatches, "first_mismatch": check.first_mismatch,
        "rtt_median_ms": percentile_ms(rtt, 50), "rtt_p99_ms": percentile_ms(rtt, 99),
        "wall_s": wall, "steps_per_s": trace.steps / wall if wall > 0 else None,
        "sim_counters": {**firmware.c.as_dict(), **link.ep.counters},
        "firmware_status_counters": dict(firmware.status_counters),
        "metrics": flight_metrics(trace) if trace.steps else None
    }
    if prove:
        report["end_to_end"] = end_to_end(trace, reference, task, seed, through_termination)
    return report, trace


def run_scenario(policy_dir, scenario: str, speed: float = 0.2, seed: int = 0, *,
                 realtime: bool = False, steps: int | None = None, sysid: int = 1,
                 failsafe_ms: int = 200, signing_key_file=None, sanitize: bool = False,
                 binary=None, proxy_factory=None, before_step=None,
                 step_timeout_s: float = 0.1, max_resends: int = 50, prove: bool = True,
                 through_termination: bool = False, gcs=None, airframe=None) -> dict:
    """Fly `scenario` over SITL on the airframe (None: ardrone2) and return the report (see the
    keys below); `gcs` (a link.GcsEndpoint) attaches a ground station to the firmware."""
    check_policy_airframe(policy_dir, airframe)
    task = scenario_steps_task(scenario, speed, steps, airframe)
    reference = MessageReference(policy_dir)
    binary = Path(binary) if binary else firmware_binary(policy_dir, sanitize=sanitize,
                                                         airframe=airframe)
    key = read_signing_key(signing_key_file) if signing_key_file else None
    link = SitlLink(binary, sysid, failsafe_ms, key, signing_key_file, proxy_factory, gcs)
    with link:
        flown, trace = fly_over_link(link, reference, task, seed, realtime=realtime,
                                     before_step=before_step, step_timeout_s=step_timeout_s,
                                     max_resends=max_resends, prove=prove,
                                     through_termination=through_termination)
    report = {
        "scenario": scenario, "speed": speed, "seed": seed, "realtime": realtime,
        "lockstep": not realtime, "signing": key is not None, "sanitized": sanitize, **flown,
        "firmware_counters": link.fw.total_counters(), "firmware_restarts": link.fw.restarts,
        "firmware_exit_codes": link.fw.exit_codes,
        "proxy_counters": link.proxy.counters if link.proxy else None,
        "gcs": " ".join(gcs.flags()) if gcs else None,
        "firmware": str(binary),
    }
    report["trace"] = {"position_enu": trace.position.tolist(), "pwm": trace.pwm.tolist()}
    return report


def end_to_end(trace: FlightTrace, reference: MessageReference, task, seed: int,
               through_termination: bool) -> dict:
    """The whole flight against the in-process flight of the reference (same engine, physics
    and seed): equal position for position and command for command, or not."""
    t0 = time.perf_counter()
    ref = fly(reference, task, seed, through_termination=through_termination)
    ref_wall = time.perf_counter() - t0
    same_len = ref.position.shape == trace.position.shape
    return {
        "positions_equal": bool(same_len and np.array_equal(ref.position, trace.position)),
        "pwm_equal": bool(ref.pwm.shape == trace.pwm.shape and np.array_equal(
            ref.pwm.view(np.uint32), trace.pwm.view(np.uint32))),
        "reference_steps": ref.steps,
        "positions_compared": int(min(len(ref.position), len(trace.position))),
        "reference_wall_s": ref_wall,
        "reference_steps_per_s": ref.steps / ref_wall if ref_wall > 0 else None,
    }
