"""`quadcosim study`: the plan's parts are valid sweeps that pair, and the quick study runs as a user runs it: its
report has every section and figure, and its numbers are those of the parts' own results.csv."""

from __future__ import annotations

import csv
import json
import math
import re

import numpy as np
import pytest
from scipy import stats

from orchestrator import project
from orchestrator.studies.cases import cases_of
from orchestrator.studies.spec import read_spec
from orchestrator.studies.study import CONTROLLERS, study_plan

from .conftest import run_cli

REALISTIC_PARTS = ("realistic", "mismatch", "sta", "pid", "wind", "wind_sta", "wind_pid", "lambda1", "pareto_realistic")


@pytest.mark.parametrize("quick", [False, True])
def test_every_part_is_a_sweep_file_and_the_realistic_ones_pair(tmp_path, quick):
    """SPEC §19: at least 20 seeds per condition (3 in the quick version), the same seed levels and run settings in
    every realistic part, so that a controller of one part pairs with one of another on each seed."""
    plan = study_plan(quick)
    assert plan.seeds == (3 if quick else 20)
    seeds, settings = set(), set()
    for part in plan.parts:
        folder = tmp_path / part.name
        folder.mkdir()
        (folder / "sweep.toml").write_text(part.toml(project.system_path(part.system), folder))
        spec = read_spec(folder / "sweep.toml")
        assert len(cases_of(spec)) == part.cases, part.name
        if part.name in REALISTIC_PARTS:
            axes = dict(part.axes)
            seeds.add(tuple((k, v.get("Sensors.seed")) for k, v in axes["seed"].items()))
            settings.add((spec.stop_time, spec.step, json.dumps(spec.fixed, sort_keys=True)))
    assert len(seeds) == 1 and len(next(iter(seeds))) == plan.seeds
    assert len(settings) == 1  # the nominal runs of one part are the baseline of the others'
    if not quick:
        assert plan.cases > 1500


@pytest.fixture(scope="module")
def quick_study(built, tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "quick"
    # about 2 min alone on 2 cores; a shared machine can take ten times that
    done = run_cli("study", "--quick", "--out", str(out), "--workers", "2", "--quiet", timeout=2700)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Traceback" not in done.stderr
    return out, done.stdout


def _csv(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
@pytest.mark.xdist_group("quick-study")
def test_the_report_has_every_section_figure_and_table(quick_study):
    out, stdout = quick_study
    report = (out / "report.md").read_text(encoding="utf-8")
    for heading in ("## Conclusion", "## 1. Our reproduction of the paper: the paper-literal setting",
                    "## 2. Our extension: the default setting", "## 3. Tracking against chattering: Pareto fronts",
                    "## 4. The linear loop with the motor block", "## 5. Under realistic conditions",
                    "## 6. lambda1 and the sliding margin", "## 7. Mismatches", "## 8. The width under realistic",
                    "## How this was computed"):
        assert heading in report, heading
    assert re.search(r"### What (holds|does not hold|depends on the conditions)", report)
    for name in ("pareto_ideal", "pareto_ideal_lambda1", "pareto_realistic", "realistic", "lambda1", "mismatch",
                 "margins", "bode", "nyquist", "limit_cycle"):
        png = out / f"{name}.png"
        assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 10_000, name
        assert f"]({name}.png)" in report, name
    margins = _csv(out / "margins.csv")
    for column in ("axis", "switching", "width", "period_s", "tau_m", "phase_margin_deg", "gain_margin_db",
                   "crossover_rad_s", "stable"):
        assert column in margins[0]
    for part in study_plan(True).parts:
        assert f"[`{part.name}/`]({part.name}/results.csv)" in report
    meta = json.loads((out / "study.json").read_text())
    assert meta["quick"] and meta["sessions"][0]["cpu_s"] > 0 and meta["sessions"][0]["wall_s"] > 0
    assert "What holds" in stdout or "holds:" in stdout


def _values(out, part, condition, controller, metric):
    rows = [r for r in _csv(out / part / "results.csv") if r["condition"] == condition and r["controller"] == controller]
    return {int(r["seed"]): float(r[metric]) for r in rows if r["status"] == "ok"}


@pytest.mark.slow
@pytest.mark.xdist_group("quick-study")
def test_the_means_and_intervals_are_the_results_own(quick_study):
    """realistic_summary.csv and the report's tables against a mean and a t interval computed here from results.csv."""
    out, _ = quick_study
    summary = {(r["condition"], r["controller"], r["metric"]): r for r in _csv(out / "realistic_summary.csv")}
    report = (out / "report.md").read_text(encoding="utf-8")
    for controller in ("sign", "sat", "sat k2=0"):
        v = np.array(list(_values(out, "realistic", "nominal", controller, "rmse_attitude_rad").values()))
        row = summary[("nominal", controller, "rmse_attitude_rad")]
        half = stats.t.ppf(0.975, len(v) - 1) * np.std(v, ddof=1) / math.sqrt(len(v))
        assert float(row["mean"]) == pytest.approx(np.mean(v), rel=1e-12)
        assert float(row["ci_high"]) - float(row["mean"]) == pytest.approx(half, rel=1e-9)
        line = next(r for r in report.splitlines() if r.startswith(f"| {controller} | {len(v)} |"))
        assert f"| {np.degrees(np.mean(v)):.3g} ± {np.degrees(half):.2g} |" in line
    for sta in ("STA", "PID matched"):
        assert ("nominal", sta, "rmse_attitude_rad") in summary
    assert {c for _, c, _ in summary} <= set(CONTROLLERS) | {k for k in _all_lambda1_labels(out)}


def _all_lambda1_labels(out):
    return {r["controller"] for r in _csv(out / "lambda1" / "results.csv")}


@pytest.mark.slow
@pytest.mark.xdist_group("quick-study")
def test_every_paired_verdict_follows_its_interval(quick_study):
    """paired.csv: each difference recomputed from the two parts' rows on the common seeds, and its verdict the side
    of 0 its 95 % interval lies on."""
    out, _ = quick_study
    rows = _csv(out / "paired.csv")
    assert rows
    part_of = {"STA": "sta", "PID matched": "pid"}
    checked = 0
    for r in rows:
        if r["claim"] == "against nominal" or r["condition"] != "nominal":
            continue
        a = _values(out, part_of.get(r["a"], "realistic"), r["condition"], r["a"], r["metric"])
        b = _values(out, part_of.get(r["b"], "realistic"), r["condition"], r["b"], r["metric"])
        d = np.array([a[s] - b[s] for s in a if s in b])
        half = stats.t.ppf(0.975, len(d) - 1) * np.std(d, ddof=1) / math.sqrt(len(d))
        assert float(r["mean_difference"]) == pytest.approx(np.mean(d), rel=1e-9, abs=1e-15)
        assert float(r["ci_low"]) == pytest.approx(np.mean(d) - half, rel=1e-9, abs=1e-15)
        low, high = np.mean(d) - half, np.mean(d) + half
        expected = (f"{r['a']} beats {r['b']}" if high < 0 else f"{r['b']} beats {r['a']}" if low > 0 else
                    f"{r['a']} and {r['b']} not distinguishable")
        assert r["verdict"] == expected
        checked += 1
    assert checked >= 20


@pytest.mark.slow
@pytest.mark.xdist_group("quick-study")
def test_the_conclusion_quotes_the_numbers_of_its_sections(quick_study):
    """The conclusion's paired differences are the ones of the sections below it, digit for digit."""
    out, _ = quick_study
    report = (out / "report.md").read_text(encoding="utf-8")
    head, body = report.split("## 1. Our reproduction", 1)
    quoted = re.findall(r"[a-zA-Z0-9 =.,]+ - [a-zA-Z0-9 =.,]+ = [+-][0-9.e+-]+ deg \(95 % CI [^)]+\)",
                        head.split("## Conclusion", 1)[1])
    assert quoted
    for q in quoted:
        assert q.strip() in body, q


@pytest.mark.slow
@pytest.mark.xdist_group("quick-study")
def test_resume_runs_nothing_again(quick_study):
    out, _ = quick_study
    before = (out / "realistic" / "results.csv").read_bytes()
    done = run_cli("study", "--quick", "--out", str(out), "--resume", "--serial", "--quiet", timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    parts = [line for line in done.stdout.splitlines() if "cases (" in line]
    assert len(parts) == len(study_plan(True).parts) and all("(0 ran, " in line for line in parts), parts
    assert (out / "realistic" / "results.csv").read_bytes() == before
    assert len(json.loads((out / "study.json").read_text())["sessions"]) == 2


def test_the_study_page_quotes_the_committed_study():
    """Every number of the summary of the study (docs/study.md) is one that docs/results/study/report.md states."""
    from .conftest import REPO

    page = (REPO / "docs" / "study.md").read_text(encoding="utf-8")
    report = (REPO / "docs" / "results" / "study" / "report.md").read_text(encoding="utf-8")
    section = page.split("# What the study found", 1)[1].split("![", 1)[0]
    numbers = re.findall(r"\d+\.\d+(?:e[+-]\d+)?", section)
    assert len(numbers) > 25
    missing = [n for n in numbers if n not in report]
    assert not missing, missing
    for name in ("realistic.png", "pareto_realistic.png", "lambda1.png", "pareto_ideal.png", "margins.png"):
        assert (REPO / "docs" / "results" / "study" / name).stat().st_size > 10_000


@pytest.mark.slow
@pytest.mark.xdist_group("quick-study")
def test_resume_refuses_the_other_version(quick_study):
    out, _ = quick_study
    done = run_cli("study", "--out", str(out), "--resume", "--quiet", timeout=300)
    assert done.returncode == 2 and "holds a quick study: --resume continues it only with --quick" in done.stderr
