"""The observation/action contract: one ordered table that every stage reads.

The env builds observations from it, the trainer stores its hash in checkpoints, the exporter
writes the dimensions and the field table into ONNX metadata and the generated C header, and
the SITL side packs and unpacks with it. A consumer that sees another hash refuses the artefact.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

from quadpilot.sim.airframe import SHIPPED, Airframe, is_legacy, shipped_airframe
from quadpilot.sim.constants import CONTROL_HZ, PHYSICS_HZ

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


BASE_FIELDS = (
    Field("pos_error", 3, "m", "world ENU (z up)",
          f"target - vehicle position, scaled onto a {POSITION_SATURATION_M} m sphere when longer"),
    Field("rotation", 9, "1", "body FLU -> world ENU",
          "rotation matrix, row-major: R[i][j] = world axis i . body axis j"),
    Field("lin_vel", 3, "m/s", "world ENU", "linear velocity of the centre of mass"),
    Field("ang_vel", 3, "rad/s", "world ENU", "angular velocity"),
)

INTEGRAL_LIMIT_M_S = 0.5
"""Each integral component is clamped to +-this (anti-windup; our choice)."""

INTEGRAL_BAND_M = 0.3
"""Conditional integration: a component of the error is integrated only while it is within
+-this. Far from the target the integral holds, so a long approach neither winds it up nor
fills the policy's normalised input with transients; near it, the small offsets an integrator
exists to remove are the signal (with 2.0 m*s and no band, the hover offsets of policies trained
against DISTURBANCES decayed over 10 to 20 s; with these, within 5 to 10 s)."""

INTEGRAL_FIELD = Field(
    "pos_error_integral", 3, "m*s", "world ENU (z up)",
    f"running sum of pos_error * control period since the episode start, of each component "
    f"only while |component| <= {INTEGRAL_BAND_M} m, clamped to +-{INTEGRAL_LIMIT_M_S}; "
    f"updated once per observation, before it is returned")

ROTATION_ENTRY_BOUND = 1.0
"""Every entry of a rotation matrix is a cosine: within +-1."""

FIELD_BOUNDS = {"pos_error": POSITION_SATURATION_M, "rotation": ROTATION_ENTRY_BOUND,
                "pos_error_integral": INTEGRAL_LIMIT_M_S}
"""The largest magnitude of each component of the fields the contract bounds (the velocities
it does not); the integer export's input ranges are never narrower."""

LAYOUTS = {"base": BASE_FIELDS, "integral": BASE_FIELDS + (INTEGRAL_FIELD,)}
"""Observation layouts: the thesis's 18 floats, and the same plus the integral of the error."""

OBSERVATION_FIELDS = BASE_FIELDS

ACTION_FIELDS = (
    Field("motor", 4, "1", "motors 0..3 (FL, RL, RR, FR)",
          "command in [0, 1]; PWM percent = 100 * command"),
)

OBS_DIM = sum(f.size for f in OBSERVATION_FIELDS)
ACT_DIM = sum(f.size for f in ACTION_FIELDS)
assert OBS_DIM == 18 and ACT_DIM == 4


def check_layout(layout: str) -> str:
    if layout not in LAYOUTS:
        raise ValueError(f"observation must be one of {list(LAYOUTS)}, got {layout!r}")
    return layout


def obs_dim(layout: str = "base") -> int:
    return sum(f.size for f in LAYOUTS[check_layout(layout)])


def field_slices(layout: str = "base") -> dict[str, slice]:
    """Field name -> its slice of the flat observation of `layout`, in table order. Read from
    LAYOUTS on every call: every Python reader of an observation goes through here."""
    out, start = {}, 0
    for f in LAYOUTS[check_layout(layout)]:
        out[f.name] = slice(start, start + f.size)
        start += f.size
    return out


LEGACY_CONTROL_HZ = 20
"""Artefacts written before the control period joined the contract carry a hash of the table
without it; they were all made for the thesis's 20 Hz, and are read as that."""


def contract_table(layout: str = "base", control_hz: int | None = CONTROL_HZ,
                   airframe: Airframe | None = None) -> dict:
    """The contract as plain data (written into checkpoints, ONNX metadata and the C header).
    control_hz None gives the table of the artefacts made before the rate was part of it.
    airframe None is the default (ardrone2), whose table has no airframe entry: every artefact
    made before airframes joined the contract was made for it."""
    table = {
        "observation": [asdict(f) for f in LAYOUTS[check_layout(layout)]],
        "action": [asdict(f) for f in ACTION_FIELDS],
        "position_saturation_m": POSITION_SATURATION_M,
    }
    if layout != "base":  # the base table (and so its hash) stays as it was before layouts
        table["layout"] = layout
        table["integral_limit_m_s"] = INTEGRAL_LIMIT_M_S
        table["integral_band_m"] = INTEGRAL_BAND_M
    if control_hz is not None:
        # An observation means what it means at one rate (the integral's dt, the velocities'
        # step-to-step change the policy has learnt): a policy for another rate is another contract.
        table["control_period_s"] = 1.0 / control_hz
    if airframe is not None and not is_legacy(airframe):
        # A policy flies the vehicle it was trained on: another airframe is another contract.
        table["airframe"] = {"name": airframe.name, "digest": airframe.digest()}
    return table


def contract_hash(layout: str = "base", control_hz: int | None = CONTROL_HZ,
                  airframe: Airframe | None = None) -> str:
    """Short SHA-256 of the canonical JSON of the layout's contract at a control rate for an
    airframe."""
    blob = json.dumps(contract_table(layout, control_hz, airframe), sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _known_hashes(control_hz: int, airframe: Airframe | None = None) -> dict[str, str]:
    """hash -> layout of every contract this build accepts at control_hz for the airframe."""
    known = {contract_hash(name, control_hz, airframe): name for name in LAYOUTS}
    if control_hz == LEGACY_CONTROL_HZ and (airframe is None or is_legacy(airframe)):
        known.update({contract_hash(name, None): name for name in LAYOUTS})
    return known


def _airframe_of(found_hash: str, control_hz: int) -> str | None:
    """The shipped airframe whose contract (any layout) has this hash at control_hz, if any."""
    for name in SHIPPED:
        if found_hash in _known_hashes(control_hz, shipped_airframe(name)):
            return name
    return None


def _rate_of(found_hash: str) -> int | None:
    """The control rate (a divisor of the physics rate) whose contract has this hash, if any."""
    for hz in (d for d in range(1, PHYSICS_HZ + 1) if PHYSICS_HZ % d == 0):
        if found_hash in {contract_hash(name, hz) for name in LAYOUTS}:
            return hz
    return None


class ContractMismatch(ValueError):
    """An artefact was made for another observation/action layout."""


def check_contract(found_hash: str, what: str, layout: str | None = None,
                   control_hz: int = CONTROL_HZ, airframe: Airframe | None = None) -> str:
    """The layout whose contract has `found_hash` at `control_hz` for `airframe` (default:
    ardrone2; the layout must be `layout` when given); ContractMismatch with one line otherwise."""
    known = _known_hashes(control_hz, airframe)
    flying = "ardrone2" if airframe is None else airframe.name
    if found_hash not in known:
        other = _airframe_of(found_hash, control_hz)
        if other is not None:
            raise ContractMismatch(
                f"{what} was made for airframe {other!r}; this run flies {flying!r} "
                f"(give --airframe {other} to fly it)")
        other = _rate_of(found_hash)
        if other is not None:
            raise ContractMismatch(
                f"{what} was made for a {other} Hz control rate ({1 / other:g} s period); this "
                f"build flies and deploys at {control_hz} Hz ({1 / control_hz:g} s)")
    if found_hash not in known or (layout is not None and known[found_hash] != layout):
        expected = {name: contract_hash(name, control_hz, airframe) for name in LAYOUTS
                    if layout in (None, name)}
        sizes = ", ".join(f"{n}: {obs_dim(n)} observations" for n in expected)
        raise ContractMismatch(
            f"{what} was made for observation contract {found_hash!r}, this build expects one of "
            f"{expected} for airframe {flying!r} ({sizes}, {ACT_DIM} actions)"
        )
    return known[found_hash]
