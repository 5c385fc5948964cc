"""`quadpilot report DIR` (its parser; the report itself is quadpilot.report)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("report",
                       help="write DIR/report.md (figures, tables) from an experiment folder")
    p.add_argument("dir", help="folder written by `quadpilot experiment thesis --out DIR`")
    p.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    from quadpilot.report import write_report
    return write_report(args.dir)
