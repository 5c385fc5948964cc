"""Lockstep PIL speed vs SITL and vs the in-process flight, same run: prints one JSON line.

    python bench/pil_loop.py [--policy DIR] [--scenario hover] [--speed 0.2] [--steps 250]
                             [--repeats 3]

All three flights use the same physics, seed and engine: in-process (the reference on the
message-rounded state), SITL (the Linux firmware over UDP) and PIL (the bare-metal image on
qemu's mps2-an386, over its UART), the last two with the reference computed every step for
the bit-exact check. Repeats alternate the three; medians are reported. `ratio` is PIL over
SITL steps per second. Without --policy a random-weight checkpoint is exported.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from quadpilot.firmware_sim.pil import run_pil  # noqa: E402
from quadpilot.firmware_sim.reference import MessageReference  # noqa: E402
from quadpilot.firmware_sim.scenario import run_scenario  # noqa: E402
from quadpilot.sim.flight import fly  # noqa: E402
from quadpilot.sim.scenarios import scenario_task  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default=None)
    ap.add_argument("--scenario", default="hover")
    ap.add_argument("--speed", type=float, default=0.2)
    ap.add_argument("--steps", type=int, default=250)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    if args.policy is None:
        from quadpilot.firmware_sim.testing import exported_policy
        args.policy = str(exported_policy())
    task = replace(scenario_task(args.scenario, args.speed), max_steps=args.steps)
    reference = MessageReference(args.policy)
    pil, sitl, inproc, rtt_med, mismatches = [], [], [], [], 0
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        trace = fly(reference, task, 0, through_termination=True)
        inproc.append(trace.steps / (time.perf_counter() - t0))
        s = run_scenario(args.policy, args.scenario, args.speed, steps=args.steps,
                         through_termination=True, prove=False)
        sitl.append(s["steps"] / s["wall_s"])
        r = run_pil(args.policy, args.scenario, args.speed, steps=args.steps,
                    through_termination=True, prove=False, count_steps=0)
        pil.append(r["steps"] / r["wall_s"])
        rtt_med.append(r["rtt_median_ms"])
        mismatches += r["mismatches"] + s["mismatches"]
    p, s, i = (statistics.median(x) for x in (pil, sitl, inproc))
    print(json.dumps({
        "bench": "pil_loop", "scenario": args.scenario, "speed": args.speed,
        "steps": args.steps, "repeats": args.repeats,
        "pil_steps_per_s": round(p, 1), "sitl_steps_per_s": round(s, 1),
        "inprocess_steps_per_s": round(i, 1), "ratio": round(p / s, 3),
        "ratio_vs_inprocess": round(p / i, 3),
        "pil_rtt_median_ms": round(statistics.median(rtt_med), 3), "mismatches": mismatches,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
