"""`quadpilot demo`: the whole chain on the shipped policy.

checkpoint -> ONNX -> C -> firmware build -> SITL flights (hover, square at 0.2 m/s) over
MAVLink, each motor command compared bit for bit with the Python reference; one PIL hover flight
(the bare-metal Cortex-M4F image under qemu-system-arm, skipped with a line when qemu or
arm-none-eabi-gcc is missing); plus in-process comparison of the policy with the classical
baseline on every scenario of `eval --compare`.
"""

from __future__ import annotations

import sys
from pathlib import Path

from quadpilot.base.json_doc import json_bytes
from quadpilot.cli_args import UsageError, input_file
from quadpilot.resources import shipped_policy

SITL_FLIGHTS = (("hover", 0.2), ("square", 0.2))


def register(sub) -> None:
    p = sub.add_parser("demo", help="export, build and fly the shipped policy in SITL; print the verdict")
    p.add_argument("--out", default=str(Path("runs") / "demo"),
                   help="output folder (default: runs/demo under the current folder)")
    p.add_argument("--checkpoint", default=None, help="policy to fly (default: the shipped policy)")
    p.set_defaults(func=cmd_demo)


def comparison_lines(result: dict) -> list[str]:
    """`eval --compare` JSON -> one line per scenario: what decides it, policy vs baseline."""
    def cell(r: dict) -> str:
        if "success_rate" in r:
            return f"success {r['success_rate']:.2f}"
        ss = "/".join(f"{1000 * e:.1f}" for e in r["ss_abs_error_m"])
        text = f"{r['steps']:.0f} steps, rms {r['rms_error_m']:.3f} m, ss |err| {ss} mm"
        return text + f", pwm std <= {max(r['pwm_std']):.2f} %"
    tags = result["compare"]
    return [f"   {key:17s} {tags[0]}: {cell(pair[tags[0]])}\n"
            f"   {'':17s} {tags[1]}: {cell(pair[tags[1]])}" for key, pair in result["scenarios"].items()]


def pil_flight(policy_dir: Path, out: Path, verdicts: list) -> bool:
    """Flies hover on the emulated board (verdict appended); False when PIL cannot run here."""
    from quadpilot.artifacts import atomic_write_bytes, provenance
    from quadpilot.firmware_sim.pil import run_pil
    from quadpilot.firmware_sim.pil_link import qemu_available
    reason = qemu_available()
    if reason:
        print(f"   skipped: {reason}")
        return False
    report = run_pil(str(policy_dir), "hover", 0.2, 0, count_steps=0)
    report["provenance"] = provenance()
    path = out / "pil_hover_0.2.json"
    atomic_write_bytes(path, json_bytes(report))
    verdicts.append(report["mismatches"] == 0 and report["end_to_end"]["positions_equal"])
    print(f"   hover @ 0.2 m/s: {report['steps']} steps, {report['bit_exact_steps']} bit-exact, "
          f"flight equals the reference flight: {report['end_to_end']['positions_equal']}, "
          f"{report['steps_per_s']:.0f} steps/s; flash {report['flash_bytes']} B, "
          f"stack high-water {report['stack_high_water_bytes']} B -> {path}")
    return True


def cmd_demo(args) -> int:
    from quadpilot.export.c_export import export_c
    from quadpilot.export.onnx_export import export_onnx
    from quadpilot.firmware_sim.scenario import run_scenario
    from quadpilot.artifacts import atomic_write_bytes, provenance
    from quadpilot.train.checkpoint import load_checkpoint

    args.checkpoint = str(input_file("--checkpoint", args.checkpoint or shipped_policy()))
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {args.out!r} is a file, not a folder")
    load_checkpoint(args.checkpoint)  # one clear error if it is missing or foreign
    out.mkdir(parents=True, exist_ok=True)
    policy_dir = out / "policy"
    policy_dir.mkdir(exist_ok=True)
    print(f"1. export: {args.checkpoint}")
    onnx_path = export_onnx(args.checkpoint, policy_dir / "policy.onnx")[0]
    for path in [onnx_path, *export_c(onnx_path, policy_dir)]:
        print(f"   wrote {path}")
    print("2. SITL over MAVLink 2/UDP on 127.0.0.1 (firmware built from the generated C)")
    verdicts = []
    for scenario, speed in SITL_FLIGHTS:
        report = run_scenario(str(policy_dir), scenario, speed, 0)
        report["provenance"] = provenance()
        path = out / f"sitl_{scenario}_{speed:g}.json"
        atomic_write_bytes(path, json_bytes(report))
        exact = report["mismatches"] == 0 and report["end_to_end"]["positions_equal"]
        verdicts.append(exact)
        print(f"   {scenario} @ {speed} m/s: {report['steps']} steps, {report['bit_exact_steps']} "
              f"bit-exact, {report['mismatches']} mismatches, flight equals the reference flight: "
              f"{report['end_to_end']['positions_equal']}, rtt median {report['rtt_median_ms']:.3f} ms "
              f"-> {path}")
    print("3. PIL: the bare-metal Cortex-M4F image on qemu's mps2-an386, MAVLink 2 over its UART")
    pil_flown = pil_flight(policy_dir, out, verdicts)
    print("4. in-process comparison, learned policy vs classical baseline, same episodes "
          "(quadpilot eval --compare baseline --scenario all)")
    from argparse import Namespace
    from quadpilot.train.cli import compare
    path = out / "compare_baseline.json"
    result = compare(Namespace(checkpoint=args.checkpoint, compare="baseline", scenario="all",
                               speed=0.2, episodes=None, seed=0, stochastic=False, json=str(path),
                               plot=str(out / "plots")))
    print("\n".join(comparison_lines(result)))
    print(f"   -> {path}")
    verdict = "BIT-EXACT" if all(verdicts) else "MISMATCH"
    print(f"verdict: {verdict} (C firmware over MAVLink vs Python reference, "
          f"{len(SITL_FLIGHTS)} SITL flights{', 1 PIL flight' if pil_flown else ''}); "
          f"JSON in {out}, plots in {out / 'plots'}")
    sys.stdout.flush()
    return 0 if all(verdicts) else 1
