"""`quadcosim compare`: the chattering measures on signals with known answers, and the study as a user runs it."""

from __future__ import annotations

import csv
import json
import math
import re

import numpy as np
import pytest

from orchestrator.studies.compare import FUNCTIONS, SMOOTH, onset_width
from orchestrator.studies.metrics import chattering, loop_metrics, power_share_above, rms_above
from orchestrator.engine.recorder import read_results

from .conftest import REPO, run_cli

DT = 1e-3  # s, the default control period
FS = 1.0 / DT


# ---- the measures of model §12 on known signals ----------------------------------------------------
def test_a_sine_has_a_tv_rate_of_4_A_f_and_all_its_power_at_its_frequency():
    A, f = 0.3, 5.0  # 200 samples per period: the samples hit the peaks
    t = np.arange(10_001) * DT  # 10 s, 50 periods
    u = A * np.sin(2 * np.pi * f * t)
    c = chattering(u, DT)
    assert c.tv_rate == pytest.approx(4 * A * f, rel=1e-9)
    assert power_share_above(u, DT, f - 0.5) - power_share_above(u, DT, f + 0.5) > 0.999
    assert c.power_above_10hz < 1e-3 and c.power_above_quarter_fs < 1e-4
    assert rms_above(u, DT, 1.0) == pytest.approx(A / math.sqrt(2), rel=1e-3)  # Parseval: all of it above 1 Hz
    assert c.sign_changes_per_s == pytest.approx(2 * f, rel=1e-3)  # du turns at every peak and trough


def test_a_square_wave_at_nyquist_changes_sign_every_step_with_all_power_above_a_quarter_of_fs():
    n = 1000
    u = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    duration = DT * (n - 1)
    c = chattering(u, DT)
    assert c.sign_changes_per_s * duration == pytest.approx(n - 2)  # every increment reverses the last
    assert c.tv_rate == pytest.approx(2 * FS)
    assert c.power_above_quarter_fs == pytest.approx(1.0, abs=1e-5)
    assert c.power_above_10hz == pytest.approx(1.0, abs=1e-5)
    assert c.rms_above_10hz == pytest.approx(1.0, abs=1e-5)


@pytest.mark.parametrize("offset, slope", [(0.5, 2.0), (6.377, 0.0), (0.0, 0.0), (-3.0, -1e-4)])
def test_a_ramp_has_no_power_after_detrending_and_no_sign_changes(offset, slope):
    t = np.arange(5_000) * DT
    c = chattering(offset + slope * t, DT)
    assert c.power_above_10hz == 0.0 and c.power_above_quarter_fs == 0.0 and c.rms_above_10hz == 0.0
    assert c.sign_changes_per_s == 0.0
    assert c.tv_rate == pytest.approx(abs(slope), rel=1e-9, abs=1e-12)


def test_the_onset_estimate_is_spec_13s():
    """w = lambda1 Tc / (2 - lambda2 Tc): about 5e-5 at 0.1 ms, 5e-4 at 1 ms and 5e-3 at 10 ms."""
    for period, expected in ((1e-4, 5e-5), (1e-3, 5e-4), (1e-2, 5e-3)):
        assert onset_width(period, 1.0, 5.0) == pytest.approx(expected, rel=0.03)
    assert onset_width(1e-2, 1.0, 5.0) == pytest.approx(0.01 / 1.95, rel=1e-12)


# ---- the comparison as a user runs it --------------------------------------------------------------
def _summary(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _tracking_m(results) -> float:
    e2 = sum((results[f"Plant.{a}"] - results[f"Reference.{a}_d"]) ** 2 for a in "xyz")
    return float(np.sqrt(np.mean(e2)))


@pytest.fixture(scope="module")
def comparison(built, tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    done = run_cli("compare", "--stop-time", "5", "--out", str(out))
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Traceback" not in done.stderr
    runs = {f: read_results(out / f / "results.csv") for f in FUNCTIONS}
    return out, done.stdout, runs


@pytest.mark.xdist_group("compare-fixture")
def test_compare_reports_every_run_and_writes_its_results(comparison):
    out, stdout, runs = comparison
    assert sum(line.startswith("[") and "/5] " in line for line in stdout.splitlines()) == 5
    for f, results in runs.items():
        assert len(results["time"]) == 5001 and np.allclose(np.diff(results["time"]), DT)
        assert json.loads((out / f / "metrics.json").read_text())["status"] == "ok"


@pytest.mark.xdist_group("compare-fixture")
def test_sign_chatters_1000_times_more_than_every_smooth_function(comparison):
    """At w = 0.01 and 1 ms: sign switches u2 by 2 Ix lambda1 at every sample; the approximations stay smooth."""
    _, _, runs = comparison
    tv = {f: chattering(r["Plant.u2_realised"], DT).tv_rate for f, r in runs.items()}
    assert tv["sign"] == pytest.approx(2 * 7.5e-3 * FS, rel=0.05)  # model §7: ±Ix lambda1 at up to fs/2
    for f in SMOOTH:
        assert tv["sign"] >= 1000 * tv[f], f


@pytest.mark.xdist_group("compare-fixture")
def test_all_five_functions_track_the_helix(comparison):
    """3-D position RMSE below 2 mm and roll error below 0.05 deg over the first 5 s, for every function."""
    _, _, runs = comparison
    for f, r in runs.items():
        assert _tracking_m(r) < 2e-3, f
        assert np.max(np.abs(np.degrees(r["Plant.phi"] - r["PositionController.phi_d"]))) < 0.05, f


@pytest.mark.xdist_group("compare-fixture")
def test_the_summary_and_the_report_are_computed_from_the_runs_own_results(comparison):
    out, stdout, runs = comparison
    rows = {r["function"]: r for r in _summary(out / "summary.csv")}
    report = (out / "report.md").read_text(encoding="utf-8")
    for f, results in runs.items():
        m = loop_metrics(results)
        row = rows[f]
        assert float(row["position_rmse_m"]) == pytest.approx(_tracking_m(results), rel=1e-12)
        assert float(row["u2_tv_rate"]) == pytest.approx(m.chattering["u2"].tv_rate, rel=1e-12)
        assert float(row["rmse_phi_rad"]) == pytest.approx(m.rmse_phi_rad, rel=1e-12)
        assert row["regime"] == ("chatters" if f == "sign" else "smooth")
        table_row = next(line for line in report.splitlines() if line.startswith(f"| {f} |"))
        assert f"| {1e3 * _tracking_m(results):.4g} |" in table_row
        assert f"| {m.chattering['u2'].tv_rate:.4g} |" in table_row
    smooth_rmse = [_tracking_m(runs[f]) for f in SMOOTH]
    smooth_tv = [float(rows[f]["u2_tv_rate"]) for f in SMOOTH]
    attitude = {f: float(rows[f]["rmse_attitude_rad"]) for f in FUNCTIONS}

    def verdict(a: float, b: list[float]) -> str:
        return ("does not hold" if a > 1.05 * max(b) else "holds" if 1.05 * a < min(b) else "not distinguishable")

    # the verdicts on the paper's claims follow these numbers, on the attitude and on the position
    on_attitude = verdict(attitude["sign"], [attitude[f] for f in SMOOTH])
    on_position = verdict(_tracking_m(runs["sign"]), smooth_rmse)
    claim = next(line for line in report.splitlines() if "presented better trajectory tracking" in line)
    assert f"on the attitude **{on_attitude}" in claim and f"on the position **{on_position}" in claim
    assert f"sign {math.degrees(attitude['sign']):.4g} deg" in claim
    assert '"the sign function showed the worst case in terms of chattering": **holds**' in report
    if max(smooth_tv) < 1.05 * min(smooth_tv):  # w = 0.01 at 1 ms: the approximations are alike
        assert "significant chattering reduction" in report and "**not distinguishable (within 5 %)**" in report
    assert "## Conclusion" in report and "The claims of the paper's Sect. 6" in stdout


@pytest.mark.xdist_group("compare-fixture")
def test_every_figure_exists_and_is_drawn_after_the_runs(comparison):
    out, _, _ = comparison
    newest_csv = max((out / f / "results.csv").stat().st_mtime for f in FUNCTIONS)
    report = (out / "report.md").read_text(encoding="utf-8")
    paper_figures = ["tracking_3d.png", "attitude.png", "attitude_errors.png", "sliding_surfaces.png",
                     *(f"controls_{f}.png" for f in FUNCTIONS)]  # the analogues of the paper's Figs 5-14
    for name in ("tracking.png", "controls.png", "summary.png", *paper_figures):
        png = out / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000, name
        assert png.stat().st_mtime >= newest_csv, name
        assert f"]({name})" in report
    assert not (out / "sensitivity.png").exists()  # no grid asked for


def test_the_grid_sets_the_control_period_everywhere_and_records_diverging_runs(built, tmp_path):
    """Tc = 0.2 s diverges (lambda2 Tc = 1); at 1 ms, w = 1e-4 lies below the onset 5e-4 and chatters."""
    out = tmp_path / "grid"
    done = run_cli("compare", "--stop-time", "4", "--functions", "sign", "sat", "--widths", "1e-4", "1e-2",
                   "--steps", "1e-3", "0.2", "--out", str(out))
    assert done.returncode == 0, done.stderr[-3000:]
    rows = {(r["function"], r["width"], float(r["period_s"])): r for r in _summary(out / "summary.csv")}
    assert len(rows) == 6  # sign x 2 periods + sat x 2 widths x 2 periods; sat 0.01 at 1 ms is the comparison's run
    assert rows[("sat", "0.0001", 1e-3)]["regime"] == "chatters"
    assert rows[("sat", "0.01", 1e-3)]["regime"] == "smooth"
    for width in ("0.0001", "0.01"):
        row = rows[("sat", width, 0.2)]
        # a step of 0.2 s with the controllers still at Tc = 1 ms would be refused ("failed"), not fly and diverge
        assert row["status"] == "diverged" and 0.0 < float(row["failed_at_s"]) < 4.0, row
        assert "left its limits" in row["message"]
        partial = read_results(out / "grid" / f"sat_w{width}_Tc0.2" / "results.csv")
        assert np.allclose(np.diff(partial["time"]), 0.2)  # the rows computed before it left are kept
    assert not (out / "grid" / "sat_w0.01_Tc0.001").exists()
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "## Sensitivity to the width and the control period" in report and "diverged at t = " in report
    assert "**sat, Tc = 1 ms** (onset estimate 0.000501 rad/s): chatters up to w = 0.0001, smooth from w = 0.01: consistent" in report
    png = out / "sensitivity.png"
    assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size > 10_000


def test_the_paper_literal_preset_drops_the_feed_forward_and_widens_tanh(built, tmp_path):
    out = tmp_path / "paper"
    done = run_cli("compare", "--preset", "paper-literal", "--functions", "sat", "tanh", "--stop-time", "5",
                   "--workers", "1", "--out", str(out))
    assert done.returncode == 0, done.stderr[-3000:]
    rows = {r["function"]: r for r in _summary(out / "summary.csv")}
    assert rows["sat"]["width"] == "0.01" and rows["tanh"]["width"] == "1.0"
    r = read_results(out / "sat" / "results.csv")
    # c_ff = 0: the virtual control is the bare PD of eq. (29), v = -kP e - kD e' (kP = 2, kD = 1)
    v_pd = -2.0 * (r["Plant.x"] - r["Reference.x_d"]) - 1.0 * (r["Plant.vx"] - r["Reference.vx_d"])
    assert np.max(np.abs(r["PositionController.v_x"] - v_pd)) < 1e-12
    assert np.max(np.abs(r["Reference.ax_d"])) > 0.1  # ... although the reference accelerates
    assert float(rows["sat"]["position_rmse_m"]) > 0.02  # the PD lags by centimetres without the feed-forward
    assert "Paper-literal PD lag" in (out / "report.md").read_text(encoding="utf-8")


@pytest.mark.parametrize("args, says", [
    (["--functions", "sine"], "--functions: 'sine' is not an item of SwitchingFunction"),
    (["--set", "AttitudeController.width=0.1"], "use --width/--widths"),
    (["--widths", "0"], "--widths: 0 is not a positive number"),
    (["--set", "Plant.Ixx=1"], "has no variable 'Ixx' (did you mean"),
])
def test_bad_input_is_one_clear_message(built, tmp_path, args, says):
    done = run_cli("compare", "--stop-time", "1", "--out", str(tmp_path / "bad"), *args)
    assert done.returncode == 2, done.stdout + done.stderr
    assert says in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "bad").exists()  # nothing ran


def test_the_compare_page_shows_the_committed_report():
    """docs/compare.md leads with the paper-literal reproduction, then the gain-matched one and the default setting:
    each table is the one its `quadcosim compare` report wrote, and every number of the prose is one a report
    states."""
    page = (REPO / "docs" / "compare.md").read_text(encoding="utf-8")
    section = page.split("# Comparing the switching functions", 1)[1].split("\n## ", 1)[0]
    reports = [(REPO / "docs" / "results" / "compare" / d / "report.md").read_text(encoding="utf-8")
               for d in ("paper-literal", "paper-literal-matched", ".")]
    tables = re.findall(r"((?:^\|.*\|\n)+)", section, flags=re.M)
    tables = [t for t in tables if t.startswith("| function |")]
    assert len(tables) == 3
    for table, report in zip(tables, reports):
        rows = [line for line in table.splitlines() if line.split("|")[1].strip() in FUNCTIONS]
        assert len(rows) == 5 and all(row in report for row in rows)
    assert section.index("paper-literal setting") < section.index("gain-matched") < section.index("default setting")
    prose = re.sub(r"^\|.*$", "", section, flags=re.M)
    prose = re.sub(r"```.*?```", "", prose, flags=re.S)
    study = (REPO / "docs" / "results" / "study" / "report.md").read_text(encoding="utf-8")
    prose = re.sub(r"^!\[.*$", "", prose, flags=re.M)  # the figures' captions
    numbers = re.findall(r"\d+\.\d+(?:e[+-]\d+)?", prose)
    assert len(numbers) > 10
    assert [n for n in numbers if not any(n in r for r in (*reports, study))] == []
    for name in ("tracking.png", "controls.png", "summary.png", "sensitivity.png", "pareto.png"):
        assert (REPO / "docs" / "results" / "compare" / name).stat().st_size > 10_000
