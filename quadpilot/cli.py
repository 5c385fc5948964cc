"""The `quadpilot` command: a thin dispatcher over the packages.

Each package with commands has a `cli` module exposing `register(subparsers)`, which adds its
sub-command(s) with `set_defaults(func=...)`; `func(args)` returns an exit code. Errors that
users can cause are raised as ValueError, OSError or RuntimeError (or subclasses) and printed
here as one line, exit status 2.
"""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    from quadpilot.export import cli as export_cli
    from quadpilot.firmware_sim import cli as sitl_cli
    from quadpilot.firmware_sim import pil_cli
    from quadpilot import demo, experiment, report
    from quadpilot.train import cli as train_cli
    parser = argparse.ArgumentParser(prog="quadpilot", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for module in (train_cli, export_cli, sitl_cli, pil_cli, demo, experiment, report):
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("quadpilot: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError, RuntimeError) as exc:
        msg = " ".join(str(exc).split()) or type(exc).__name__
        print(f"quadpilot {args.command}: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
