"""`quadpilot px4-sitl`: the policy flown inside PX4's own SITL (firmware_sim/PX4.md)."""

from __future__ import annotations

from pathlib import Path

from quadpilot.base.cli_args import UsageError, integer, output_file, output_folder
from quadpilot.firmware_sim.px4_mocap import ESTIMATES

SCENARIO_NAMES = ("hover", "step", "square")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "px4-sitl", help="fly the policy as a PX4 module in PX4 SITL (SIH quadrotor)",
        description="Exports the policy as a PX4 external module, builds PX4 SITL with it, starts "
                    "PX4 headless with the SIH quadrotor, takes off with PX4's controllers, hands "
                    "over to the module's flight mode over MAVLink (127.0.0.1), flies the "
                    "scenario and replays the module's step log through the Python reference. "
                    "--controller stock flies the same targets with PX4's own controllers "
                    "(Offboard). Exit 0 when flown without failsafe or non-finite values (and, "
                    "for the module, 0 mismatches), 1 otherwise.")
    p.add_argument("--px4", required=True, metavar="PX4_DIR", help="PX4-Autopilot tree")
    p.add_argument("--policy", metavar="DIR", default=None,
                   help="`quadpilot export all` / `export c` folder (float or --quantize), or "
                        "a checkpoint or ONNX file; needed for --controller quadpilot")
    p.add_argument("--scenario", required=True, choices=SCENARIO_NAMES,
                   help="hover 30 s; step 1 m in x, y, z; square 1 m at 0.5 m/s (PX4.md)")
    p.add_argument("--controller", choices=("quadpilot", "stock"), default="quadpilot",
                   help="the module (default) or PX4's stock multicopter controllers")
    p.add_argument("--estimate", choices=ESTIMATES, default="gps",
                   help="PX4's position source: gps (SIH's simulated GNSS, the default) or "
                        "mocap (SIH's truth fed back as external vision, as a motion-capture "
                        "room would: firmware_sim/PX4.md)")
    p.add_argument("--json", metavar="OUT.json", dest="json_out", default=None,
                   help="report to write (figures, the bit-exact replay, versions)")
    p.add_argument("--instance", type=integer(0, 9), default=0,
                   help="PX4 instance 0..9 (MAVLink on 127.0.0.1:14540+N; default 0)")
    p.add_argument("--build-python", default=None, metavar="PYTHON",
                   help="interpreter with PX4's build requirements (its folder goes first on "
                        "PATH for make; default: PATH as it is)")
    p.add_argument("--run-dir", default=None, metavar="DIR",
                   help="where PX4 runs and logs (default: a new folder in the build cache)")
    p.set_defaults(func=run)


def run(args) -> int:
    if not Path(args.px4).is_dir():
        raise UsageError(f"--px4 {args.px4!r} is not a folder")
    if args.controller == "quadpilot":
        if args.policy is None:
            raise UsageError("--controller quadpilot needs --policy")
        if not Path(args.policy).exists():
            raise UsageError(f"--policy {args.policy!r} does not exist")
    if args.json_out is not None:
        output_file("--json", args.json_out, {"--policy": args.policy} if args.policy else None)
    if args.run_dir is not None:
        output_folder("--run-dir", args.run_dir)
    if args.build_python is not None and not Path(args.build_python).is_file():
        raise UsageError(f"--build-python {args.build_python!r} does not exist")
    from quadpilot.firmware_sim.px4_sitl import run_px4_sitl, write_report
    report = run_px4_sitl(args.px4, args.policy, args.scenario, args.controller,
                          instance=args.instance, build_python=args.build_python,
                          run_dir=args.run_dir, estimate=args.estimate)
    if args.json_out is not None:
        write_report(report, args.json_out)
    f = report["figures"]
    line = (f"px4-sitl {args.controller} {args.scenario} ({args.estimate}): rms {f['rms_m']} m, "
            f"failsafes {f['failsafes']}, motor std {f['motor_command_std']}")
    if args.controller == "quadpilot":
        m = report["module"]
        line += (f", {m['bit_exact_checked_steps']} steps replayed, {m['mismatches']} mismatches, "
                 f"inference {m['inference_us']} us")
    print(line)
    print("PASS" if report["passed"] else "FAIL")
    return 0 if report["passed"] else 1
