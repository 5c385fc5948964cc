"""Issue 19 case 1: no text from a file becomes C. The one escaping rule (quadpilot.base.c_text)
is proven over arbitrary text: the generated policy compiles with -std=c99 -Werror -trigraphs
and its preprocessed token stream is the same as with plain text in every free-text slot; the
concrete attack of the issue (a constructor calling system()) builds into nothing that runs."""

import shutil
import subprocess

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from onnx import helper

from hostile_files import F32, graph, listing, refusal, save
from quadpilot.base.c_text import c_comment, c_identifier, c_string
from quadpilot.export.codegen.generator import generate
from quadpilot.export.onnx_graph import lower_model
from quadpilot.export.policy_contract import IOField, OutputMapping, PolicyContract
from quadpilot.resources import c_runtime_dir

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
FLAGS = ["-std=c99", "-trigraphs", "-Wall", "-Wextra", "-Werror", "-pedantic"]
ATTACKS = [
    "*/ __attribute__((constructor)) static void pwn(void) { system(\"touch PWNED\"); } /*",
    "*\\\n/ __attribute__((constructor)) static void pwn(void) { system(\"touch PWNED\"); } /*",
    "*?" "?/\n/ __attribute__((constructor)) static void pwn(void) { system(\"touch PWNED\"); }",
    "\"; int injected = 1; const char *s = \"", "\\", "??/", "*", "/", "\u2028\u00e9\x00\x7f",
]
TEXT = st.text(alphabet=st.one_of(st.sampled_from(list("*/\\?\"'\n\r\t =(!<>-)#%:;")),
                                  st.characters()), max_size=40)


def hostile_program(text: str):
    """A small policy whose every free-text slot holds `text`: node and tensor names, the
    file's metadata, the contract's source, units, frames and meanings."""
    nodes = [helper.make_node("MatMul", ["obs", "w"], [f"t:{text}"], name=f"mm:{text}"),
             helper.make_node("Tanh", [f"t:{text}"], ["y"], name=f"tanh:{text}")]
    w = np.random.default_rng(0).normal(0, 0.3, (18, 4)).astype(F32)
    meta = {k: text for k in ("checkpoint_sha256", "reward", "seed", "training_steps")}
    model = graph(nodes, {"w": w}, metadata=meta)
    contract = PolicyContract(f"file {text}", (IOField("obs", 18, text, text, text),),
                              (IOField("motor", 4, text, text, text),),
                              OutputMapping("clip", "unit"), (0.0,) * 4, "0123456789abcdef")
    return lower_model(model, "0" * 64, contract)


def preprocessed(folder, text: str) -> list[str]:
    """Write the generated policy into `folder`; check it compiles warning-free; return the
    preprocessed token stream of policy.c (policy.h included)."""
    for name, body in generate(hostile_program(text), f"{text}.onnx", "test").items():
        (folder / name).write_text(body)
    include = ["-I", str(folder), "-I", str(c_runtime_dir() / "include")]
    src = str(folder / "policy.c")
    subprocess.run(["gcc", *FLAGS, "-fsyntax-only", *include, src], check=True,
                   capture_output=True)
    out = subprocess.run(["gcc", "-std=c99", "-trigraphs", "-E", "-P", *include, src],
                         check=True, capture_output=True, text=True).stdout
    return out.split()


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    return preprocessed(tmp_path_factory.mktemp("plain"), "x")


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.one_of(TEXT, st.sampled_from(ATTACKS)))
def test_case1_c_injection_property(tmp_path, baseline, text):
    assert preprocessed(tmp_path, text) == baseline


@pytest.mark.parametrize("text", ATTACKS)
def test_case1_escaped_text_has_nothing_live(text):
    for safe, live in ((c_comment(text), ("\\", "??", "*/", "/*")),
                       (c_string(text)[1:-1], ("\\", "??", '"'))):
        assert all(" " <= ch <= "~" for ch in safe)
        assert not any(x in safe for x in live)
    assert c_comment("*x/")[0] == " " and c_comment("*x/")[-1] == " "


@pytest.mark.parametrize("name", ["_x", "__reserved", "a-b", "é", "x" * 64, "1a", ""])
def test_case1_identifiers_checked_not_rewritten(name):
    with pytest.raises(ValueError, match="is not a C identifier"):
        c_identifier(name, "field")


ATTACK_TOML = '''
[[input]]
name = "obs"
size = 18
unit = {attack}
frame = {attack}
meaning = {attack}
[[output]]
name = "motor"
size = 4
unit = {attack}
'''


@pytest.fixture(scope="module")
def runtime_objects(tmp_path_factory):
    """The c_runtime compiled once (what --with-runtime would copy beside policy.c)."""
    folder = tmp_path_factory.mktemp("runtime")
    root = c_runtime_dir()
    objects = []
    for src in sorted((root / "src").glob("*.c")):
        obj = folder / (src.stem + ".o")
        subprocess.run(["cc", "-std=c99", "-ffp-contract=off", "-c", f"-I{root / 'include'}",
                        f"-I{root / 'src'}", "-o", str(obj), str(src)], check=True)
        objects.append(str(obj))
    return objects


@pytest.mark.parametrize("attack", ATTACKS[:3])
def test_case1_contract_and_metadata_attack_builds_inert(tmp_path, runtime_objects, attack):
    """The issue's attack: a contract file's unit/frame/meaning and a foreign ONNX file's
    checkpoint_sha256 try to add a constructor calling system(); the folder is built with the
    README's cc line and run: nothing is touched, and no such token survives preprocessing."""
    from quadpilot.cli import main as quadpilot_main
    toml_string = '"' + attack.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    contract = tmp_path / "c.toml"
    contract.write_text(ATTACK_TOML.format(attack=toml_string))
    w = np.zeros((18, 4), F32)
    model = graph([helper.make_node("MatMul", ["obs", "w"], ["y"], name=attack)], {"w": w},
                  metadata={"checkpoint_sha256": attack, "reward": attack})
    onnx_path = save(model, tmp_path / "foreign.onnx")
    out = tmp_path / "out"
    out.mkdir()
    assert quadpilot_main(["export", "c", str(onnx_path), "--out", str(out), "--contract",
                           str(contract)]) == 0
    main_c = tmp_path / "main.c"
    main_c.write_text('#include "policy.h"\nint main(void) { float o[QP_OBS_DIM] = {0}, '
                      'a[QP_ACT_DIM]; return quadpilot_policy(o, a); }\n')
    exe = tmp_path / "policy_demo"
    subprocess.run(["cc", *FLAGS, "-ffp-contract=off", "-O2", f"-I{out}",
                    f"-I{c_runtime_dir() / 'include'}", "-o", str(exe), str(main_c),
                    str(out / "policy.c"), *runtime_objects], check=True, cwd=tmp_path)
    assert subprocess.run([str(exe)], cwd=tmp_path).returncode == 0
    assert not (tmp_path / "PWNED").exists()
    tokens = subprocess.run(["cc", "-std=c99", "-trigraphs", "-E", "-P", f"-I{out}",
                             f"-I{c_runtime_dir() / 'include'}", str(out / "policy.c")],
                            check=True, capture_output=True, text=True).stdout
    assert "system" not in tokens and "constructor" not in tokens


def test_case1_field_named_like_a_macro_refused(tmp_path, capsys):
    """A field `dim` would redefine QP_OBS_DIM (the input check would then read 0 floats)."""
    contract = tmp_path / "c.toml"
    contract.write_text('[[input]]\nname = "dim"\nsize = 18\n[[output]]\nname = "m"\nsize = 4\n')
    w = np.zeros((18, 4), F32)
    onnx_path = save(graph([helper.make_node("MatMul", ["obs", "w"], ["y"])], {"w": w}),
                     tmp_path / "p.onnx")
    out = tmp_path / "out"
    out.mkdir()
    line = refusal(capsys, ["export", "c", onnx_path, "--out", out, "--contract", contract])
    assert "the macro QP_OBS_DIM would be defined twice" in line
    assert listing(out) == []
