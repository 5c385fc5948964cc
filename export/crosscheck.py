"""Inputs and expected outputs for the C bit-exactness checks (`make -C c_runtime cross`).

`python -m quadpilot.export.crosscheck prepare DIR` writes DIR/inputs.bin (rows of 18 raw
float32) and, per policy shape, DIR/SHAPE/{policy.onnx, policy.h, policy.c, expected.bin}: one
record per row of int32 status + the float32 outputs from the numpy reference, which every C
build must reproduce byte for byte. `... crosscheck add DIR/NAME MODEL.onnx [--contract FILE]`
(prepare_policy) adds any other ONNX policy, with its own inputs.bin of its input width.
DIR/SHAPE_int8 and DIR/SHAPE_int16x8 hold the quantised policies, checked against the integer
reference.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from quadpilot.export.c_export import export_c
from quadpilot.export.flight_states import recorded_observations
from quadpilot.export.onnx_export import module_to_onnx, write_onnx_files
from quadpilot.export.policy_contract import load_contract
from quadpilot.export.quantize.crosscheck_q import prepare_quantized
from quadpilot.export.reference import ReferencePolicy
from quadpilot.export.shapes import SHAPES, build
from quadpilot.sim.contract import OBS_DIM
from quadpilot.base.artifacts import atomic_write_bytes

F32 = np.float32
EDGE_VALUES = np.array([0.0, -0.0, 1e-45, -1e-45, 1.1754942e-38, -5e-39, 3.4028235e38,
                        -3.4028235e38, 1e20, -1e20, 1e4, -1e4, 50.0, -50.0, 11.0, -11.0,
                        1.0, -1.0], dtype=F32)


def parity_inputs(n: int = 100_000, seed: int = 0, recorded: int = 10_000,
                  dim: int = OBS_DIM) -> np.ndarray:
    """float32 [n, dim]: recorded flight states (our 18-float layout only), uniform random,
    edge cases (+/-0, subnormals, huge, beyond the normalisation clip), random finite bit
    patterns, and a few non-finite rows (failsafe)."""
    rng = np.random.default_rng(seed)
    flight = (recorded_observations(min(recorded, n // 4), seed) if dim == OBS_DIM and recorded
              else np.empty((0, dim), F32))
    n_edge = n // 5
    n_bits = n // 10
    n_bad = 64
    n_uniform = n - len(flight) - n_edge - n_bits - n_bad
    uniform = rng.uniform(-4.0, 4.0, (n_uniform, dim)).astype(F32)
    edge = rng.uniform(-2.0, 2.0, (n_edge, dim)).astype(F32)
    pick = rng.random((n_edge, dim)) < 0.3
    edge[pick] = rng.choice(EDGE_VALUES, pick.sum())
    bits = rng.integers(0, 2**32, (n_bits * 2, dim), dtype=np.uint64).astype(np.uint32).view(F32)
    bits = bits[np.all(np.isfinite(bits), axis=1)][:n_bits]
    bad = rng.uniform(-1.0, 1.0, (n_bad, dim)).astype(F32)
    bad[np.arange(n_bad), rng.integers(0, dim, n_bad)] = rng.choice(
        np.array([np.nan, np.inf, -np.inf], F32), n_bad)
    rows = np.concatenate([flight, uniform, edge, bits, bad]).astype(F32)
    return rows[rng.permutation(len(rows))]


def records(status: np.ndarray, act: np.ndarray) -> bytes:
    """One record per row: int32 status, then the act_dim float32 outputs (little-endian)."""
    out = np.empty(len(status), np.dtype([("status", "<i4"), ("act", "<f4", (act.shape[1],))]))
    out["status"], out["act"] = status, act
    return out.tobytes()


def prepare_policy(onnx_path, folder: Path, rows: int = 100_000, contract=None,
                   seed: int = 0) -> ReferencePolicy:
    """Any ONNX policy (a foreign actor, its contract file) into a cross-check folder with
    its own inputs.bin of its input width, policy.h/.c and the reference's expected.bin."""
    folder.mkdir(parents=True, exist_ok=True)
    export_c(onnx_path, folder, contract)
    ref = ReferencePolicy(onnx_path, load_contract(contract) if contract else None)
    inputs = parity_inputs(rows, seed, dim=ref.program.contract.obs_dim)
    atomic_write_bytes(folder / "inputs.bin", inputs.tobytes())
    atomic_write_bytes(folder / "expected.bin", records(*ref.run(inputs)))
    return ref


def prepare_shape(shape: str, folder: Path, inputs: np.ndarray, exporter: str = "dynamo",
                  opset: int = 18, quantized: bool = True) -> ReferencePolicy:
    """SHAPE's float policy and expected.bin in folder; also SHAPE_int8 and SHAPE_int16x8
    (export/quantize/crosscheck_q.py) unless quantized is False."""
    folder.mkdir(parents=True, exist_ok=True)
    module, metadata = build(shape)
    onnx_path = write_onnx_files(module_to_onnx(module, metadata, exporter=exporter, opset=opset),
                                 folder / "policy.onnx")[0]
    export_c(onnx_path, folder)
    ref = ReferencePolicy(onnx_path)
    atomic_write_bytes(folder / "expected.bin", records(*ref.run(inputs)))
    if quantized:
        prepare_quantized(onnx_path, folder, inputs, records)
    return ref


def prepare(out_dir, rows: int = 100_000, shapes=SHAPES) -> None:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    inputs = parity_inputs(rows)
    atomic_write_bytes(out_dir / "inputs.bin", inputs.tobytes())
    for shape in shapes:
        prepare_shape(shape, out_dir / shape, inputs)
        print(f"prepared {out_dir / shape} ({rows} rows)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m quadpilot.export.crosscheck",
                                     description=__doc__)
    sub = parser.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("prepare")
    p.add_argument("out_dir")
    p.add_argument("--rows", type=int, default=100_000)
    p.add_argument("--shapes", nargs="*", default=list(SHAPES), choices=SHAPES)
    p.set_defaults(run=lambda a: prepare(a.out_dir, a.rows, a.shapes))
    p = sub.add_parser("add", help="add any ONNX policy as DIR/NAME (then cross/run_cross.sh DIR)")
    p.add_argument("folder", type=Path, help="DIR/NAME, a new policy folder of a cross-check DIR")
    p.add_argument("onnx")
    p.add_argument("--contract", help="its contract file (see c_runtime/README.md)")
    p.add_argument("--rows", type=int, default=100_000)
    p.set_defaults(run=lambda a: prepare_policy(a.onnx, a.folder, a.rows, a.contract))
    args = parser.parse_args(argv)
    args.run(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
