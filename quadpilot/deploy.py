"""Deployment of one controller: ONNX and C export, SITL on the hover and the 0.2 m/s square,
Cortex-M4F footprint. Each stage records its result or the reason it failed (the report shows
"n/a" with that reason) so one unavailable tool does not discard a finished training."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

from quadpilot.base.artifacts import atomic_write_bytes
from quadpilot.base.json_doc import json_bytes
from quadpilot.base.resources import c_runtime_dir
from quadpilot.sim.scenarios import flight_key

SITL_FLIGHTS = (("hover", 0.2), ("square", 0.2))
M4_SIZE_SCRIPT = c_runtime_dir() / "cross" / "m4_size.sh"
FOOTPRINT_PATTERNS = {
    "policy_flash_bytes": r"policy flash: (\d+) bytes",
    "policy_ram_bytes": r"policy static RAM: (\d+) bytes",
    "policy_stack_bytes": r"stack quadpilot_policy: .*= (\d+) bytes",
}


def _reason(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    # build errors put the compiler's verdict last, after pages of progress output
    return (
        f"{type(exc).__name__}: {text if len(text) <= 300 else text[:100] + ' ... ' + text[-200:]}"
    )


def export(checkpoint: Path, out: Path) -> dict:
    from quadpilot.export.c_export import export_c
    from quadpilot.export.onnx_export import export_onnx
    onnx_path = export_onnx(checkpoint, out / "policy.onnx")[0]
    files = [onnx_path, *export_c(onnx_path, out)]
    return {"ok": True, "files": [p.name for p in files]}


def sitl(out: Path, scenario: str, speed: float, airframe=None) -> dict:
    from quadpilot.firmware_sim.scenario import run_scenario
    r = run_scenario(out, scenario, speed, 0, airframe=airframe)
    keep = {k: r[k] for k in ("scenario", "speed", "steps", "bit_exact_steps", "mismatches")}
    keep["positions_equal"] = r["end_to_end"]["positions_equal"]
    atomic_write_bytes(out / f"sitl_{scenario}_{speed:g}.json", json_bytes(r, default=str))
    return keep


def footprint(out: Path) -> dict:
    if shutil.which("arm-none-eabi-gcc") is None:
        return {"error": "arm-none-eabi-gcc not installed"}
    res = subprocess.run(["sh", str(M4_SIZE_SCRIPT), str(out), str(out / "m4build")],
                         capture_output=True, text=True, timeout=300)
    if res.returncode:
        return {"error": f"m4_size.sh exit {res.returncode}: {res.stderr.strip()[-300:]}"}
    found = {k: re.search(pat, res.stdout) for k, pat in FOOTPRINT_PATTERNS.items()}
    shutil.rmtree(out / "m4build", ignore_errors=True)  # objects only; the numbers are kept
    return {k: int(m.group(1)) if m else None for k, m in found.items()} | {
        "raw": res.stdout.strip()
    }


def deploy(checkpoint: Path, out: Path, airframe=None) -> dict:
    out.mkdir(exist_ok=True)
    result = {}
    try:
        result["export"] = export(checkpoint, out)
    except Exception as exc:  # any failure is recorded and shown in the report, not raised
        return {"export": {"ok": False, "error": _reason(exc)}}
    result["sitl"] = {}
    for scenario, speed in SITL_FLIGHTS:
        try:
            result["sitl"][flight_key(scenario, speed)] = sitl(out, scenario, speed, airframe)
        except Exception as exc:  # recorded, like the export's
            result["sitl"][flight_key(scenario, speed)] = {"error": _reason(exc)}
    try:
        result["footprint"] = footprint(out)
    except Exception as exc:  # recorded, like the export's
        result["footprint"] = {"error": _reason(exc)}
    return result
