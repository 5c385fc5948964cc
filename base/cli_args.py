"""What every `quadpilot` sub-command shares: one-line errors and validated values.

Values are checked by argparse (`type=`) before any work starts, so a bad value ends with one
line naming its flag ("quadpilot train: error: argument --steps: must be an integer >= 1, got
'0'"), exit status 2 and nothing written. Checks that need two values (an output that is also
an input) raise `UsageError`, which the dispatcher prints the same way. Imports nothing heavy:
every parser is built from this module on each call, `--help` included.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path


class UsageError(ValueError):
    """Bad input from the user: printed as one line, exit status 2."""


class OneLineParser(argparse.ArgumentParser):
    """argparse, but an error is one line (no usage block): "PROG: error: MESSAGE"."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n")


def integer(minimum: int, maximum: int | None = None):
    """An argparse type: an integer in [minimum, maximum]."""
    span = f">= {minimum}" if maximum is None else f"in {minimum}..{maximum}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer {span}, got {text!r}") from None
        if value < minimum or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"must be an integer {span}, got {text!r}")
        return value

    parse.__name__ = f"integer {span}"
    return parse


def number(minimum: float, *, strict: bool = True):
    """An argparse type: a finite number > minimum (>= minimum with strict=False)."""
    span = f"{'>' if strict else '>='} {minimum:g}"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value) or value < minimum or (strict and value == minimum):
            raise argparse.ArgumentTypeError(f"must be a finite number {span}, got {text!r}")
        return value

    parse.__name__ = f"number {span}"
    return parse


SEED = integer(0, 2**32 - 1)
"""Seeds feed numpy's and torch's generators: non-negative, at most 32 bits."""


def same_file(a, b) -> bool:
    a, b = Path(a), Path(b)
    if a.exists() and b.exists():
        return os.path.samefile(a, b)
    return a.resolve() == b.resolve()


def input_file(flag: str, path) -> Path:
    """An input file that must exist (checked before any work)."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"{flag} {str(path)!r} " + ("is a folder, not a file" if path.is_dir()
                                                       else "does not exist"))
    return path


def output_file(flag: str, path, inputs: dict[str, str | os.PathLike] | None = None) -> Path:
    """Check an output file before any work: its folder exists and is writable, it is not a
    folder, and it is none of the inputs (which it would overwrite)."""
    path = Path(path)
    for in_flag, in_path in (inputs or {}).items():
        if in_path is not None and same_file(path, in_path):
            raise UsageError(f"{flag} {str(path)!r} is the input {in_flag}: "
                             "it would be overwritten")
    if path.is_dir():
        raise UsageError(f"{flag} {str(path)!r} is a folder, not a file")
    output_folder(flag, path.parent, must_exist=True)
    return path


def output_folder(flag: str, path, *, must_exist: bool = False) -> Path:
    """Check an output folder before any work: it (or, when it is to be created, its parent)
    is a writable folder."""
    path = Path(path)
    probe = path if (must_exist or path.exists()) else path.parent
    if not probe.is_dir():
        what = "folder" if probe == path else "parent folder"
        raise UsageError(f"{flag}: {what} {str(probe)!r} does not exist")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise UsageError(f"{flag}: folder {str(probe)!r} is not writable")
    return path
