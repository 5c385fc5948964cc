"""Structural checks of data files: every reader of a checkpoint dict, contract, quantization,
experiment, run or metrics document asks for what it needs through `Doc`, which refuses
anything else with one line naming the file and the key (`SchemaError`, a ValueError, so the
command prints it and exits 2).

    doc = read_json(path)                       # or Doc(value, "checkpoint 'ck.pt'")
    runs = doc["runs"].array()                  # a list, else "FILE: key 'runs' must be a list"
    seed = doc["seeds"].integer(minimum=1)
    name = doc.get("name", "default").text()

Self-contained: no other quadpilot module is imported here.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

MISSING = object()


class SchemaError(ValueError):
    """A data file does not have the structure its reader needs."""


def describe(value) -> str:
    """A short phrase for what a value is (for the error line)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"a boolean ({value})"
    if isinstance(value, (int, float)):
        return f"a number ({value!r})"
    if isinstance(value, str):
        shown = value if len(value) <= 20 else value[:17] + "..."
        return f"a string ({shown!r})"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, (list, tuple)):
        return "a list"
    return f"a {type(value).__name__}"


@dataclass(frozen=True)
class Doc:
    """A value read from `file`, at `key` (a dotted path; "" for the top level)."""

    value: object
    file: str
    key: str = ""

    def where(self) -> str:
        return f"{self.file}: " + (f"key {self.key!r}" if self.key else "the top level")

    def fail(self, why: str) -> SchemaError:
        return SchemaError(f"{self.where()} {why}")

    def _must(self, ok: bool, what: str):
        if not ok:
            raise self.fail(f"must be {what}, not {describe(self.value)}")
        return self.value

    def _child(self, name) -> str:
        if isinstance(name, int):
            return f"{self.key}[{name}]"
        return f"{self.key}.{name}" if self.key else str(name)

    # -- containers --------------------------------------------------------------------------
    def table(self) -> dict:
        return self._must(isinstance(self.value, dict), "a table")

    def array(self, length: int | None = None) -> list:
        value = self._must(isinstance(self.value, (list, tuple)), "a list")
        if length is not None and len(value) != length:
            raise self.fail(f"must hold {length} entries, not {len(value)}")
        return list(value)

    def __getitem__(self, name: str) -> "Doc":
        table = self.table()
        if name not in table:
            raise SchemaError(f"{self.file}: key {self._child(name)!r} is missing")
        return Doc(table[name], self.file, self._child(name))

    def get(self, name: str, default=MISSING) -> "Doc":
        """The entry `name`, or `default` in its place when absent."""
        table = self.table()
        if name not in table and default is MISSING:
            return self[name]
        return Doc(table.get(name, default), self.file, self._child(name))

    def has(self, name: str) -> bool:
        return name in self.table()

    def items(self) -> list[tuple[str, "Doc"]]:
        return [(k, Doc(v, self.file, self._child(k))) for k, v in self.table().items()]

    def elements(self, length: int | None = None) -> list["Doc"]:
        return [Doc(v, self.file, self._child(i)) for i, v in enumerate(self.array(length))]

    def only(self, allowed) -> "Doc":
        """This table, if it has no key outside `allowed`."""
        extra = sorted(set(self.table()) - set(allowed))
        if extra:
            raise self.fail(f"has unknown keys {extra}")
        return self

    # -- scalars -----------------------------------------------------------------------------
    def text(self) -> str:
        return self._must(isinstance(self.value, str), "a string")

    def flag(self) -> bool:
        return self._must(isinstance(self.value, bool), "true or false")

    def integer(self, minimum: int | None = None) -> int:
        value = self._must(isinstance(self.value, int) and not isinstance(self.value, bool),
                           "an integer")
        if minimum is not None and value < minimum:
            raise self.fail(f"must be an integer >= {minimum}, not {value}")
        return value

    def number(self, minimum: float | None = None, *, finite: bool = True) -> float:
        """A number (integers accepted): finite unless `finite` is False (a parameter whose
        value is judged later), at least `minimum` if given."""
        ok = isinstance(self.value, (int, float)) and not isinstance(self.value, bool)
        if finite:
            value = float(self._must(ok and math.isfinite(self.value), "a finite number"))
        else:
            value = float(self._must(ok, "a number"))
        if minimum is not None and not value >= minimum:
            raise self.fail(f"must be a number >= {minimum:g}, not {value!r}")
        return value

    def numbers(self, length: int | None = None, minimum: float | None = None) -> list[float]:
        return [e.number(minimum) for e in self.elements(length)]

    def choice(self, options) -> str:
        value = self.text()
        if value not in options:
            raise self.fail(f"must be one of {', '.join(map(repr, options))}, not {value!r}")
        return value


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not JSON (strict JSON has no NaN or Infinity)")


def read_json(path, what: str | None = None) -> Doc:
    """The parsed JSON document at `path` as a Doc; missing, unreadable, not UTF-8 or not
    strict JSON: one SchemaError line naming the file."""
    path = Path(path)
    name = what or repr(str(path))
    try:
        text = path.read_bytes().decode("utf-8")
        return Doc(json.loads(text, parse_constant=_refuse_constant), name)
    except FileNotFoundError:
        raise SchemaError(f"{name} does not exist") from None
    except UnicodeDecodeError:
        raise SchemaError(f"{name} is not UTF-8 text (not JSON)") from None
    except (ValueError, RecursionError) as exc:
        raise SchemaError(f"{name} is not valid JSON ({' '.join(str(exc).split())})") from None
    except OSError as exc:
        raise SchemaError(f"{name} cannot be read ({exc.strerror or exc})") from None


def read_toml(path, what: str | None = None) -> Doc:
    """The parsed TOML document at `path` as a Doc (see read_json)."""
    path = Path(path)
    name = what or repr(str(path))
    try:
        return Doc(tomllib.loads(path.read_bytes().decode("utf-8")), name)
    except FileNotFoundError:
        raise SchemaError(f"{name} does not exist") from None
    except UnicodeDecodeError:
        raise SchemaError(f"{name} is not UTF-8 text (not TOML)") from None
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise SchemaError(f"{name} is not valid TOML ({' '.join(str(exc).split())})") from None
    except OSError as exc:
        raise SchemaError(f"{name} cannot be read ({exc.strerror or exc})") from None
