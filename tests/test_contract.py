"""The contract is the one source of every number the C and the Python side use, and travels in
every artefact: the generated header is current, no contract number is typed into C or Python by
hand, and an artefact for another layout or control rate is refused with one line."""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quadpilot.base.resources import c_runtime_dir
from quadpilot.sim import contract as K
from quadpilot.sim.contract_header import c_float, header_text
from package_tree import installed_modules

REPO = Path(__file__).resolve().parents[1]
C_DIRS = (REPO / "c_runtime", REPO / "firmware_sim")


def test_generated_header_is_current():
    path = c_runtime_dir() / "include" / "qp_contract.h"
    assert path.read_text() == header_text(), "run python -m quadpilot.sim.contract_header"
    res = subprocess.run([sys.executable, "-m", "quadpilot.sim.contract_header", "--check"])
    assert res.returncode == 0


def test_check_mode_fails_on_a_stale_header(tmp_path):
    stale = tmp_path / "qp_contract.h"
    stale.write_text(header_text().replace("QP_CONTROL_HZ 20", "QP_CONTROL_HZ 50"))
    res = subprocess.run(
        [sys.executable, "-m", "quadpilot.sim.contract_header", "--check", str(stale)],
        capture_output=True, text=True
    )
    assert res.returncode == 1 and "stale" in res.stderr


def test_header_floats_are_the_float32_numpy_uses():
    for value in (K.POSITION_SATURATION_M, K.INTEGRAL_LIMIT_M_S, K.INTEGRAL_BAND_M, 0.05):
        literal = c_float(value)
        assert np.float32(float.fromhex(literal[:-1])) == np.float32(value)
    assert f"QP_CONTRACT_HASH_BASE 0x{K.contract_hash('base')}ULL" in header_text()


def _c_sources():
    for d in C_DIRS:
        for p in sorted(d.rglob("*.[ch]")):
            if p.name != "qp_contract.h" and "build" not in p.parts:
                yield p


@pytest.mark.parametrize("pattern", [
    r"\b3\.2f?\b",                        # saturation radius
    r"\b0\.3f\b",                         # integral band
    r"\b0\.05f?\b", r"\b50U\b",           # control period
    r"#define\s+\w*(DIM|OBS|SIZE)\w*\s+(18|21)\b",  # observation sizes
])
def test_no_contract_number_typed_into_c(pattern):
    hits = [f"{p.relative_to(REPO)}:{i + 1}: {line.strip()}" for p in _c_sources()
            for i, line in enumerate(p.read_text().splitlines()) if re.search(pattern, line)]
    assert not hits, hits


def _python_sources():
    tree = {*installed_modules().values(), *REPO.glob("bench/*.py"), *REPO.glob("examples/*.py")}
    return sorted(p for p in tree if p != REPO / "sim" / "contract.py")


def _constant(node):
    return node.value if isinstance(node, ast.Constant) else None


SHAPE_CALLS = {"reshape", "zeros", "empty", "ones", "full", "uniform", "normal", "randn"}


def typed_contract_numbers(source: str) -> list[str]:
    """Contract numbers typed into Python code (comments and strings are not code): a field's
    span as a slice (`obs[:, 0:3]`, the last index), `[:18]`, an observation size in a shape, a
    comparison or a shape-taking call (`(n, 18)`, `== 21`, `reshape(18)`), the field sizes
    (`[3, 9, 3, 3]`)."""
    spans, sizes = set(), {K.obs_dim(layout) for layout in K.LAYOUTS}
    for layout in K.LAYOUTS:
        spans |= {(s.start, s.stop) for s in K.field_slices(layout).values()}
    field_sizes = [[f.size for f in fields] for fields in K.LAYOUTS.values()]
    tree = ast.parse(source)
    parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
    hits = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Subscript):
            index = node.slice.elts[-1] if isinstance(node.slice, ast.Tuple) else node.slice
            if isinstance(index, ast.Slice) and index.step is None:
                lo, hi = _constant(index.lower), _constant(index.upper)
                if (lo, hi) in spans or (index.lower is None and hi in sizes):
                    hits.append((node.lineno, f"slice {ast.unparse(index)}"))
        elif isinstance(node, ast.Constant) and type(node.value) is int and node.value in sizes:
            parent = parents.get(node)
            call = parent.func.attr if isinstance(parent, ast.Call) and isinstance(
                parent.func, ast.Attribute) else None
            if isinstance(parent, (ast.Tuple, ast.List, ast.Compare)) or call in SHAPE_CALLS:
                hits.append((node.lineno, f"size {ast.unparse(parent)}"))
        elif (isinstance(node, (ast.List, ast.Tuple))
              and [_constant(e) for e in node.elts] in field_sizes):
            hits.append((node.lineno, f"field sizes {ast.unparse(node)}"))
    return [f"{line}: {what}" for line, what in sorted(hits)]


def test_no_contract_number_typed_into_python():
    hits = [f"{p.relative_to(REPO)}:{hit}" for p in _python_sources()
            for hit in typed_contract_numbers(p.read_text())]
    assert not hits, hits


def test_typed_contract_numbers_are_found():
    """The scan can fail: each kind is found, and look-alikes that are no contract are not."""
    found = typed_contract_numbers("a = obs[:, 0:3]\nb = obs[3:12]\nc = obs[:18]\n"
                                   "d = np.zeros((n, 18))\ne = x.shape[1] == 21\n"
                                   "f = np.repeat(s, [3, 9, 3, 3])\ng = v.reshape(18)\n")
    assert [hit.split(":")[0] for hit in found] == ["1", "2", "3", "4", "5", "6", "7"], found
    assert typed_contract_numbers("grid[0:3, 0]\nrgb[..., :3]\nexport(opset=18)\n"
                                  "OPSETS = range(17, 21)\n# obs[0:3]\ns = 'obs[:, 0:3]'\n") == []


def test_control_period_is_part_of_the_hash():
    assert K.contract_hash("base", 20) != K.contract_hash("base", 50)
    assert K.check_contract(K.contract_hash("integral"), "x") == "integral"
    with pytest.raises(K.ContractMismatch, match=r"made for a 40 Hz control rate .* at 20 Hz"):
        K.check_contract(K.contract_hash("base", 40), "ONNX file")


def test_artefacts_from_before_the_rate_was_in_the_hash_read_as_20_hz():
    for layout in K.LAYOUTS:
        assert K.check_contract(K.contract_hash(layout, None), "old checkpoint") == layout
    with pytest.raises(K.ContractMismatch, match="expects one of"):
        K.check_contract("0123456789abcdef", "ONNX file")


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs g++")
def test_headers_compile_as_cpp(tmp_path):
    """A C++ autopilot can include the runtime's and firmware's headers (extern "C" guards)."""
    src = tmp_path / "use.cpp"
    src.write_text(
        '#include "qp_contract.h"\n#include "qp_kernels.h"\n#include "qp_observation.h"\n'
        '#include "semihost.h"\nstatic_assert(QP_MOTORS == 4, "four motors");\n'
        "int main() { qp_state s{}; float t[3] = {0, 0, 0}; float obs[QP_OBSERVATION_DIM];\n"
        "  return qp_build_observation(&s, t, obs); }\n"
    )
    rt = c_runtime_dir()
    res = subprocess.run(["g++", "-std=c++11", "-Wall", "-Werror", "-fsyntax-only",
                          f"-I{rt / 'include'}", f"-I{rt / 'm4'}", str(src)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
