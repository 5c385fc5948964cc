"""The layers import one way: base <- sim <- train <- export <- c_runtime <- firmware_sim <- the
roof (quadpilot/: cli, demo, eval, experiment, report). Measured on the package as installed:
every module of pyproject's `packages`, read from the folder its `package-dir` maps it to, named
`quadpilot.*` as Python imports it, and every `import`/`from ... import` in it (lazy ones in
functions included, relative ones resolved) parsed with ast."""

from __future__ import annotations

import ast
from pathlib import Path

from package_tree import installed_modules

LAYERS = ("base", "sim", "train", "export", "c_runtime", "firmware_sim", "roof")


def imported_names(name: str, source: Path) -> set[str]:
    """Every module `name` imports (the names imported from it included: they may be modules)."""
    package = name if source.stem == "__init__" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(source.read_text(), str(source))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join([*parent, *([node.module] if node.module else [])])
            found |= {base} | {f"{base}.{alias.name}" for alias in node.names}
    return found


def layer(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "quadpilot":
        return None
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else "roof"


def layer_imports(modules: dict[str, Path]) -> list[tuple[str, str, str, str]]:
    """(importing module, its layer, imported module, its layer) for every import that crosses
    from one layer into another."""
    return sorted({(name, layer(name), target, layer(target))
                   for name, source in modules.items() for target in imported_names(name, source)
                   if layer(target) not in (None, layer(name))})


def upward(crossings) -> list:
    return [c for c in crossings if LAYERS.index(c[3]) > LAYERS.index(c[1])]


def layer_cycles(crossings) -> list[list[str]]:
    """The cycles of the layer graph (its strongly connected components of more than one)."""
    graph = {a: set() for a in LAYERS}
    for _, a, _, b in crossings:
        graph[a].add(b)
    reach = {a: set() for a in LAYERS}
    for a in LAYERS:
        todo = list(graph[a])
        while todo:
            b = todo.pop()
            if b not in reach[a]:
                reach[a].add(b)
                todo.extend(graph[b])
    components = {tuple(sorted({a} | {b for b in reach[a] if a in reach[b]})) for a in LAYERS}
    return [list(c) for c in sorted(components) if len(c) > 1]


def test_every_installed_module_is_read():
    modules = installed_modules()
    assert {"quadpilot.base.artifacts", "quadpilot.sim.contract", "quadpilot.cli",
            "quadpilot.export.codegen", "quadpilot.firmware_sim.sitl"} <= set(modules)
    assert {layer(m) for m in modules} >= {"base", "sim", "train", "export", "firmware_sim", "roof"}


def test_no_import_runs_back_up_and_no_layer_cycle():
    crossings = layer_imports(installed_modules())
    assert upward(crossings) == []
    assert layer_cycles(crossings) == []


def test_base_imports_no_other_layer():
    crossings = layer_imports(installed_modules())
    assert [c for c in crossings if c[1] == "base"] == []


def test_an_upward_import_and_its_cycle_are_caught(tmp_path):
    """The check can fail: a sim module importing the roof, relatively and lazily."""
    (tmp_path / "pyproject.toml").write_text(
        '[tool.setuptools]\npackages = ["quadpilot", "quadpilot.sim"]\n'
        '[tool.setuptools.package-dir]\n"quadpilot" = "quadpilot"\n"quadpilot.sim" = "sim"\n')
    for folder, text in (("quadpilot", "from quadpilot.sim import env\n"),
                         ("sim", "def f():\n    from ..demo import run\n")):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "__init__.py").write_text(text)
    crossings = layer_imports(installed_modules(tmp_path))
    assert ("quadpilot.sim", "sim", "quadpilot.demo", "roof") in upward(crossings)
    assert layer_cycles(crossings) == [["roof", "sim"]]
