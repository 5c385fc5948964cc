"""Airframes as data: a vehicle's physical numbers read from `airframes/NAME.toml`.

Every key of an airframe file is a table `{value = ..., source = "..."}`: each number carries
where it comes from. The file is data: it is parsed with `tomllib`, checked key by key (a bad
file is refused with one line naming the file and the key) and becomes an `Airframe`, a frozen
dataclass the physics, the classical baseline and the contract hash read. Shipped airframes
(`SHIPPED`) are package data (`quadpilot.airframes`); `load_airframe(PATH)` reads a user's own
file the same way.

Frames and order: body FLU (x forward, y left, z up); the four motors in the order of the
action contract (motor 0..3 = front-left, rear-left, rear-right, front-right for an X frame).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import tomllib
from dataclasses import asdict, dataclass, field, fields
from functools import lru_cache
from pathlib import Path

import numpy as np

SCHEMA = "quadpilot-airframe/1"
DEFAULT_AIRFRAME = "ardrone2"
SHIPPED = ("ardrone2", "px4_sihsim_quadx", "crazyflie21")
MAX_FILE_BYTES = 64 * 1024
"""An airframe file is a few dozen numbers: anything larger is refused before it is read."""
N_MOTORS = 4


class AirframeError(ValueError):
    """An airframe file or name cannot be used: one line naming the file and the key."""


@dataclass(frozen=True)
class Airframe:
    """A quadrotor's physics (units in the names; body FLU; motors in the contract's order)."""

    name: str
    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]
    """Principal moments (Ixx, Iyy, Izz) about the body axes."""
    rotor_positions_m: tuple[tuple[float, float, float], ...]
    """Rotor hub of each motor relative to the centre of mass."""
    rotor_spin: tuple[int, int, int, int]
    """+1: the rotor turns counter-clockwise seen from above (its reaction torque yaws the body
    clockwise), -1 the other way."""
    thrust_coeffs: tuple[float, float, float]
    """Thrust of one rotor in N from its command in PWM percent: T = (a*pwm + b)*pwm + c."""
    yaw_torque_per_thrust_m: float
    """Reaction torque of a rotor per newton of its thrust (N*m/N)."""
    motor_time_constant_s: float
    """First-order lag from commanded to produced thrust (0: none)."""
    linear_drag_n_per_m_s: float
    """World-frame force -k*v on the centre of mass."""
    angular_drag_nm_per_rad_s: float
    """Torque -k*omega (isotropic angular damping)."""
    pwm_range_percent: tuple[float, float]
    """Command limits in PWM percent (the action [0, 1] times 100 is clipped to these)."""
    hull_half_extents_m: tuple[float, float, float]
    """Collision box: the ground contact that ends an episode."""
    px4_motor_index: tuple[int, int, int, int] | None = None
    """For PX4 airframes: PX4's actuator index (0-based, `actuator_motors.control[i]`) of our
    motor 0..3; None for a vehicle that does not fly PX4."""
    sources: tuple[tuple[str, str], ...] = field(default=(), compare=False)
    """(key, source) of every number, as the file gives them (not part of the digest)."""

    def __post_init__(self):
        # Checkpoints hold the airframe as plain JSON-like data: lists back to tuples, checked.
        _normalise(self, "<in memory>")

    @classmethod
    def from_dict(cls, data: dict) -> "Airframe":
        """The airframe a checkpoint's task recorded (`dataclasses.asdict` of one)."""
        known = {f.name for f in fields(cls)}
        if not isinstance(data, dict) or set(data) - known or "name" not in data:
            raise AirframeError(f"the recorded airframe is not one (keys: {sorted(data)})")
        return cls(**data)

    def numbers(self) -> dict:
        """Every number of the physics, as plain data (the digest's input)."""
        return {k: v for k, v in asdict(self).items() if k not in ("name", "sources")}

    def digest(self) -> str:
        """Short SHA-256 of the canonical JSON of the numbers (the name is not part of it)."""
        blob = json.dumps(self.numbers(), sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    # -- the thrust model ------------------------------------------------------------------
    def thrust_newtons(self, pwm):
        """Thrust of one rotor from PWM percent; floats and numpy arrays alike."""
        a, b, c = self.thrust_coeffs
        return (a * pwm + b) * pwm + c

    def hover_pwm(self, mass_kg: float, gravity: float) -> float:
        """PWM percent at which four motors together carry `mass_kg`."""
        a, b, c = self.thrust_coeffs
        per_motor = mass_kg * gravity / 4.0
        if a == 0.0:
            return (per_motor - c) / b
        return (-b + math.sqrt(b * b - 4 * a * (c - per_motor))) / (2 * a)

    def pwm_for_thrust(self, thrust) -> np.ndarray:
        """The thrust curve inverted per motor, clipped to the PWM range (a thrust below the
        curve's value at 0 % gives 0 %)."""
        a, b, c = self.thrust_coeffs
        lo, hi = self.pwm_range_percent
        thrust = np.asarray(thrust, dtype=float)
        if a == 0.0:
            return np.clip((np.maximum(thrust, c) - c) / b, lo, hi)
        disc = np.maximum(b * b - 4 * a * (c - thrust), b * b)
        return np.clip((-b + np.sqrt(disc)) / (2 * a), lo, hi)

    def torque_per_thrust(self) -> np.ndarray:
        """(4, 3): body torque per newton of each motor's thrust, r x (0, 0, T) plus the reaction
        -spin * k * T about z."""
        rotors = np.array(self.rotor_positions_m)
        spin = np.array(self.rotor_spin, dtype=np.float64)
        return np.stack([rotors[:, 1], -rotors[:, 0], -spin * self.yaw_torque_per_thrust_m], axis=1)


@dataclass(frozen=True)
class AirframeId:
    """An airframe known only by its name and digest (what ONNX metadata carries): enough to
    check a contract hash, not to fly."""

    name: str
    digest_hex: str

    def digest(self) -> str:
        return self.digest_hex


_KEYS = tuple(f.name for f in fields(Airframe) if f.name not in ("name", "sources"))
_OPTIONAL = ("px4_motor_index",)


def _fail(where: str, key: str, problem: str):
    raise AirframeError(f"airframe {where}: {key}: {problem}")


def _reals(where, key, value, n, minimum=None, strict=False):
    """A tuple of n finite numbers (each > or >= minimum when given)."""
    if not isinstance(value, (list, tuple)) or len(value) != n:
        _fail(where, key, f"takes {n} numbers, got {value!r}")
    return tuple(_real(where, key, v, minimum, strict) for v in value)


def _real(where, key, value, minimum=None, strict=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        _fail(where, key, f"takes a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        _fail(where, key, f"must be finite, got {value!r}")
    if minimum is not None and (value < minimum or (strict and value == minimum)):
        _fail(where, key, f"must be {'>' if strict else '>='} {minimum:g}, got {value!r}")
    return value


def _ints(where, key, value, allowed):
    if (not isinstance(value, (list, tuple)) or len(value) != N_MOTORS
            or any(isinstance(v, bool) or not isinstance(v, int) or v not in allowed
                   for v in value)):
        _fail(where, key, f"takes {N_MOTORS} integers from {sorted(allowed)}, got {value!r}")
    return tuple(int(v) for v in value)


def _normalise(af: Airframe, where: str) -> None:
    """Check every field of `af` and store it in its canonical type (tuples of floats)."""
    def set_(key, value):
        object.__setattr__(af, key, value)

    if not isinstance(af.name, str) or not af.name.isidentifier() or len(af.name) > 64:
        _fail(where, "name", f"takes an identifier of at most 64 characters, got {af.name!r}")
    set_("mass_kg", _real(where, "mass_kg", af.mass_kg, 0.0, strict=True))
    set_("inertia_kg_m2", _reals(where, "inertia_kg_m2", af.inertia_kg_m2, 3, 0.0, strict=True))
    rotors = af.rotor_positions_m
    if not isinstance(rotors, (list, tuple)) or len(rotors) != N_MOTORS:
        _fail(where, "rotor_positions_m", f"takes {N_MOTORS} positions [x, y, z], got {rotors!r}")
    set_("rotor_positions_m", tuple(_reals(where, "rotor_positions_m", r, 3) for r in rotors))
    set_("rotor_spin", _ints(where, "rotor_spin", af.rotor_spin, {-1, 1}))
    a, b, c = _reals(where, "thrust_coeffs", af.thrust_coeffs, 3)
    set_("thrust_coeffs", (a, b, c))
    for key in ("yaw_torque_per_thrust_m", "motor_time_constant_s", "linear_drag_n_per_m_s",
                "angular_drag_nm_per_rad_s"):
        set_(key, _real(where, key, getattr(af, key), 0.0))
    lo, hi = _reals(where, "pwm_range_percent", af.pwm_range_percent, 2, 0.0)
    if not lo < hi <= 100.0:
        _fail(where, "pwm_range_percent",
              f"takes [lo, hi] with 0 <= lo < hi <= 100, got {[lo, hi]}")
    set_("pwm_range_percent", (lo, hi))
    # The curve must make thrust >= 0 and rise with the command over the whole range, so that
    # it can be inverted (the baseline's mixer) and hover exists.
    if min(2 * a * lo + b, 2 * a * hi + b) <= 0 or (a * lo + b) * lo + c < 0:
        _fail(where, "thrust_coeffs", f"thrust must be >= 0 and rising over {lo:g}..{hi:g} %, "
              f"got a, b, c = {a!r}, {b!r}, {c!r}")
    set_("hull_half_extents_m",
         _reals(where, "hull_half_extents_m", af.hull_half_extents_m, 3, 0.0, strict=True))
    if af.px4_motor_index is not None:
        index = _ints(where, "px4_motor_index", af.px4_motor_index, set(range(N_MOTORS)))
        if sorted(index) != list(range(N_MOTORS)):
            _fail(where, "px4_motor_index", f"must be a permutation of 0..3, got {list(index)}")
        set_("px4_motor_index", index)
    sources = af.sources
    if isinstance(sources, dict):
        sources = tuple(sources.items())
    set_("sources", tuple((str(k), str(s)) for k, s in sources))


def _entries(where: str, doc: dict) -> tuple[dict, dict]:
    """-> ({key: value}, {key: source}) of an airframe document, its structure checked."""
    if doc.get("schema") != SCHEMA:
        _fail(where, "schema", f"must be {SCHEMA!r}, got {doc.get('schema')!r}")
    unknown = sorted(set(doc) - {"schema", "name", "description", *_KEYS})
    if unknown:
        _fail(where, unknown[0], f"is not an airframe key (known: {', '.join(_KEYS)})")
    if not isinstance(doc.get("description", ""), str):
        _fail(where, "description", "takes a string")
    values, sources = {}, {}
    for key in _KEYS:
        if key not in doc:
            if key in _OPTIONAL:
                continue
            _fail(where, key, "is missing")
        entry = doc[key]
        if not isinstance(entry, dict) or set(entry) != {"value", "source"}:
            _fail(where, key, "takes a table with exactly `value` and `source`")
        if not isinstance(entry["source"], str) or not entry["source"].strip():
            _fail(where, key, "needs a non-empty source")
        values[key], sources[key] = entry["value"], entry["source"]
    return values, sources


def parse_airframe(text: str, where: str) -> Airframe:
    """An airframe from the text of its TOML file (`where` names it in errors)."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise AirframeError(f"airframe {where}: not valid TOML ({exc})") from None
    values, sources = _entries(where, doc)
    name = doc.get("name")
    af = object.__new__(Airframe)  # fields set, then checked with the file named in errors
    for key, value in {"name": name, **values, "sources": tuple(sources.items())}.items():
        object.__setattr__(af, key, value)
    if "px4_motor_index" not in values:
        object.__setattr__(af, "px4_motor_index", None)
    _normalise(af, where)
    return af


def airframe_file(name: str) -> Path:
    """The TOML file of a shipped airframe."""
    from quadpilot.base.resources import data_dir
    return data_dir("airframes") / f"{name}.toml"


def read_airframe_file(path: Path) -> Airframe:
    where = repr(str(path))
    if not path.is_file():
        raise AirframeError(f"airframe {where}: no such file")
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise AirframeError(f"airframe {where}: {size} bytes, more than the {MAX_FILE_BYTES} "
                            f"an airframe file may hold")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise AirframeError(f"airframe {where}: not UTF-8 text") from None
    return parse_airframe(text, where)


@lru_cache(maxsize=None)
def shipped_airframe(name: str) -> Airframe:
    if name not in SHIPPED:
        raise AirframeError(f"airframe {name!r}: not a shipped airframe ({', '.join(SHIPPED)})")
    return read_airframe_file(airframe_file(name))


def load_airframe(spec: str) -> Airframe:
    """A shipped airframe by name, or a user's airframe file by path."""
    if spec in SHIPPED:
        return shipped_airframe(spec)
    path = Path(spec)
    if path.suffix != ".toml" and not path.exists():
        raise AirframeError(f"airframe {spec!r}: neither a shipped airframe ({', '.join(SHIPPED)}) "
                            f"nor an airframe file (NAME.toml)")
    return read_airframe_file(path)


def default_airframe() -> Airframe:
    return shipped_airframe(DEFAULT_AIRFRAME)


def is_legacy(af: Airframe) -> bool:
    """True for the shipped ardrone2 itself: the vehicle every artefact made before airframes
    joined the contract was made for (its contract table has no airframe entry)."""
    default = default_airframe()
    return af.name == default.name and af == default


def as_airframe(value) -> Airframe:
    """An `Airframe` from itself or from the plain dict a checkpoint recorded."""
    return value if isinstance(value, Airframe) else Airframe.from_dict(value)


def airframe_arg(text: str) -> Airframe:
    """An argparse type: a shipped airframe's name or an airframe file (`sim.airframe`), read and
    checked (a bad file: one line naming the file and the key)."""
    try:
        return load_airframe(text)
    except AirframeError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


airframe_arg.__name__ = "airframe"
AIRFRAME_HELP = ("airframe: a shipped one (ardrone2, px4_sihsim_quadx, crazyflie21) or an "
                 "airframe file NAME.toml (default ardrone2)")
