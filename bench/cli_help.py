"""How long `quadpilot --help` and every sub-command's `--help` take, as a user runs them.

Each is a fresh process (interpreter start included), the median of --repeat runs. The
baseline, measured in the same run, is what the parsers used to pay: a fresh interpreter
importing torch, onnx and matplotlib. Prints one JSON line.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

HELPS = [[], ["train"], ["eval"], ["export"], ["export", "onnx"], ["export", "c"],
         ["export", "all"], ["sitl"], ["demo"], ["experiment"], ["experiment", "thesis"],
         ["report"]]
HEAVY = "import torch, onnx, matplotlib.pyplot"


def wall(cmd: list[str], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs of each command (median)")
    args = parser.parse_args()
    cli = [sys.executable, "-m", "quadpilot.cli"]
    helps = {" ".join(["quadpilot", *h, "--help"]): wall([*cli, *h, "--help"], args.repeat)
             for h in HELPS}
    baseline = wall([sys.executable, "-c", HEAVY], args.repeat)
    top = helps["quadpilot --help"]
    slowest = max(helps, key=helps.get)
    print(json.dumps({"bench": "cli_help", "quadpilot_help_s": round(top, 3),
                      "slowest": slowest, "slowest_s": round(helps[slowest], 3),
                      "baseline_heavy_imports_s": round(baseline, 3),
                      "ratio_slowest_vs_baseline": round(helps[slowest] / baseline, 3),
                      "under_1_s": all(t < 1.0 for t in helps.values()), "repeat": args.repeat}))


if __name__ == "__main__":
    main()
