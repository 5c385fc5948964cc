"""The `quadpilot` command: a thin dispatcher over the packages.

Each package with commands has a `cli` module exposing `register(subparsers)`, which adds its
sub-command(s) with `set_defaults(func=...)`; `func(args)` returns an exit code. The `cli`
modules import only what their parsers need (no torch, onnx, matplotlib or pybullet: the work
is imported by `func`), so `--help` answers at once. Errors that users can cause are raised as
ValueError (`UsageError` is one), OSError or RuntimeError (or subclasses) and printed here as
one line, exit status 2, as is a package missing from a core install (the extra that brings
it named); Ctrl-C ends with one line and exit status 130.
"""

from __future__ import annotations

import importlib
import sys

import quadpilot
from quadpilot.base.cli_args import OneLineParser, UsageError

COMMAND_MODULES = ("quadpilot.train.cli", "quadpilot.eval_cli", "quadpilot.export.cli",
                   "quadpilot.firmware_sim.cli", "quadpilot.firmware_sim.pil_cli",
                   "quadpilot.firmware_sim.px4_cli", "quadpilot.demo", "quadpilot.experiment",
                   "quadpilot.report_cli")

EXTRAS = {"torch": "train", "onnxscript": "train", "tqdm": "train", "matplotlib": "report",
          "scipy": "report", "statsmodels": "report"}
"""The optional packages a command may need -> the extra of pyproject.toml that installs them."""

__all__ = ["UsageError", "build_parser", "main"]


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="quadpilot", description=quadpilot.__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except KeyboardInterrupt:
        print("quadpilot: interrupted", file=sys.stderr)
        return 130
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"quadpilot {args.command}: interrupted", file=sys.stderr)
        return 130
    except ModuleNotFoundError as exc:
        package = (exc.name or "").split(".")[0]
        if package not in EXTRAS:
            raise
        print(f"quadpilot {args.command}: error: needs {package}, which this installation lacks: "
              f"pip install 'quadpilot[{EXTRAS[package]}]'", file=sys.stderr)
        return 2
    except (ValueError, OSError, RuntimeError) as exc:
        msg = " ".join(str(exc).split()) or type(exc).__name__
        print(f"quadpilot {args.command}: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
