"""`quadpilot export onnx|c|all`: checkpoint -> ONNX -> C; `quadpilot contract show`."""

from __future__ import annotations

import argparse
from pathlib import Path

from quadpilot.base.cli_args import UsageError, input_file, integer, output_file, output_folder
from quadpilot.sim.airframe import AIRFRAME_HELP, airframe_arg
from quadpilot.export.onnx_options import DEFAULT_OPSET, EXPORTERS, OPSETS

C_FILES = ("policy.h", "policy.c")


def _check_airframe(args, source: str) -> None:
    """With --airframe, the checkpoint or ONNX file must have been made for it (one line)."""
    if args.airframe is None:
        return
    from quadpilot.sim.contract import check_contract
    if source.endswith(".onnx"):
        import onnx
        meta = {p.key: p.value for p in onnx.load(source, load_external_data=False).metadata_props}
        found, what = meta.get("contract_hash"), f"ONNX file {source!r}"
        if found is None:
            raise ValueError(f"--airframe: {what} carries no quadpilot contract to check")
    else:
        from quadpilot.train.checkpoint import load_checkpoint
        found, what = load_checkpoint(source)["contract_hash"], f"checkpoint {source!r}"
    check_contract(found, what, airframe=args.airframe)


def _onnx(args) -> int:
    input_file("checkpoint", args.checkpoint)
    output_file("--out", args.out, {"checkpoint": args.checkpoint})
    _check_airframe(args, args.checkpoint)
    from quadpilot.export.onnx_export import export_onnx
    for path in export_onnx(args.checkpoint, args.out, exporter=args.exporter, opset=args.opset):
        print(f"wrote {path}")
    return 0


def _c(args) -> int:
    input_file("onnx", args.onnx)
    out = output_folder("--out", args.out, must_exist=True)
    for name in C_FILES:
        output_file("--out", out / name, {"onnx": args.onnx})
    _check_airframe(args, args.onnx)
    if args.quantize:
        if args.contract:
            raise ValueError("--quantize takes quadpilot's own ONNX policies: no --contract")
        from quadpilot.export.quantize.cli import export_quantized
        return export_quantized(args)
    if (args.calibration or args.calibrate_from_sim is not None or args.accept_degradation
            or args.check_episodes is not None):
        raise ValueError("--calibration, --calibrate-from-sim, --check-episodes and "
                         "--accept-degradation need --quantize int8 or int16x8")
    from quadpilot.export.c_export import export_c
    for path in export_c(args.onnx, out, args.contract, args.prefix,
                         with_runtime=args.with_runtime):
        print(f"wrote {path}")
    return 0


def _contract_show(args) -> int:
    from quadpilot.export.onnx_graph import load_program
    from quadpilot.export.policy_contract import describe, load_contract
    contract = load_contract(args.contract) if args.contract else None
    program = load_program(args.onnx, contract)
    print(f"{args.onnx}: ONNX opset {program.opset}, input {program.input!r}")
    print(describe(program.contract))
    if program.dropped_outputs:
        print(f"not part of the policy (dropped): graph outputs "
              f"{', '.join(repr(o) for o in program.dropped_outputs)}")
    return 0


def _all(args) -> int:
    input_file("checkpoint", args.checkpoint)
    out = output_folder("--out", args.out)
    if out.is_dir():
        for name in ("policy.onnx", *C_FILES):
            output_file("--out", out / name, {"checkpoint": args.checkpoint})
    _check_airframe(args, args.checkpoint)
    from quadpilot.export.c_export import export_c
    from quadpilot.export.onnx_export import build_onnx, write_onnx_files
    files = build_onnx(args.checkpoint, exporter=args.exporter, opset=args.opset)
    out.mkdir(exist_ok=True)
    onnx_path = write_onnx_files(files, out / "policy.onnx")[0]
    for path in [onnx_path] + export_c(onnx_path, out, with_runtime=args.with_runtime):
        print(f"wrote {path}")
    return 0


def _px4(args) -> int:
    source = Path(args.policy)
    if not source.exists():
        raise UsageError(f"policy {str(source)!r} does not exist")
    if args.contract is not None:
        input_file("--contract", args.contract)
    out = output_folder("--out", args.out)
    if out.resolve() == source.resolve() or source.resolve() in out.resolve().parents:
        raise UsageError(f"--out {str(out)!r} would write into the policy {str(source)!r}")
    from quadpilot.export.px4.generate import build_module, write_module
    files, record = build_module(source, args.contract)
    out.mkdir(exist_ok=True)
    written = write_module(files, out)
    print(f"wrote {len(written)} files under {out}: PX4 module {record['module']!r} "
          f"({record['layout']} layout, {'int8' if record['quantized'] else 'float'} policy)")
    print(f"build: make px4_sitl_default EXTERNAL_MODULES_LOCATION={out.resolve()}")
    return 0


def _exporter_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--exporter", choices=EXPORTERS, default="dynamo",
                   help="torch.onnx exporter (default: dynamo, torch's default)")
    p.add_argument("--opset", type=integer(OPSETS[0], OPSETS[-1]), default=DEFAULT_OPSET,
                   help=f"ONNX opset, {OPSETS[0]} to {OPSETS[-1]} (default {DEFAULT_OPSET})")


def _airframe_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--airframe", type=airframe_arg, default=None,
                   help=AIRFRAME_HELP + "; checked: the input must have been made for it")


def _runtime_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--with-runtime", action="store_true",
                   help="also write the c_runtime sources beside policy.c, so the folder "
                        "compiles on its own (c_runtime/README.md has the cc line)")


def register(subparsers) -> None:
    parser = subparsers.add_parser("export", help="export a checkpoint to ONNX and C")
    sub = parser.add_subparsers(dest="export_command", required=True, metavar="FORMAT")
    p = sub.add_parser("onnx", help="checkpoint -> ONNX (normalise, actor, Beta mean, PWM)")
    p.add_argument("checkpoint", help="checkpoint.pt written by `quadpilot train`")
    p.add_argument("--out", required=True, help="ONNX file to write")
    _exporter_options(p)
    _airframe_option(p)
    p.set_defaults(func=_onnx)
    p = sub.add_parser("c", help="any feed-forward ONNX -> policy.h + policy.c (reads the ONNX "
                       "file only)")
    p.add_argument(
        "onnx", help="ONNX file: ours (`quadpilot export onnx`) or any feed-forward actor"
    )
    p.add_argument("--out", required=True, help="existing folder for policy.h and policy.c")
    _contract_option(p)
    p.add_argument("--prefix", default="quadpilot",
                   help="C name prefix: NAME_policy(), NAME_OBS_DIM, ... in NAME_policy.h/.c "
                        "(default: quadpilot_policy(), QP_*, policy.h/.c)")
    p.add_argument("--quantize", choices=("int8", "int16x8"), default=None,
                   help="integer policy: int8 weights, int8 or int16 activations (needs "
                        "--calibration or --calibrate-from-sim); also writes policy_qdq.onnx "
                        "and quantization.json")
    p.add_argument("--calibration", default=None,
                   help="observations .npy (N, obs_dim) for the activation ranges")
    p.add_argument("--calibrate-from-sim", type=int, default=None, metavar="N",
                   help="calibrate on N steps of flights of the policy itself (chapter-5 "
                        "flights, random starts, the perturbed fleet, wind, recovery)")
    p.add_argument("--check-episodes", type=integer(1, 10_000), default=None, metavar="N",
                   help="random starts the closed-loop check flies with the quantised and "
                        "the float policy (default 100)")
    p.add_argument("--accept-degradation", action="store_true",
                   help="write the quantised policy even when its closed-loop success is "
                        "more than 0.01 below the float's (else exit status 3, nothing "
                        "written)")
    _runtime_option(p)
    _airframe_option(p)
    p.set_defaults(func=_c)
    p = sub.add_parser("all", help="checkpoint -> DIR/policy.onnx, DIR/policy.h, DIR/policy.c")
    p.add_argument("checkpoint", help="checkpoint.pt written by `quadpilot train`")
    p.add_argument("--out", required=True,
                   help="output folder (created if missing; its parent must exist)")
    _exporter_options(p)
    _runtime_option(p)
    _airframe_option(p)
    p.set_defaults(func=_all)
    p = sub.add_parser("px4", help="a PX4 external module flying the policy (export/px4/README.md)")
    p.add_argument("policy", help="checkpoint.pt, an ONNX file, or a `quadpilot export c` folder "
                   "(float or --quantize)")
    p.add_argument("--out", required=True, help="module folder to write (created if missing; "
                   "build with EXTERNAL_MODULES_LOCATION=DIR)")
    _contract_option(p)
    p.set_defaults(func=_px4)
    parser = subparsers.add_parser("contract", help="the I/O contract of a policy")
    sub = parser.add_subparsers(dest="contract_command", required=True)
    p = sub.add_parser("show", help="print the contract an ONNX file carries or implies")
    p.add_argument("onnx", help="ONNX file to read")
    _contract_option(p)
    p.set_defaults(func=_contract_show)


def _contract_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--contract", help="declared contract file (.toml or .json, format in "
                   "c_runtime/README.md); default: the file's quadpilot metadata, else the "
                   "generic obs[N_in] -> act[N_out]")
