"""The package as setuptools installs it: each module of pyproject's `packages`, named as Python
imports it (`quadpilot.*`), read from the folder the `package-dir` mapping gives it."""

from __future__ import annotations

import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def installed_modules(repo: Path = REPO) -> dict[str, Path]:
    """`quadpilot.*` module name -> source file, as setuptools installs them."""
    tool = tomllib.loads((repo / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapping = tool["package-dir"]
    modules = {}
    for package in tool["packages"]:
        root = max((p for p in mapping if package == p or package.startswith(p + ".")), key=len)
        folder = repo / mapping[root] / Path(*package[len(root):].split(".")[1:])
        for source in sorted(folder.glob("*.py")):
            name = package if source.stem == "__init__" else f"{package}.{source.stem}"
            modules[name] = source
    return modules
