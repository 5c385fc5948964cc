"""Where the shipped C sources and policies are, and where builds go.

Installed from a wheel, `c_runtime/` and `policies/` travel as package data inside the
`quadpilot` package; in a source checkout (or an editable install) they are the top-level
folders beside it. Builds never go next to the sources: they go to a per-user cache,
`$QUADPILOT_CACHE` when set, else `$XDG_CACHE_HOME/quadpilot`, else `~/.cache/quadpilot`.
"""

from __future__ import annotations

import os
from pathlib import Path

# base/ is quadpilot/base in a wheel (data beside it in quadpilot/) and the checkout's base/
# (data beside it at the top level): either way the shipped folders are its siblings.
_ROOT = Path(__file__).resolve().parent.parent


def data_dir(name: str) -> Path:
    """The shipped folder `name` (c_runtime, policies): package data or the checkout's."""
    candidate = _ROOT / name
    if candidate.is_dir():
        return candidate
    raise FileNotFoundError(f"quadpilot's {name}/ folder is missing from this installation")


def c_runtime_dir() -> Path:
    return data_dir("c_runtime")


def shipped_policy(name: str = "hover_int_dr") -> Path:
    """checkpoint.pt of a shipped policy."""
    return data_dir("policies") / name / "checkpoint.pt"


def cache_dir(*parts: str) -> Path:
    """A folder under the per-user build cache (created)."""
    root = os.environ.get("QUADPILOT_CACHE")
    if not root:
        xdg = os.environ.get("XDG_CACHE_HOME")
        root = str(Path(xdg) / "quadpilot") if xdg else str(Path.home() / ".cache" / "quadpilot")
    path = Path(root).expanduser().joinpath(*parts)
    path.mkdir(parents=True, exist_ok=True)
    return path
