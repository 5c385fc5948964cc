"""The quantised branch of `quadpilot export c` (the parser lives in export/cli.py)."""

from __future__ import annotations

import sys

EXIT_DEGRADED = 3
"""Exit status of a quantised export whose closed-loop check failed (nothing written); 2 is
bad input, 130 Ctrl-C."""


def export_quantized(args) -> int:
    from quadpilot.export.c_export import Degraded, export_c_quantized
    if (args.calibration is None) == (args.calibrate_from_sim is None):
        raise ValueError(f"--quantize {args.quantize} needs one of --calibration obs.npy or "
                         f"--calibrate-from-sim N")
    try:
        written, built = export_c_quantized(
            args.onnx, args.out, args.quantize, args.calibration, args.calibrate_from_sim,
            args.prefix, with_runtime=args.with_runtime, check_episodes=args.check_episodes,
            accept_degradation=args.accept_degradation)
    except Degraded as exc:
        print(f"quadpilot export: {exc}", file=sys.stderr)
        return EXIT_DEGRADED
    for path in written:
        print(f"wrote {path}")
    for line in built.lines():
        print(line)
    return 0
