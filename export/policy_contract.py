"""The I/O contract of a deployed policy: what each input and output float means, how the
network's output maps to the actuator command, and what the failsafe writes.

Three sources, one type (`PolicyContract`):
  * our own ONNX files carry it in metadata (the hash of sim/contract.py, checked);
  * a declared contract file (TOML or JSON, format in c_runtime/README.md) for anyone's model;
  * a foreign ONNX without either gets the generic contract obs[N_in] -> act[N_out], raw.
The C header's dimensions, field macros, output mapping and failsafe values come from here.
"""

from __future__ import annotations

import hashlib
import json
import re
import tomllib
from dataclasses import asdict, dataclass
from pathlib import Path

from quadpilot.sim.contract import ACTION_FIELDS, LAYOUTS, contract_hash

IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
MAPPINGS = ("raw", "clip", "affine")
TARGETS = {"pwm_percent": (0.0, 100.0), "signed_unit": (-1.0, 1.0), "unit": (0.0, 1.0)}
"""Command ranges an output can be mapped to: PWM percent, motor commands in [-1, 1], [0, 1]."""


class ContractError(ValueError):
    """A contract file is malformed or does not fit the graph."""


@dataclass(frozen=True)
class IOField:
    name: str
    size: int
    unit: str = ""
    frame: str = ""
    meaning: str = ""


@dataclass(frozen=True)
class OutputMapping:
    """command = y (raw); clip(y) to the target range (clip); clip(scale * y + offset) (affine)."""
    kind: str = "raw"
    target: str | None = None
    scale: float = 1.0
    offset: float = 0.0

    def bounds(self) -> tuple[float, float] | None:
        return TARGETS[self.target] if self.kind != "raw" else None


@dataclass(frozen=True)
class PolicyContract:
    source: str                    # "quadpilot metadata" | "file NAME" | "generic"
    inputs: tuple[IOField, ...]
    outputs: tuple[IOField, ...]
    mapping: OutputMapping
    failsafe: tuple[float, ...]    # one value per output
    hash: str

    @property
    def obs_dim(self) -> int:
        return sum(f.size for f in self.inputs)

    @property
    def act_dim(self) -> int:
        return sum(f.size for f in self.outputs)

    def table(self) -> dict:
        return {"inputs": [asdict(f) for f in self.inputs],
                "outputs": [asdict(f) for f in self.outputs],
                "output_mapping": asdict(self.mapping), "failsafe": list(self.failsafe)}


def _hash(table: dict) -> str:
    return hashlib.sha256(json.dumps(table, sort_keys=True).encode()).hexdigest()[:16]


def _make(source, inputs, outputs, mapping, failsafe, digest=None) -> PolicyContract:
    draft = PolicyContract(source, tuple(inputs), tuple(outputs), mapping, tuple(failsafe), "")
    return PolicyContract(source, draft.inputs, draft.outputs, mapping, draft.failsafe,
                          digest or _hash(draft.table()))


def _as_io(fields) -> list[IOField]:
    return [IOField(f.name, f.size, f.unit, f.frame, f.meaning) for f in fields]


def own_contract(layout: str, airframe=None) -> PolicyContract:
    """Our exporter's graphs: sim/contract.py's layout in, PWM percent out, motors off; the
    hash that of the airframe the policy flies (None: ardrone2)."""
    outputs = _as_io(ACTION_FIELDS)
    mapping = OutputMapping("raw", "pwm_percent")
    return _make("quadpilot metadata", _as_io(LAYOUTS[layout]), outputs, mapping,
                 [0.0] * sum(f.size for f in outputs), contract_hash(layout, airframe=airframe))


def generic_contract(n_in: int, n_out: int) -> PolicyContract:
    return _make("generic", [IOField("obs", n_in, meaning="graph input")],
                 [IOField("act", n_out, meaning="graph output")], OutputMapping(), [0.0] * n_out)


def _fields(raw, what: str) -> list[IOField]:
    if not isinstance(raw, list) or not raw:
        raise ContractError(f"contract: {what!r} must be a non-empty list of fields")
    out, seen = [], set()
    for i, item in enumerate(raw):
        if not isinstance(item, dict) or "name" not in item or "size" not in item:
            raise ContractError(f"contract: {what}[{i}] needs a name and a size")
        extra = set(item) - {"name", "size", "unit", "frame", "meaning"}
        if extra:
            raise ContractError(f"contract: {what}[{i}] has unknown keys {sorted(extra)}")
        name, size = item["name"], item["size"]
        if not isinstance(name, str) or not IDENTIFIER.match(name) or name.lower() in seen:
            raise ContractError(f"contract: {what}[{i}] name {name!r} is not a unique C identifier")
        if not isinstance(size, int) or isinstance(size, bool) or size < 1:
            raise ContractError(f"contract: {what} field {name!r} size {size!r} is not a "
                                "positive integer")
        seen.add(name.lower())
        out.append(IOField(name, size, *(str(item.get(k, ""))
                                         for k in ("unit", "frame", "meaning"))))
    return out


def _mapping(raw) -> OutputMapping:
    if not isinstance(raw, dict):
        raise ContractError("contract: 'output_mapping' must be a table")
    extra = set(raw) - {"kind", "target", "scale", "offset"}
    if extra:
        raise ContractError(f"contract: output_mapping has unknown keys {sorted(extra)}")
    kind, target = raw.get("kind", "raw"), raw.get("target")
    if kind not in MAPPINGS:
        raise ContractError(f"contract: output_mapping kind {kind!r} is not one of {MAPPINGS}")
    if target is not None and target not in TARGETS:
        raise ContractError(f"contract: output_mapping target {target!r} is not one of "
                            f"{tuple(TARGETS)}")
    if kind != "raw" and target is None:
        raise ContractError(f"contract: output_mapping kind {kind!r} needs a target")
    if kind != "affine" and ("scale" in raw or "offset" in raw):
        raise ContractError("contract: scale and offset belong to kind 'affine'")
    try:
        scale, offset = float(raw.get("scale", 1.0)), float(raw.get("offset", 0.0))
    except (TypeError, ValueError):
        raise ContractError("contract: output_mapping scale and offset must be numbers") from None
    return OutputMapping(kind, target, scale, offset)


def _failsafe(raw, n_out: int) -> list[float]:
    values = [raw] * n_out if isinstance(raw, (int, float)) and not isinstance(raw, bool) else raw
    if (not isinstance(values, list) or len(values) != n_out
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)):
        raise ContractError(f"contract: failsafe must be one number or {n_out} numbers")
    if not all(abs(float(v)) < 3.4e38 for v in values):
        raise ContractError("contract: failsafe values must be finite")
    return [float(v) for v in values]


def load_contract(path) -> PolicyContract:
    """A declared contract from a .toml or .json file."""
    path = Path(path)
    if not path.is_file():
        raise ContractError(f"contract file {str(path)!r} does not exist")
    try:
        raw = (json.loads(path.read_text()) if path.suffix == ".json"
               else tomllib.loads(path.read_text()))
    except (ValueError, UnicodeDecodeError) as exc:
        raise ContractError(f"cannot read contract file {str(path)!r}: {exc}") from None
    extra = set(raw) - {"input", "output", "output_mapping", "failsafe"}
    if extra:
        raise ContractError(f"contract: unknown top-level keys {sorted(extra)}")
    inputs, outputs = _fields(raw.get("input"), "input"), _fields(raw.get("output"), "output")
    n_out = sum(f.size for f in outputs)
    return _make(f"file {path.name}", inputs, outputs, _mapping(raw.get("output_mapping", {})),
                 _failsafe(raw.get("failsafe", 0.0), n_out))


def check_fits(contract: PolicyContract, n_in: int, n_out: int) -> None:
    for what, declared, found in (("inputs", contract.obs_dim, n_in),
                                  ("outputs", contract.act_dim, n_out)):
        if declared != found:
            raise ContractError(f"contract ({contract.source}) declares {declared} {what}, the "
                                f"graph has {found}")


def describe(contract: PolicyContract) -> str:
    """Human-readable contract (quadpilot contract show)."""
    lines = [f"contract: {contract.source}, hash {contract.hash}",
             f"inputs: {contract.obs_dim} floats"]

    def rows(fields):
        start = 0
        for f in fields:
            where = f"[{start}:{start + f.size}]"
            detail = ", ".join(x for x in (f.unit and f"unit {f.unit}",
                                           f.frame and f"frame {f.frame}", f.meaning) if x)
            lines.append(f"  {where:<10} {f.name} ({f.size}){': ' + detail if detail else ''}")
            start += f.size
    rows(contract.inputs)
    lines.append(f"outputs: {contract.act_dim} floats")
    rows(contract.outputs)
    m = contract.mapping
    how = {"raw": "raw (the network output is the command)",
           "clip": f"clip to {m.target} {m.bounds()}",
           "affine": f"{m.scale:g} * y + {m.offset:g}, clipped to {m.target} {m.bounds()}"}[m.kind]
    if m.kind == "raw" and m.target:
        how += f", in {m.target} {TARGETS[m.target]}"
    lines.append(f"output mapping: {how}")
    lines.append(f"failsafe (non-finite input or output): {list(contract.failsafe)}")
    return "\n".join(lines)
