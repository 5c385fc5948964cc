"""Issue 19 cases 5 and 6: every structural read of a data file goes through one schema check
(quadpilot.base.schema) that names the file and the key. Each reader is fed truncated,
retyped and reordered documents: a broken one is exit 2 (or SchemaError in-process), one
line, nothing written; a reordered one reads as the original. Experiment dead ends: a
malformed manifest is refused, never rewritten; a stale or garbage done.json is re-verified
and the run redone."""

from __future__ import annotations

import copy
import json
import random

import numpy as np
import pytest

from hostile_files import dense_graph, listing, refusal, save
from quadpilot.base.json_doc import json_bytes
from quadpilot.base.schema import Doc, SchemaError
from quadpilot.evals import FLIGHTS, METRIC_SIZES, check_evals, flight_key
from quadpilot.runs import BASELINE, DONE, RunSpec, check_done, verified_done

OTHER_TYPES = (None, 5, "x", [], {}, True, 1.5)


def kind(value) -> str:
    return "number" if isinstance(value, (int, float)) and not isinstance(value, bool) \
        else type(value).__name__


def paths(value, prefix=()):
    """Every key path into a JSON document (tables and lists)."""
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, list):
        items = enumerate(value)
    else:
        return
    for k, v in items:
        yield prefix + (k,)
        yield from paths(v, prefix + (k,))


def retyped(doc, path, new):
    doc = copy.deepcopy(doc)
    at = doc
    for k in path[:-1]:
        at = at[k]
    at[path[-1]] = new
    return doc


def mutations(doc, skip=lambda path: False):
    """(label, text) of broken variants: truncations, then each value retyped."""
    text = json.dumps(doc)
    for cut in sorted({1, len(text) // 3, len(text) // 2, len(text) - 1}):
        yield f"truncated at {cut}", text[:cut]
    yield "binary", "\x00\xff garbage"
    yield "top level a list", json.dumps([doc])
    yield "NaN", text.replace("1.5", "NaN", 1) if "1.5" in text else "NaN"
    for path in paths(doc):
        if skip(path):
            continue
        at = doc
        for k in path:
            at = at[k]
        new = next(v for v in OTHER_TYPES if kind(v) != kind(at))
        yield f"{'.'.join(map(str, path))} -> {new!r}", json.dumps(retyped(doc, path, new))


def reordered(doc, seed=0):
    rng = random.Random(seed)
    if isinstance(doc, dict):
        keys = list(doc)
        rng.shuffle(keys)
        return {k: reordered(doc[k], seed + 1) for k in keys}
    if isinstance(doc, list):
        return [reordered(v, seed + 1) for v in doc]
    return doc


# -- contract files (JSON) -------------------------------------------------------------------

CONTRACT = {"input": [{"name": "obs", "size": 18, "unit": "mixed", "frame": "ENU"}],
            "output": [{"name": "motor", "size": 4}],
            "output_mapping": {"kind": "affine", "target": "pwm_percent", "scale": 100.0,
                               "offset": 1.5},
            "failsafe": [0.0, 0.0, 0.0, 0.0]}


def test_case5_contract_json_fuzz(tmp_path, capsys):
    onnx_path = save(dense_graph(), tmp_path / "p.onnx")
    contract = tmp_path / "c.json"
    out = tmp_path / "out"
    out.mkdir()
    contract.write_text(json.dumps(reordered(CONTRACT)))
    from quadpilot.cli import main as quadpilot_main
    assert quadpilot_main(["contract", "show", str(onnx_path), "--contract", str(contract)]) == 0
    capsys.readouterr()
    # failsafe: one number stands for all outputs, so a number there is not a retyping.
    for label, text in mutations(CONTRACT, skip=lambda p: p == ("failsafe",)):
        contract.write_text(text)
        line = refusal(capsys, ["export", "c", onnx_path, "--out", out, "--contract", contract])
        assert f"contract file '{contract}'" in line or "contract" in line, (label, line)
        assert listing(out) == [], label


@pytest.mark.parametrize("top", ["[]", "5", "null", '"text"'])
def test_case5_contract_top_level_not_a_table(tmp_path, capsys, top):
    contract = tmp_path / "c.json"
    contract.write_text(top)
    line = refusal(capsys, ["contract", "show", save(dense_graph(), tmp_path / "p.onnx"),
                            "--contract", contract])
    assert f"contract file '{contract}': the top level must be a table" in line


# -- quantization.json -----------------------------------------------------------------------

@pytest.fixture(scope="module")
def quantized(tmp_path_factory):
    """A quantised policy folder (random weights, int8, random calibration rows)."""
    from quadpilot.cli import main as quadpilot_main
    from quadpilot.train.checkpoint import random_checkpoint
    folder = tmp_path_factory.mktemp("q")
    random_checkpoint(folder / "ck.pt")
    assert quadpilot_main(["export", "onnx", str(folder / "ck.pt"), "--out",
                           str(folder / "policy.onnx"), "--exporter", "torchscript",
                           "--opset", "17"]) == 0
    rows = np.random.default_rng(0).normal(0, 1, (400, 18)).astype(np.float32)
    np.save(folder / "cal.npy", rows)
    assert quadpilot_main(["export", "c", str(folder / "policy.onnx"), "--out", str(folder),
                           "--quantize", "int8", "--calibration", str(folder / "cal.npy")]) == 0
    return folder


def test_case5_quantization_json_fuzz(quantized, tmp_path):
    from quadpilot.export.quantize.saved import SAVED_NAME, load_quantized
    doc = json.loads((quantized / SAVED_NAME).read_text())
    folder = tmp_path / "q"
    folder.mkdir()
    (folder / "policy.onnx").write_bytes((quantized / "policy.onnx").read_bytes())
    (folder / SAVED_NAME).write_text(json.dumps(reordered(doc)))
    load_quantized(folder)
    read = {"format", "mode", "onnx_sha256", "ranges"}   # the rest is a record for the reader
    broken = [*mutations({k: v for k, v in doc.items() if k in read},
                         skip=lambda p: p[0] == "ranges" and len(p) > 2),
              ("ranges: {}", json.dumps({**doc, "ranges": {}})),
              ("a list document", json.dumps([doc]))]
    for label, text in broken:
        (folder / SAVED_NAME).write_text(text)
        with pytest.raises(ValueError) as refused:
            load_quantized(folder)
        line = str(refused.value)
        assert "\n" not in line and SAVED_NAME in line, (label, line)


# -- experiment.json ---------------------------------------------------------------------------

EXPERIMENT = ["experiment", "thesis", "--seeds", "1", "--rewards", "rp", "--steps", "64",
              "--workers", "1"]
MANIFEST = {"runs": ["baseline", "rp_seed0"], "steps": 64,
            "sessions": [{"started_utc": "2026-01-01T00:00:00Z", "backend": "local"}]}


def unread_session_key(path) -> bool:
    """A session's keys other than started_utc are a record, not read back."""
    return path[0] == "sessions" and len(path) == 3 and path[2] != "started_utc"


def test_case6_manifest_validated_never_rewritten(tmp_path, capsys, monkeypatch):
    def accepted(*args):
        raise AssertionError("a malformed manifest was accepted")
    monkeypatch.setattr("quadpilot.experiment.run_local", accepted)
    out = tmp_path / "exp"
    out.mkdir()
    broken = [*mutations(MANIFEST, skip=unread_session_key),
              ("runs a string", json.dumps({**MANIFEST, "runs": "abc"})),
              ("no started_utc", json.dumps({**MANIFEST, "sessions": [{"backend": "local"}]})),
              ("a list", "[1, 2]"),
              ("a run name with a path", json.dumps({**MANIFEST, "runs": ["../../x"]}))]
    for label, text in broken:
        (out / "experiment.json").write_text(text)
        line = refusal(capsys, [*EXPERIMENT, "--out", out])
        assert "experiment.json" in line, (label, line)
        assert listing(out) == ["experiment.json"], label
        assert (out / "experiment.json").read_text() == text, label


def test_case5_report_on_a_malformed_manifest(tmp_path, capsys):
    (tmp_path / "experiment.json").write_text(json.dumps({**MANIFEST, "runs": "abc"}))
    line = refusal(capsys, ["report", tmp_path])
    assert "key 'runs' must be a list, not a string ('abc')" in line
    assert listing(tmp_path) == ["experiment.json"]


# -- done.json and evals.json ------------------------------------------------------------------

def baseline_evals() -> dict:
    metrics = {k: (250 if k == "steps" else [0.01] * n if n and n > 1 else 0.02)
               for k, n in METRIC_SIZES.items()}
    metrics["terminated"] = False
    return {"run": BASELINE, "reward": "rp", "seed": 0, "variant": BASELINE,
            "flights": {flight_key(s, v): dict(metrics) for s, v in FLIGHTS},
            "random_start_success": 1.0,
            "robustness": {c: {"success_rate": 1.0, "ss_abs_error_m": [0.01] * 3}
                           for c in ("nominal", "perturbed")}}


def write_baseline(folder, evals_text: str, done: dict | None = None) -> None:
    from quadpilot.base.artifacts import file_sha256
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "evals.json").write_text(evals_text)
    (folder / "traces.npz").write_bytes(b"PK\x05\x06" + bytes(18))   # an empty zip
    summary = done or {"run": BASELINE, "run_wall_s": 1.0, "ss_abs_error_m": [0.01] * 3,
                       "random_start_success": 1.0,
                       "evals_sha256": file_sha256(folder / "evals.json")}
    (folder / DONE).write_bytes(json_bytes(summary))


def test_case5_evals_json_fuzz(tmp_path):
    evals = baseline_evals()
    assert check_evals(Doc(reordered(evals), "evals.json"), policy=False)
    for label, text in mutations(evals):
        folder = tmp_path / "baseline"
        write_baseline(folder, text)
        with pytest.raises(SchemaError) as refused:
            check_done(folder, BASELINE)
        assert "evals.json" in str(refused.value) and "\n" not in str(refused.value), label


def test_case5_done_json_fuzz(tmp_path):
    folder = tmp_path / "baseline"
    write_baseline(folder, json.dumps(baseline_evals()))
    done = json.loads((folder / DONE).read_text())
    assert check_done(folder, BASELINE) == done
    for label, text in mutations(done):
        (folder / DONE).write_text(text)
        with pytest.raises(SchemaError) as refused:
            check_done(folder, BASELINE)
        assert DONE in str(refused.value) and "\n" not in str(refused.value), label


def test_case6_stale_done_json_means_the_run_is_redone(tmp_path, capsys):
    spec = RunSpec("rp", 0, BASELINE, 0, str(tmp_path))
    write_baseline(spec.folder, json.dumps(baseline_evals()))
    assert verified_done(spec) is not None
    (spec.folder / DONE).write_bytes(b"\x89PNG\x00\xff binary garbage")
    assert verified_done(spec, say=True) is None
    assert "doing it again" in capsys.readouterr().err
    write_baseline(spec.folder, json.dumps(baseline_evals()))
    (spec.folder / "evals.json").unlink()
    assert verified_done(spec) is None
    write_baseline(spec.folder, json.dumps(baseline_evals()))
    (spec.folder / "evals.json").write_text(json.dumps({**baseline_evals(), "seed": 1}))
    assert verified_done(spec) is None   # not the evals.json done.json vouches for


def test_case5_report_on_empty_evals(tmp_path, capsys):
    (tmp_path / "experiment.json").write_text(json.dumps({**MANIFEST, "runs": ["baseline"]}))
    write_baseline(tmp_path / "baseline", "{}")
    before = listing(tmp_path)
    line = refusal(capsys, ["report", tmp_path])
    assert "evals.json" in line and "key 'run' is missing" in line and "again" in line
    assert listing(tmp_path) == before


def test_case5_metrics_csv_refused(tmp_path):
    from quadpilot.report_data import _read_metrics
    path = tmp_path / "metrics.csv"
    path.write_text("update,env_steps,wall_s,mean_return_100\n1,64,0.5,nan\n")
    assert np.isnan(_read_metrics(path)[0]["mean_return_100"])
    for text in ("update,env_steps\n1,64\n", "env_steps,wall_s,mean_return_100\nx,1,2\n",
                 "env_steps,wall_s,mean_return_100\n1,inf,2\n"):
        path.write_text(text)
        with pytest.raises(SchemaError, match="metrics.csv': row 1 key"):
            _read_metrics(path)


@pytest.mark.slow
def test_case6_rerun_redoes_runs_whose_done_json_does_not_verify(tmp_path, capsys):
    """End to end: garbage in one done.json, a done.json without its evals.json in the other;
    the same command again redoes exactly those two, and both then verify."""
    from quadpilot.cli import main as quadpilot_main
    out = tmp_path / "exp"
    assert quadpilot_main([*EXPERIMENT, "--out", str(out)]) == 0
    (out / BASELINE / DONE).write_bytes(b"\x00\xff not json")
    (out / "runs" / "rp_seed0" / "evals.json").unlink()
    capsys.readouterr()
    assert quadpilot_main([*EXPERIMENT, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.count("doing it again") == 2 and "0 finished already, 2 to do" in err
    session = json.loads((out / "experiment.json").read_text())["sessions"][-1]
    assert sorted(session["runs_to_do"]) == [BASELINE, "rp_seed0"]
    assert check_done(out / BASELINE, BASELINE) and check_done(out / "runs" / "rp_seed0",
                                                               "rp_seed0")
