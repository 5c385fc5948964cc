"""`quadpilot report DIR`: figures, tables that match the JSON they came from, statistics, bad
input."""

from __future__ import annotations

import hashlib
import json
import re

import numpy as np
import pytest

from experiment_helpers import copy_experiment, tiny_experiment
from quadpilot.cli import main
from quadpilot.report import failure
from quadpilot.stats import one_way_anova, tukey_hsd
from quadpilot.thesis_numbers import TABLE_5_1, TABLE_5_2

_REPORT: dict = {}


@pytest.fixture()
def reported(tmp_path_factory):
    if "root" not in _REPORT:
        root = copy_experiment(
            tiny_experiment(tmp_path_factory), tmp_path_factory.mktemp("rep") / "exp"
        )
        assert main(["report", str(root)]) == 0
        _REPORT["root"] = root
    return _REPORT["root"]


def evals(root, name):
    folder = root / "baseline" if name == "baseline" else root / "runs" / name
    return json.loads((folder / "evals.json").read_text())


def table_rows(md: str, first_header: str) -> list[list[str]]:
    """Cells of the markdown table whose first header cell is `first_header`."""
    lines = md.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_header} |"))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_figures_exist_and_are_linked(reported):
    md = (reported / "report.md").read_text()
    links = re.findall(r"\]\(figures/([^)]+\.png)\)", md)
    assert (
        len(links) >= 14
    )  # 5.1, fixed target (3), step, recovery, 3 moving, one per reward, 3 ANOVA
    for name in links:
        data = (reported / "figures" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    for fig in (
        "fig5_1_", "fig5_8_5_9_step", "fig5_10_", "fig5_12_square", "fig5_17_anova_x",
        "fig5_19_anova_z"
    ):
        assert any(name.startswith(fig) for name in links), fig


def row_starting(md: str, first_cell: str) -> list[str]:
    line = next(line for line in md.splitlines() if line.startswith(f"| {first_cell} |"))
    return [c.strip() for c in line.strip("|").split("|")]


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_table_5_1_matches_evals_json(reported):
    md = (reported / "report.md").read_text()
    assert row_starting(md, "axis, controller")[1:5] == [
        "rp ours", "rp thesis", "rpi ours", "rpi thesis"
    ]
    for k, axis in enumerate("xyz"):
        for i in range(2):
            row = row_starting(md, f"{axis}, controller {i + 1}")
            for col, reward in ((1, "rp"), (3, "rpi")):
                ours = evals(reported, f"{reward}_seed{i}")["flights"]["hover_0.2"]["ss_error_m"][k]
                assert float(row[col]) == pytest.approx(ours, abs=6e-6)
            assert float(row[2]) == pytest.approx(TABLE_5_1[axis]["rp"][i], abs=6e-6)
        base = row_starting(md, f"{axis}, baseline")
        assert float(base[1]) == pytest.approx(
            evals(reported, "baseline")["flights"]["hover_0.2"]["ss_error_m"][k], abs=6e-6
        )


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_anova_and_deployment_tables_match_json(reported):
    md = (reported / "report.md").read_text()
    rj = json.loads((reported / "report.json").read_text())
    for row in table_rows(md, "axis"):
        if row[1] == "ours":
            assert float(row[6]) == pytest.approx(rj["anova"][row[0]]["ours"]["p"], abs=6e-4)
            groups = rj["table_5_1"][row[0]]
            assert rj["anova"][row[0]]["ours"]["p"] == pytest.approx(one_way_anova(groups)["p"])
    for row in table_rows(md, "run"):
        if row[1] != "ONNX + C":
            continue
        sitl = evals(reported, row[0])["deploy"]["sitl"]
        for cell, key in ((row[2], "hover_0.2"), (row[3], "square_0.2")):
            if "steps" in sitl[key]:
                assert cell == f"{sitl[key]['bit_exact_steps']}/{sitl[key]['steps']}"


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_robustness_and_integral_sections(reported):
    md = (reported / "report.md").read_text()
    rows = {r[0]: r for r in table_rows(md, "controllers (count)")}
    base = evals(reported, "baseline")["robustness"]
    assert rows["classical baseline (1)"][1] == f"{base['nominal']['success_rate']:.2f}"
    assert rows["classical baseline (1)"][3] == f"{base['perturbed']['success_rate']:.2f}"
    assert "rp, domain-randomised training (1)" in rows
    integ_rb = evals(reported, "rp_seed0_integral")["robustness"]["perturbed"]["success_rate"]
    assert rows["rp + integral, constant-disturbance training (1)"][3] == f"{integ_rb:.2f}"
    integral = {r[0]: r for r in table_rows(md, "axis, integral test")}
    for k, axis in enumerate("xyz"):
        ours = evals(reported, "rp_seed0_integral")["flights"]["hover_0.2"]["ss_abs_error_m"][k]
        assert float(integral[axis][2]) == pytest.approx(ours, abs=6e-6)
        assert integral[axis][4] == "nan"  # one integral controller: no variance, no test


def test_failure_cell_is_one_short_table_safe_line():
    long_error = "make: *** [Makefile:17] Error 1 | " + "x" * 500 + "\nsecond line\nthird line"
    cell = failure(long_error)
    assert cell.startswith("n/a (make: *** [Makefile:17] Error 1 / x") and cell.endswith("...)")
    assert "|" not in cell and "\n" not in cell and len(cell) == len("n/a ()") + 80
    assert failure("no compiler") == "n/a (no compiler)" and failure("") == "n/a (unknown error)"


def test_stats_reproduce_thesis_table_5_2():
    for axis in "xy":  # the thesis's own table gives its p-values for x and y...
        assert one_way_anova(TABLE_5_1[axis])["p"] == pytest.approx(TABLE_5_2[axis]["p"], abs=5e-4)
        assert one_way_anova(TABLE_5_1[axis])["sum_sq"][1] == pytest.approx(
            TABLE_5_2[axis]["sum_sq"][1], abs=5e-5
        )
    # ...but not for z (0.857, not 0.12): the report says so
    assert one_way_anova(TABLE_5_1["z"])["p"] == pytest.approx(0.857, abs=1e-3)
    pairs = tukey_hsd(TABLE_5_1["x"])
    assert [(t["group1"], t["group2"]) for t in pairs] == [
        ("rp", "rpi"), ("rp", "rpid"), ("rpi", "rpid")
    ]
    assert pairs[1]["meandiff"] == pytest.approx(
        np.mean(TABLE_5_1["x"]["rpid"]) - np.mean(TABLE_5_1["x"]["rp"])
    )
    assert not any(t["reject"] for t in pairs)


def test_anova_agrees_with_statsmodels():
    import pandas as pd
    import statsmodels.api as sm
    from statsmodels.formula.api import ols
    g = TABLE_5_1["y"]
    df = pd.DataFrame({"e": np.concatenate(list(g.values())), "r": np.repeat(list(g), 5)})
    table = sm.stats.anova_lm(ols("e ~ C(r)", df).fit())
    ours = one_way_anova(g)
    assert ours["F"] == pytest.approx(table["F"].iloc[0]) and ours["p"] == pytest.approx(
        table["PR(>F)"].iloc[0]
    )


def test_missing_folder(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nope")]) == 2
    assert "does not exist" in capsys.readouterr().err


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_partial_run_refused_nothing_written(tmp_path_factory, tmp_path, capsys):
    root = copy_experiment(tiny_experiment(tmp_path_factory), tmp_path / "exp")
    (root / "runs" / "rpi_seed1" / "done.json").unlink()
    assert main(["report", str(root)]) == 2
    err = capsys.readouterr().err
    assert "rpi_seed1" in err and "unfinished" in err and err.count("\n") == 1
    assert not (root / "report.md").exists() and not (root / "figures").exists()


@pytest.mark.slow  # over 5 s on 2 cores: the default suite keeps its 5 minutes
def test_other_observation_layout_refused(tmp_path_factory, tmp_path, capsys):
    root = copy_experiment(tiny_experiment(tmp_path_factory), tmp_path / "exp")
    path = root / "runs" / "rp_seed0" / "evals.json"
    ev = json.loads(path.read_text())
    ev["observation"] = "integral"
    path.write_text(json.dumps(ev))
    done = json.loads((path.parent / "done.json").read_text())   # a consistent run folder
    done["evals_sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    (path.parent / "done.json").write_text(json.dumps(done))
    assert main(["report", str(root)]) == 2
    assert "observation layout" in capsys.readouterr().err
    assert not (root / "report.md").exists()
