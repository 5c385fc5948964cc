"""One SITL flight of a scenario, its end-to-end proof, and the JSON report (cli, bench, tests)."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from quadpilot.firmware_sim.build import firmware_binary
from quadpilot.firmware_sim.link import read_signing_key
from quadpilot.firmware_sim.reference import MessageReference, fly_reference
from quadpilot.firmware_sim.sitl import LockstepFlight, SitlLink
from quadpilot.train.evaluate import flight_metrics, scenario_task


def percentile_ms(x: np.ndarray, q: float) -> float | None:
    return float(np.percentile(x, q) * 1e3) if len(x) else None


def run_scenario(policy_dir, scenario: str, speed: float = 0.2, seed: int = 0, *,
                 realtime: bool = False, steps: int | None = None, sysid: int = 1,
                 failsafe_ms: int = 200, signing_key_file=None, sanitize: bool = False,
                 binary=None, proxy_factory=None, before_step=None,
                 step_timeout_s: float = 0.1, max_resends: int = 50, prove: bool = True,
                 through_termination: bool = False) -> dict:
    """Fly `scenario` over SITL and return the report (see the keys below)."""
    if steps is not None and steps <= 0:
        raise ValueError(f"--steps must be positive, got {steps}")
    task = scenario_task(scenario, speed)
    if steps is not None:
        task = replace(task, max_steps=steps)
    reference = MessageReference(policy_dir)
    binary = Path(binary) if binary else firmware_binary(policy_dir, sanitize=sanitize)
    key = read_signing_key(signing_key_file) if signing_key_file else None
    link = SitlLink(binary, sysid, failsafe_ms, key, signing_key_file, proxy_factory)
    with link:
        flight = LockstepFlight(link, reference, task, seed, realtime, step_timeout_s,
                                max_resends, before_step, through_termination)
        res = flight.run()
    fw_counters = link.fw.total_counters()
    report = {
        "scenario": scenario, "speed": speed, "seed": seed, "realtime": realtime,
        "lockstep": not realtime, "signing": key is not None, "sanitized": sanitize,
        "steps": res.trace.steps,
        "terminated_at_step": flight.terminated_step,
        "through_termination": through_termination,
        "bit_exact_steps": res.bit_exact_steps,
        "mismatches": res.mismatches,
        "first_mismatch": res.first_mismatch,
        "rtt_median_ms": percentile_ms(res.rtt_s, 50),
        "rtt_p99_ms": percentile_ms(res.rtt_s, 99),
        "wall_s": res.wall_s,
        "steps_per_s": res.trace.steps / res.wall_s if res.wall_s > 0 else None,
        "sim_counters": {**res.sim_counters, **link.ep.counters},
        "firmware_counters": fw_counters,
        "firmware_status_counters": res.firmware_status_counters,
        "firmware_restarts": link.fw.restarts,
        "firmware_exit_codes": link.fw.exit_codes,
        "proxy_counters": link.proxy.counters if link.proxy else None,
        "metrics": flight_metrics(res.trace) if res.trace.steps else None,
        "firmware": str(binary),
    }
    if prove:
        t0 = time.perf_counter()
        ref = fly_reference(reference, task, seed, through_termination)
        ref_wall = time.perf_counter() - t0
        same_len = ref.position.shape == res.trace.position.shape
        report["end_to_end"] = {
            "positions_equal": bool(same_len and np.array_equal(ref.position, res.trace.position)),
            "pwm_equal": bool(ref.pwm.shape == res.trace.pwm.shape and np.array_equal(
                ref.pwm.view(np.uint32), res.trace.pwm.view(np.uint32))),
            "reference_steps": ref.steps,
            "positions_compared": int(min(len(ref.position), len(res.trace.position))),
            "reference_wall_s": ref_wall,
            "reference_steps_per_s": ref.steps / ref_wall if ref_wall > 0 else None,
        }
    report["trace"] = {"position_enu": res.trace.position.tolist(),
                       "pwm": res.trace.pwm.tolist()}
    return report
