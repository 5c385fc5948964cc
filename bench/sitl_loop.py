"""Lockstep SITL (and PIL) speed vs the same scenario flown in-process: prints one JSON line.

    python bench/sitl_loop.py [--policy DIR] [--scenario hover] [--speed 0.2] [--steps 250]
                              [--repeats 3] [--pil]

With --pil the bare-metal image also flies on qemu's mps2-an386 over its UART (the same engine
and reference check), reported as pil_* keys with its ratio to SITL and to in-process.
Both flights use the same physics, seed and reference controller; the in-process one runs the
reference on the message-rounded state (`MessageReference` flown by the flight engine), the
SITL one has the compiled firmware in the loop over MAVLink/UDP and still computes the reference
every step for the bit-exact check. Repeats alternate the two; medians are reported. Without
--policy a random-weight checkpoint is exported (no trained policy is needed to measure the
loop).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import replace

from quadpilot.firmware_sim.reference import MessageReference
from quadpilot.firmware_sim.scenario import run_scenario
from quadpilot.sim.flight import fly
from quadpilot.sim.scenarios import scenario_task


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default=None)
    ap.add_argument("--scenario", default="hover")
    ap.add_argument("--speed", type=float, default=0.2)
    ap.add_argument("--steps", type=int, default=250)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--pil", action="store_true",
                    help="also fly the bare-metal image under qemu (processor-in-the-loop)")
    args = ap.parse_args(argv)
    if args.policy is None:
        from quadpilot.firmware_sim.testing import exported_policy
        args.policy = str(exported_policy())
    task = replace(scenario_task(args.scenario, args.speed), max_steps=args.steps)
    reference = MessageReference(args.policy)
    sitl, inproc, rtt_med, rtt_p99, mismatches = [], [], [], [], 0
    pil, pil_rtt, pil_rtt_p99 = [], [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        trace = fly(reference, task, 0, through_termination=True)
        inproc.append(trace.steps / (time.perf_counter() - t0))
        r = run_scenario(args.policy, args.scenario, args.speed, steps=args.steps,
                         through_termination=True, prove=False)
        sitl.append(r["steps"] / r["wall_s"])
        rtt_med.append(r["rtt_median_ms"])
        rtt_p99.append(r["rtt_p99_ms"])
        mismatches += r["mismatches"]
        if args.pil:
            from quadpilot.firmware_sim.pil_flight import run_pil
            q = run_pil(args.policy, args.scenario, args.speed, steps=args.steps,
                        through_termination=True, prove=False, count_steps=0)
            pil.append(q["steps"] / q["wall_s"])
            pil_rtt.append(q["rtt_median_ms"])
            pil_rtt_p99.append(q["rtt_p99_ms"])
            mismatches += q["mismatches"]
    s, p = statistics.median(sitl), statistics.median(inproc)
    extra = {}
    if pil:
        q = statistics.median(pil)
        extra = {"pil_steps_per_s": round(q, 1), "pil_ratio_vs_sitl": round(q / s, 3),
                 "pil_ratio_vs_inprocess": round(q / p, 3),
                 "pil_rtt_median_ms": round(statistics.median(pil_rtt), 3),
                 "pil_rtt_p99_ms": round(statistics.median(pil_rtt_p99), 3)}
    print(json.dumps({
        "bench": "sitl_loop", "scenario": args.scenario, "speed": args.speed,
        "steps": args.steps, "repeats": args.repeats,
        "sitl_steps_per_s": round(s, 1), "inprocess_steps_per_s": round(p, 1),
        "ratio": round(s / p, 3), "rtt_median_ms": round(statistics.median(rtt_med), 4),
        "rtt_p99_ms": round(statistics.median(rtt_p99), 4), "mismatches": mismatches, **extra,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
