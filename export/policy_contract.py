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
from dataclasses import asdict, dataclass
from pathlib import Path

from quadpilot.base.c_text import IDENTIFIER
from quadpilot.base.schema import Doc, read_json, read_toml
from quadpilot.sim.contract import ACTION_FIELDS, LAYOUTS, contract_hash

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


def _fields(doc: Doc) -> list[IOField]:
    if not doc.array():
        raise doc.fail("must be a non-empty list of fields")
    out, seen = [], set()
    for item in doc.elements():
        item.only(("name", "size", "unit", "frame", "meaning"))
        name, size = item["name"].text(), item["size"].integer()
        if not IDENTIFIER.match(name) or name.lower() in seen:
            raise item["name"].fail(f"{name!r} is not a unique C identifier")
        if size < 1:
            raise item["size"].fail(f"of field {name!r} is {size}, not a positive integer")
        seen.add(name.lower())
        out.append(IOField(name, size, *(item.get(k, "").text()
                                         for k in ("unit", "frame", "meaning"))))
    return out


def _mapping(doc: Doc) -> OutputMapping:
    doc.only(("kind", "target", "scale", "offset"))
    kind, target = doc.get("kind", "raw"), doc.get("target", None)
    if kind.value not in MAPPINGS:
        raise ContractError(f"{kind.where()}: output_mapping kind {kind.value!r} is not one of "
                            f"{MAPPINGS}")
    if target.value is not None:
        target.choice(tuple(TARGETS))
    if kind.value != "raw" and target.value is None:
        raise doc.fail(f"kind {kind.value!r} needs a target")
    if kind.value != "affine" and (doc.has("scale") or doc.has("offset")):
        raise doc.fail("has scale or offset, which belong to kind 'affine'")
    return OutputMapping(kind.value, target.value, doc.get("scale", 1.0).number(),
                         doc.get("offset", 0.0).number())


def _failsafe(doc: Doc, n_out: int, mapping: OutputMapping) -> list[float]:
    """The failsafe command, one per output, inside the range the mapping commands."""
    values = doc.numbers(n_out) if isinstance(doc.value, list) else [doc.number()] * n_out
    if not all(abs(v) < 3.4e38 for v in values):
        raise doc.fail("must hold values finite in float32")
    if mapping.target is not None:
        lo, hi = TARGETS[mapping.target]
        outside = [v for v in values if not lo <= v <= hi]
        if outside:
            raise ContractError(f"contract: failsafe {outside[0]!r} is outside the output "
                                f"mapping's range {mapping.target} [{lo:g}, {hi:g}]")
    return values


def load_contract(path) -> PolicyContract:
    """A declared contract from a .toml or .json file (its structure checked key by key)."""
    path = Path(path)
    name = f"contract file {str(path)!r}"
    if not path.is_file():
        raise ContractError(f"{name} does not exist")
    doc = read_json(path, name) if path.suffix == ".json" else read_toml(path, name)
    doc.only(("input", "output", "output_mapping", "failsafe"))
    inputs, outputs = _fields(doc["input"]), _fields(doc["output"])
    n_out = sum(f.size for f in outputs)
    mapping = _mapping(doc.get("output_mapping", {}))
    return _make(f"file {path.name}", inputs, outputs, mapping,
                 _failsafe(doc.get("failsafe", 0.0), n_out, mapping))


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
