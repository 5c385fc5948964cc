"""The quantised branch of `quadpilot export c` (the parser lives in export/cli.py)."""

from __future__ import annotations


def export_quantized(args) -> int:
    from quadpilot.export.c_export import export_c_quantized
    if (args.calibration is None) == (args.calibrate_from_sim is None):
        raise ValueError(f"--quantize {args.quantize} needs one of --calibration obs.npy or "
                         f"--calibrate-from-sim N")
    written, report = export_c_quantized(args.onnx, args.out, args.quantize, args.calibration,
                                         args.calibrate_from_sim, args.prefix,
                                         with_runtime=args.with_runtime)
    for path in written:
        print(f"wrote {path}")
    for line in report.lines():
        print(line)
    return 0
