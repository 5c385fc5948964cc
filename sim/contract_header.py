"""Generate c_runtime/include/qp_contract.h from the contract: the C side's only source of it.

    python -m quadpilot.sim.contract_header [PATH]        write the header (default: c_runtime's)
    python -m quadpilot.sim.contract_header --check [PATH] exit 1 if PATH is not what we generate

The header is committed (the C builds need no Python) and a test checks that it is current, so
no contract number is ever typed into C by hand: dimensions, field offsets, the saturation
radius, the integral's band and clamp, the control period and the contract hashes.
`--airframe NAME|FILE` writes the header of another airframe (its contract hashes): a firmware
built with it accepts that airframe's policies only (the committed header is ardrone2's).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from quadpilot.base.c_text import c_comment, c_identifier
from quadpilot.sim.airframe import airframe_arg
from quadpilot.sim import contract as K
from quadpilot.sim.constants import CONTROL_HZ

HEADER_NAME = "qp_contract.h"


def c_float(value: float) -> str:
    """The float32 nearest `value` as an exact C hexadecimal literal (what numpy's float32 is)."""
    mantissa, exponent = float(np.float32(value)).hex().split("p")
    return f"{mantissa.rstrip('0').rstrip('.')}p{exponent}f"


def _field_lines(fields, prefix: str, start: int = 0) -> list[str]:
    lines = []
    for f in fields:
        name = f"{prefix}{c_identifier(f.name, 'contract field').upper()}"
        where = f"{c_comment(f.unit)}, {c_comment(f.frame)}"
        lines += [f"#define {name}_OFFSET {start} /* {where} */",
                  f"#define {name}_SIZE {f.size}"]
        start += f.size
    return lines


def header_text(airframe=None) -> str:
    """The header's text; `airframe` None or ardrone2: the committed header."""
    from quadpilot.sim.airframe import is_legacy
    named = [] if airframe is None or is_legacy(airframe) else [
        f"/* For airframe {airframe.name} (digest {airframe.digest()}): its contract hashes. */",
        ""]
    integral_offset = K.obs_dim("base")
    period_ms = 1000 // CONTROL_HZ
    assert period_ms * CONTROL_HZ == 1000, "the firmware's clock counts whole milliseconds"
    lines = [
        "/* qp_contract.h - the observation/action contract, for C.",
        " *",
        " * GENERATED from sim/contract.py by `python -m quadpilot.sim.contract_header`: do not",
        " * edit; change the contract and regenerate (a test fails while this file is stale).",
        " * Float constants are the float32 values numpy uses, as exact hexadecimal literals.",
        " */",
        "#ifndef QP_CONTRACT_H",
        "#define QP_CONTRACT_H",
        "",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
        '/* Dimensions: the thesis\'s observation, the error integral the "integral" layout',
        " * appends to it, and the four motor commands. */",
        f"#define QP_OBSERVATION_DIM {K.obs_dim('base')}",
        f"#define QP_INTEGRAL_DIM {K.INTEGRAL_FIELD.size}",
        f"#define QP_INTEGRAL_OBSERVATION_DIM {K.obs_dim('integral')}",
        f"#define QP_MOTORS {K.ACT_DIM}",
        "",
        "/* Offset and size of each field in the observation vector, in contract order. */",
        *_field_lines(K.BASE_FIELDS, "QP_FIELD_"),
        *_field_lines((K.INTEGRAL_FIELD,), "QP_FIELD_", integral_offset),
        "",
        f"#define QP_POSITION_SATURATION_M {c_float(K.POSITION_SATURATION_M)} "
        f"/* {K.POSITION_SATURATION_M} m */",
        f"#define QP_INTEGRAL_LIMIT_M_S {c_float(K.INTEGRAL_LIMIT_M_S)} "
        f"/* {K.INTEGRAL_LIMIT_M_S} m*s */",
        f"#define QP_INTEGRAL_BAND_M {c_float(K.INTEGRAL_BAND_M)} /* {K.INTEGRAL_BAND_M} m */",
        "",
        f"#define QP_CONTROL_HZ {CONTROL_HZ}",
        f"#define QP_CONTROL_PERIOD_S {c_float(1.0 / CONTROL_HZ)} /* {1.0 / CONTROL_HZ:g} s */",
        f"#define QP_CONTROL_PERIOD_MS {period_ms}U",
        "",
        "/* The contract hash of each layout at this rate (the first 16 hex digits of the SHA-256",
        " * that checkpoints, ONNX metadata and policy.h carry), for compile-time checks. */",
        *named,
        *[
            f"#define QP_CONTRACT_HASH_{name.upper()} "
            f"0x{K.contract_hash(name, airframe=airframe)}ULL"
            for name in K.LAYOUTS
        ],
        "",
        "#ifdef __cplusplus",
        "}",
        "#endif",
        "",
        "#endif /* QP_CONTRACT_H */",
        "",
    ]
    return "\n".join(lines)


def default_path() -> Path:
    from quadpilot.base.resources import c_runtime_dir
    return c_runtime_dir() / "include" / HEADER_NAME


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "path", nargs="?", help=f"header to write (default: c_runtime/include/{HEADER_NAME})"
    )
    ap.add_argument("--check", action="store_true", help="only check that the file is current")
    ap.add_argument("--airframe", type=airframe_arg, default=None,
                    help="airframe whose contract hashes the header holds (default ardrone2)")
    args = ap.parse_args(argv)
    path = Path(args.path) if args.path else default_path()
    text = header_text(args.airframe)
    if args.check:
        current = path.read_text() if path.is_file() else None
        if current != text:
            print(f"{path} is stale: run python -m quadpilot.sim.contract_header", file=sys.stderr)
            return 1
        return 0
    from quadpilot.base.artifacts import atomic_write_text
    atomic_write_text(path, text)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
