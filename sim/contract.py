"""The observation/action contract: one ordered table that every stage reads.

The env builds observations from it, the trainer stores its hash in checkpoints, the exporter
writes the dimensions and the field table into ONNX metadata and the generated C header, and
the SITL side packs and unpacks with it. A consumer that sees another hash refuses the artefact.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

POSITION_SATURATION_M = 3.2
"""The position error is scaled onto this sphere when longer (thesis sec. 4.2); also the
termination radius."""


@dataclass(frozen=True)
class Field:
    name: str
    size: int
    unit: str
    frame: str
    meaning: str


OBSERVATION_FIELDS = (
    Field("pos_error", 3, "m", "world ENU (z up)",
          f"target - vehicle position, scaled onto a {POSITION_SATURATION_M} m sphere when longer"),
    Field("rotation", 9, "1", "body FLU -> world ENU",
          "rotation matrix, row-major: R[i][j] = world axis i . body axis j"),
    Field("lin_vel", 3, "m/s", "world ENU", "linear velocity of the centre of mass"),
    Field("ang_vel", 3, "rad/s", "world ENU", "angular velocity"),
)

ACTION_FIELDS = (
    Field("motor", 4, "1", "motors 0..3 (FL, RL, RR, FR)",
          "command in [0, 1]; PWM percent = 100 * command"),
)

OBS_DIM = sum(f.size for f in OBSERVATION_FIELDS)
ACT_DIM = sum(f.size for f in ACTION_FIELDS)
assert OBS_DIM == 18 and ACT_DIM == 4


def field_slices(fields=OBSERVATION_FIELDS) -> dict[str, slice]:
    """Name -> slice into the flat vector, in table order."""
    out, start = {}, 0
    for f in fields:
        out[f.name] = slice(start, start + f.size)
        start += f.size
    return out


def contract_table() -> dict:
    """The contract as plain data (written into checkpoints, ONNX metadata and the C header)."""
    return {
        "observation": [asdict(f) for f in OBSERVATION_FIELDS],
        "action": [asdict(f) for f in ACTION_FIELDS],
        "position_saturation_m": POSITION_SATURATION_M,
    }


def contract_hash(table: dict | None = None) -> str:
    """Short SHA-256 of the canonical JSON of the contract."""
    blob = json.dumps(table if table is not None else contract_table(), sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


class ContractMismatch(ValueError):
    """An artefact was made for another observation/action layout."""


def check_contract(found_hash: str, what: str) -> None:
    if found_hash != contract_hash():
        raise ContractMismatch(
            f"{what} was made for observation contract {found_hash!r}, this build expects "
            f"{contract_hash()!r} ({OBS_DIM} observations, {ACT_DIM} actions)")
