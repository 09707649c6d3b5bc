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

REALISTIC_PARTS = ("realistic", "noise_paths", "mismatch", "sta", "pid", "wind", "wind_sta", "wind_pid", "lambda1",
                   "pareto_realistic", "sample_period", "large_error", "front_pid", "front_sta", "front_lqg", "front_indi")


@pytest.mark.parametrize("quick", [False, True])
def test_every_part_is_a_sweep_file_and_the_realistic_ones_pair(tmp_path, quick):
    """model §19: at least 20 seeds per condition (3 in the quick version), the same seed levels and run settings in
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
    assert "seed" not in dict(plan.part("lambda1_exact").axes)  # deterministic: one flight each
    for name in ("mismatch", "sta", "pid", "ideal_mismatch"):  # each mismatch against its own seed's nominal flight
        assert plan.part(name).baseline == ("condition", "nominal")
        assert read_spec(tmp_path / name / "sweep.toml").baseline == ("condition", "nominal")
    if not quick:
        assert plan.cases > 2500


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
    headings = ("## Summary", "## How to read the numbers", "## Conclusion", "## 1. Where the noise enters",
                "### The desired-angle filter, chosen against the noise's spectrum",
                "## 2. Our reproduction of the paper: the paper-literal setting", "## 3. Our extension: the default setting",
                "## 4. Tracking against chattering: Pareto fronts", "## 5. The linear loop with the motor block",
                "## 6. Under realistic conditions", "## 7. lambda1: the sliding margin against the linear gain",
                "## 8. One mismatch at a time", "## 9. The width under realistic",
                "## Iso-chattering fronts: every attitude controller at equal rotor ripple", "## 10. The control period",
                "## 11. A large error and a climb", "## How this was computed")
    for heading in headings:
        assert heading in report, heading
    assert [report.index(h) for h in headings] == sorted(report.index(h) for h in headings)
    assert re.search(r"### What (holds|holds in part|does not hold|depends on the conditions)", report)
    for name in ("pareto_ideal", "pareto_ideal_lambda1", "pareto_realistic", "realistic", "lambda1", "mismatch",
                 "noise_paths", "margins", "bode", "nyquist", "limit_cycle", "fronts"):
        png = out / f"{name}.png"
        assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 10_000, name
        assert f"]({name}.png)" in report, name
    margins = _csv(out / "margins.csv")
    for column in ("axis", "switching", "width", "period_s", "tau_m", "phase_margin_deg", "gain_margin_db",
                   "crossover_rad_s", "stable", "delay_margin_s", "delay_margin_samples", "phase_margin_one_sample_deg",
                   "phase_margin_esc_deg", "esc_latency_s"):
        assert column in margins[0]
    assert "np." not in (out / "margins.csv").read_text() and "np." not in (out / "paired.csv").read_text()
    for part in study_plan(True).parts:
        assert f"[`{part.name}/`]({part.name}/results.csv)" in report
    meta = json.loads((out / "study.json").read_text())
    assert meta["quick"] and meta["sessions"][0]["cpu_s"] > 0 and meta["sessions"][0]["wall_s"] > 0
    assert "holds" in stdout
    assert "The full study has" in report and "min on two workers" in report  # its cost, from the measured flights


@pytest.mark.slow
@pytest.mark.xdist_group("quick-study")
def test_the_summary_is_generated_from_study_json(quick_study):
    """The report opens with the summary, which is summary_markdown of study.json's data, and `quadcosim study
    --summary` prints exactly that."""
    from orchestrator.outputs.study_report import readme_block, summary_markdown

    out, _ = quick_study
    summary = json.loads((out / "study.json").read_text())["summary"]
    block = summary_markdown(summary)
    report = (out / "report.md").read_text(encoding="utf-8")
    assert readme_block(report) == block
    assert report.index("## Summary") < report.index(block.splitlines()[0]) < report.index("## Conclusion")
    done = run_cli("study", "--out", str(out), "--summary", timeout=120)
    assert done.returncode == 0 and done.stdout == block
    verdicts = {row["claim"]: row["verdict"] for row in summary["claims"]}
    assert any(k.startswith("Claim 1") for k in verdicts) and len(verdicts) >= 12
    missing = run_cli("study", "--out", str(out / "nowhere"), "--summary", timeout=120)
    assert missing.returncode == 2 and "no study.json" in missing.stderr


@pytest.mark.slow
@pytest.mark.xdist_group("quick-study")
def test_the_noise_free_command_and_the_noise_paths(quick_study):
    """With position and velocity noise off the attitude error against the noise-free command is the error against
    the commanded angle (the replay is exact); with them on the two differ. The noise paths' rows are all there, and
    the feed-forward model predicts each modelled case's roll-torque ripple within 30 %."""
    from orchestrator.studies.feedforward import FeedforwardLoop, noise_sources, predict
    from orchestrator.studies.findings import MODEL_CASES

    out, _ = quick_study
    rows = _csv(out / "noise_paths" / "results.csv")
    assert {r["sensors"] for r in rows} >= {"all sensors", "exact sensors", "all sensors, omega_f 100"}
    for r in rows:
        assert r["status"] == "ok"
        clean, commanded = float(r["rmse_attitude_clean_rad"]), float(r["rmse_attitude_rad"])
        if r["sensors"].startswith(("no position or velocity noise", "exact sensors")):
            assert clean == pytest.approx(commanded, rel=1e-9), r["sensors"]
        elif r["sensors"].startswith("all sensors"):
            assert clean < 0.9 * commanded  # the commanded angle holds the noise the outer loop passes on
    stop = study_plan(True).part("noise_paths").stop_time
    for sensors in {r["sensors"] for r in rows}:
        name, _, before = sensors.partition(", omega_f ")
        off = MODEL_CASES.get(name)
        if off is None:
            continue
        from fmus.core.realistic_loop import REALISTIC_OMEGA_F

        measured = np.mean([float(r["u2_rms_above_10hz"]) for r in rows if r["sensors"] == sensors])
        p = predict(FeedforwardLoop(omega_f=float(before) if before else REALISTIC_OMEGA_F),
                    noise_sources().without(*off), stop_time=stop)
        assert p.torque_ripple_Nm == pytest.approx(measured, rel=0.3), sensors


@pytest.mark.slow
@pytest.mark.xdist_group("quick-study")
def test_mismatches_are_measured_against_their_own_seeds_nominal_flight(quick_study):
    """The difference metrics: zero for a nominal case (its own baseline), positive for a mismatch, and the integral
    k2 removes less of the inertia error than half, near the surface's transfer function on the yaw (ideal world)."""
    out, _ = quick_study
    for part in ("mismatch", "ideal_mismatch"):
        rows = _csv(out / part / "results.csv")
        for r in rows:
            d = float(r["rms_attitude_difference_rad"])
            assert (d == 0.0) == (r["condition"] == "nominal"), (part, r["condition"], d)
    ideal = {(r["condition"], r["controller"]): float(r["rms_psi_difference_rad"])
             for r in _csv(out / "ideal_mismatch" / "results.csv")}
    from orchestrator.studies.linear import TABLE2, surface_transfer

    share = 1.0 - ideal[("inertia +20 %", "sat")] / ideal[("inertia +20 %", "sat k2=0")]
    assert 0.1 < share < 0.5
    assert share == pytest.approx(1.0 - surface_transfer(TABLE2, 2 * math.pi / 15), abs=0.15)  # 4 s: transients


@pytest.mark.slow
@pytest.mark.xdist_group("quick-study")
def test_the_climb_saturates_the_allocator(quick_study):
    """A result that tests saturation: the aggressive climb scales the torques in a share of the samples, the
    nominal flight never."""
    out, _ = quick_study
    climb = [float(r["saturation_share"]) for r in _csv(out / "large_error" / "results.csv")
             if r["condition"] == "aggressive climb"]
    assert climb and min(climb) > 0.01
    nominal = [float(r["saturation_share"]) for r in _csv(out / "realistic" / "results.csv") if r["condition"] == "nominal"]
    assert max(nominal) == 0.0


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
        v = np.array(list(_values(out, "realistic", "nominal", controller, "rmse_position_m").values()))
        row = summary[("nominal", controller, "rmse_position_m")]
        half = stats.t.ppf(0.975, len(v) - 1) * np.std(v, ddof=1) / math.sqrt(len(v))
        assert float(row["mean"]) == pytest.approx(np.mean(v), rel=1e-12)
        assert float(row["ci_high"]) - float(row["mean"]) == pytest.approx(half, rel=1e-9)
        line = next(r for r in report.splitlines() if r.startswith(f"| {controller} | {len(v)} |"))
        assert line.split(" | ")[2] == f"{1e3 * np.mean(v):.3g} ± {1e3 * half:.2g}"  # position leads
    for sta in ("STA", "PID matched"):
        assert ("nominal", sta, "rmse_attitude_clean_rad") in summary
    assert {c for _, c, _ in summary} <= set(CONTROLLERS)


@pytest.mark.slow
@pytest.mark.xdist_group("quick-study")
def test_every_paired_decision_follows_the_rule(quick_study):
    """paired.csv: each difference recomputed from the two parts' rows on the common seeds; Holm's p is at least the
    raw one and monotone in it; the decision is the claim when Holm's p is below 5 %, else undecided; the claim is
    the side of the 5 % margin the estimate is on."""
    out, _ = quick_study
    rows = _csv(out / "paired.csv")
    exact = [r for r in rows if r["n"] == "1"]  # one run per side (the ideal world, the noise-free lambda1 flights)
    assert all(r["p_holm"] == "" and r["decision"] == r["tested"] for r in exact)  # decided exactly, not tested
    realistic = [r for r in rows if r["world"] == "realistic" and r["n"] != "1"]
    assert realistic and any(r["world"] == "ideal" for r in rows)
    part_of = {"STA": "sta", "PID matched": "pid"}
    checked = 0
    for r in realistic:
        p_raw, p_holm = float(r["p_raw"]), float(r["p_holm"])
        assert p_holm >= p_raw - 1e-15
        assert r["decision"] == (r["tested"] if p_holm < 0.05 else "undecided")
        margin = float(r["margin"])
        d = float(r["mean_difference"])
        lower = "a better" if d < 0 else "b better"
        assert r["tested"] == ("equivalent" if abs(d) < margin else lower) or r["metric"].startswith("saturation")
        if r["claim"] == "against nominal" or r["condition"] != "nominal" or r["claim"].startswith(("sat k2=0", "the width")):
            continue
        a = _values(out, part_of.get(r["a"], "realistic"), r["condition"], r["a"], r["metric"])
        b = _values(out, part_of.get(r["b"], "realistic"), r["condition"], r["b"], r["metric"])
        diff = np.array([a[s] - b[s] for s in a if s in b])
        assert d == pytest.approx(np.mean(diff), rel=1e-9, abs=1e-15)
        assert margin == pytest.approx(0.05 * min(abs(np.mean(list(a.values()))), abs(np.mean(list(b.values())))),
                                       rel=1e-9)
        checked += 1
    assert checked >= 20
    order = sorted(realistic, key=lambda r: float(r["p_raw"]))
    holm = [float(r["p_holm"]) for r in order]
    assert holm == sorted(holm)


@pytest.mark.slow
@pytest.mark.xdist_group("quick-study")
def test_the_conclusion_quotes_the_numbers_of_its_sections(quick_study):
    """The conclusion's paired differences are the ones of the sections below it, digit for digit."""
    out, _ = quick_study
    report = (out / "report.md").read_text(encoding="utf-8")
    head, body = report.split("## 1. Where the noise enters", 1)
    quoted = re.findall(r"[a-zA-Z][a-zA-Z0-9 =.,-]* - [a-zA-Z][a-zA-Z0-9 =.,-]* [+-][0-9.e+-]+ %(?: \[[^]]+\])?: "
                        r"[a-z A-Z0-9=.,-]+?(?=[;)])", head.split("## Conclusion", 1)[1])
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


def test_the_readme_block_is_the_committed_studys_summary():
    """The README's summary of the study is the output of `quadcosim study --summary --out docs/results/study`, exactly (its
    numbers are the committed study's, regenerated with it)."""
    from orchestrator.outputs.study_report import readme_block, summary_markdown

    from .conftest import REPO

    block = readme_block((REPO / "README.md").read_text(encoding="utf-8"))
    assert block is not None, "the README has no generated study summary"
    summary = json.loads((REPO / "docs" / "results" / "study" / "study.json").read_text(encoding="utf-8"))["summary"]
    assert block == summary_markdown(summary)
    for name in ("realistic.png", "pareto_realistic.png", "lambda1.png", "noise_paths.png", "margins.png"):
        assert (REPO / "docs" / "results" / "study" / name).stat().st_size > 10_000


@pytest.mark.slow
@pytest.mark.xdist_group("quick-study")
def test_resume_refuses_the_other_version(quick_study):
    out, _ = quick_study
    done = run_cli("study", "--out", str(out), "--resume", "--quiet", timeout=300)
    assert done.returncode == 2 and "holds a quick study: --resume continues it only with --quick" in done.stderr


@pytest.mark.slow
@pytest.mark.xdist_group("quick-study")
def test_the_fronts_compare_at_equal_ripple_on_the_quick_studys_rows(quick_study):
    """The fronts from the quick study's results.csv, recomputed here: the ISMC's levels are pareto_realistic's rows
    (not flown twice), and every equal-ripple comparison's other side is, seed by seed, the log(ripple) interpolation
    between the two levels of its family that bracket the level's ripple, or out of range when none do."""
    from orchestrator.studies.findings import ATTITUDE, POSITION, ROTOR_RIPPLE, findings
    from orchestrator.studies.fronts import OUT_OF_RANGE
    from orchestrator.studies.study import FRONT_FAMILIES, load_study

    out, _ = quick_study
    f = findings(load_study(out))
    fr = f.iso
    assert fr is not None and set(fr.levels) == set(FRONT_FAMILIES)
    rows = {}
    for _, part in FRONT_FAMILIES.values():
        for r in _csv(out / part / "results.csv"):
            rows[(r["controller"], int(r["seed"]))] = r
    assert {lv.label for lv in fr.levels["ISMC"]} == {r["controller"] for r in _csv(out / "pareto_realistic" / "results.csv")}
    checked = 0
    for c in fr.comparisons:
        b_levels = fr.levels[c.b_family]
        for seed, a_value in c.a.values[c.metric].items():
            ripple = float(rows[(c.a.label, seed)][ROTOR_RIPPLE])
            assert a_value == float(rows[(c.a.label, seed)][c.metric])
            curve = [(float(rows[(lv.label, seed)][ROTOR_RIPPLE]), float(rows[(lv.label, seed)][c.metric]))
                     for lv in b_levels]
            expected = []
            for (r0, v0), (r1, v1) in zip(curve, curve[1:]):
                if min(r0, r1) <= ripple <= max(r0, r1):
                    t = (math.log(ripple) - math.log(r0)) / (math.log(r1) - math.log(r0))
                    expected.append(v0 + t * (v1 - v0))
            if expected:
                assert c.b_at_ripple[seed] == pytest.approx(min(expected), rel=1e-12)
                checked += 1
            else:
                assert seed not in c.b_at_ripple
        if c.comparison is None:
            assert c.outcome == OUT_OF_RANGE and c.reached < c.seeds
        else:
            seeds = sorted(c.b_at_ripple)
            d = [c.a.values[c.metric][s] - c.b_at_ripple[s] for s in seeds]
            assert c.comparison.mean_difference == pytest.approx(float(np.mean(d)), rel=1e-9, abs=1e-15)
            assert c.comparison.adjusted_p is not None and c.comparison.adjusted_p >= c.comparison.p
    assert checked > 0 and {c.metric for c in fr.comparisons} == {POSITION, ATTITUDE}
    report = (out / "report.md").read_text(encoding="utf-8")
    for lv in fr.levels["LQG"]:  # the table's means are the rows' own
        mean = 1e3 * float(np.mean(list(lv.values[POSITION].values())))
        assert re.search(rf"\| LQG \| c = {lv.parameter:g} \| [^|]+\| {mean:.3g} ±", report), lv.label
    summary = json.loads((out / "study.json").read_text())["summary"]
    assert set(summary["fronts"]) == {"position", "attitude"}
