"""`quadcosim analyze` (orchestrator/studies/analysis.py): the loop read from a system, and the co-simulation WITH
the motor block as the judge of the predictions (model §18): predicted unstable <=> the flight oscillates, and the
sign limit cycle against the describing function and the exact periodic solutions."""

from __future__ import annotations

import csv
import math

import pytest

from orchestrator.errors import InputError
from orchestrator.studies import analysis as an
from orchestrator.studies import linear as la
from orchestrator.engine.system import load_system

from .conftest import REPO, run_cli

SSP = REPO / "ssp"


def _setting(name: str, parameters=None, algorithm: str = "ordered") -> an.LoopSetting:
    with load_system(SSP / f"{name}.ssd") as system:
        return an.loop_setting(system, parameters, algorithm)


# ---- the loop a system has ------------------------------------------------------------------------------------
def test_the_loop_is_read_from_the_system_and_its_parameters(built):
    fig3 = _setting("SystemStructure")
    assert (fig3.switching, fig3.width, fig3.period_s, fig3.tau_m, fig3.motors, fig3.delay_samples) == \
        ("sat", 0.01, 1e-3, 0.0, None, 0)
    assert fig3.gains["roll"] == la.TABLE2 and fig3.plant.Ix == fig3.nominal.Ix == 7.5e-3
    motors = _setting("RealisticMotors", {"AttitudeController.lambda1_phi": "2", "Motors.tau_m": 0.05})
    assert motors.motors == "Motors" and motors.tau_m == 0.05 and motors.gains["roll"].lambda1 == 2.0
    assert motors.gains["pitch"].lambda1 == 1.0
    assert _setting("SystemStructure", algorithm="jacobi").delay_samples == 1  # jacobi: one sample on the loop
    delayed = _setting("Realistic", {"Sensors.delay_gyro": 2e-3, "Sensors.delay_attitude": 2e-3})
    assert delayed.delay_samples == 2 and not delayed.notes
    assert "estimator" in " ".join(_setting("RealisticEstimator").notes)


def test_an_allocator_mismatch_scales_the_loop_gain_like_an_inertia_error(built):
    """b-hat 5 % high and l-hat 2 % long: the plant makes (b l)/(b-hat l-hat) = 1/1.071 of the commanded torque."""
    s = _setting("RealisticMismatch")
    assert s.plant.Ix == pytest.approx(7.5e-3 * 1.05 * 1.02, rel=1e-12)
    assert s.plant.Iz == pytest.approx(1.3e-2 * 0.9, rel=1e-12)  # d-hat 10 % low: yaw gets more torque
    loop = la.axis_loop("roll", "sat", 0.01, 1e-3, 0.02, parameters=s.nominal, plant=s.plant)
    assert loop.gain_ratio == pytest.approx(1.0 / (1.05 * 1.02), rel=1e-12)


def test_only_the_ismc_has_the_law_that_is_analysed(built):
    with pytest.raises(InputError, match="no ISMC attitude controller"):
        _setting("RealisticSta")
    with pytest.raises(InputError, match="has no variable 'lambda9_phi'"):
        _setting("SystemStructure", {"AttitudeController.lambda9_phi": 1})


def test_the_analysis_rows_are_the_linear_tables_rows(built):
    s = _setting("RealisticMotors")
    rows = an.margins_rows(s, [1e-3, 1e-2], [0.0, 0.02], ["sat", "sign"], axes=("roll",))
    direct = la.margins_table([1e-3, 1e-2], [1e-3], [0.0, 0.02], ["sat", "sign"], axes=("roll",))
    assert len(rows) == len(direct) == 6
    for a, b in zip(rows, direct):
        for key in ("width", "tau_m", "phase_margin_deg", "gain_margin_db", "critical_width", "limit_cycle_frequency_hz"):
            assert a[key] == b[key] or (math.isnan(a[key]) and math.isnan(b[key])), key


# ---- the co-simulation with the motor block as the judge ---------------------------------------------------------
#: (tau_m, width): one unstable and one stable point per motor time constant, a factor >= 1.5 from the boundary
GRID = [(0.01, 3e-4), (0.01, 1e-3), (0.02, 3.5e-4), (0.02, 8e-4), (0.05, 4e-4), (0.05, 1.2e-3)]


@pytest.fixture(scope="module")
def motor_flights(built):
    s = _setting("RealisticMotors")
    points = [("sat", w, tau) for tau, w in GRID] + [("sign", None, tau) for tau in (0.01, 0.05)]
    return s, an.fly(s, points, executor="serial", stop_time=3.0)


def test_predicted_unstable_iff_the_flight_with_the_motor_block_oscillates(motor_flights):
    """The continuous-motor model (`motor_held=False`) predicts the co-simulated MotorDynamics at every point; the
    held model (a sample of delay more) would call w = 8e-4 at tau_m = 20 ms unstable, and the flight settles."""
    s, flights = motor_flights
    for flight in flights[:len(GRID)]:
        loop = la.axis_loop("roll", "sat", flight.width, s.period_s, flight.tau_m)
        stable = la.is_stable(loop)
        assert an.agrees(stable, flight.regime), (flight.tau_m, flight.width, stable, flight.metrics)
        assert stable == (flight.width > la.critical_width(loop))
    held = la.axis_loop("roll", "sat", 8e-4, 1e-3, 0.02, motor_held=True)
    settled = next(f for f in flights if f.tau_m == 0.02 and f.width == 8e-4)
    assert not la.is_stable(held) and settled.regime == "settles"


def test_the_sign_limit_cycle_with_the_motor_block(motor_flights):
    """The describing function predicts the frequency to 20 % and lies within the exact family of periodic
    solutions; the measured cycle is one of that family. The describing function underestimates the amplitude
    (sqrt 2 x RMS of s_phi): by 15-35 % (the harmonics of the relay's square wave carry the rest)."""
    s, flights = motor_flights
    for flight in flights[len(GRID):]:
        loop = la.axis_loop("roll", "sign", 1.0, s.period_s, flight.tau_m)
        df = la.describing_function_limit_cycle(loop)
        family = [c.frequency_hz for c in la.sampled_relay_limit_cycles(loop)]
        f_run = flight.metrics["s_phi_ripple_frequency_hz"]
        assert f_run == pytest.approx(df.frequency_hz, rel=0.2)
        assert min(family) <= f_run <= max(family) and min(family) <= df.frequency_hz <= max(family)
        assert df.amplitude_rad_s < flight.metrics["s_phi_ripple_amplitude_rad_s"] < 1.45 * df.amplitude_rad_s


def test_a_motor_time_constant_needs_a_motor_block(built):
    s = _setting("SystemStructure")
    with pytest.raises(InputError, match="has no motor block"):
        an.flight_assignments(s, "sat", 0.01, 0.02)
    assert an.measured_regime({"status": "diverged"}, "sat", 0.01) == "diverged"
    assert an.agrees(True, "failed") is None and an.agrees(False, "oscillates") and an.agrees(True, "settles")


# ---- the command ---------------------------------------------------------------------------------------------------
def test_analyze_writes_margins_figures_and_the_measured_cycle(built, tmp_path):
    out = tmp_path / "analyze"
    done = run_cli("analyze", "RealisticMotors", "--widths", "5e-4", "1e-2", "--motor-time-constants", "0", "0.02",
                   "--stop-time", "2", "--out", str(out))
    assert done.returncode == 0, done.stderr[-3000:]
    with open(out / "margins.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    for column in ("axis", "switching", "width", "period_s", "tau_m", "phase_margin_deg", "gain_margin_db",
                   "crossover_rad_s", "stable", "measured_cycle_frequency_hz"):
        assert column in rows[0]
    assert len(rows) == 3 * 2 * (4 * 2 + 1)  # axes x tau_m x (smooth functions x widths + sign)
    sat = {(r["tau_m"], r["width"]): r for r in rows if r["axis"] == "roll" and r["switching"] == "sat"}
    assert sat[("0.02", "0.01")]["stable"] == "True" and float(sat[("0.02", "0.01")]["phase_margin_deg"]) == \
        pytest.approx(31.0, abs=0.1)  # model §18: the continuous motor, w = 0.01
    assert sat[("0.02", "0.0005")]["stable"] == "False"
    sign = [r for r in rows if r["axis"] == "roll" and r["switching"] == "sign"]
    assert all(float(r["measured_cycle_frequency_hz"]) > 0 for r in sign)
    report = (out / "report.md").read_text()
    assert "tau_m = 20 ms, w = 0.01 rad/s (lambda = 105 1/s): stable, phase margin 31 deg" in report
    for name in ("bode.png", "nyquist.png", "margins.png", "limit_cycle.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG" and f"]({name})" in report
    assert "flew sign at tau_m = 20 ms: ok" in done.stdout


def test_analyze_inject_measures_the_loop_gain_at_crossover(built, tmp_path):
    """--inject: the roll crossover and phase margin measured by sinusoid injection (injection.csv) agree with
    margins.csv's to the tolerances of tests/test_injection.py; the unstable w = 5e-4 rows are left out."""
    out = tmp_path / "inject"
    done = run_cli("analyze", "RealisticMotors", "--functions", "sat", "--widths", "5e-4", "1e-2",
                   "--motor-time-constants", "0", "0.02", "--inject", "--no-flights", "--no-plots", "--out", str(out))
    assert done.returncode == 0, done.stderr[-3000:]
    with open(out / "injection.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(an.INJECTION_COLUMNS)
    assert [(r["width"], r["tau_m"]) for r in rows] == [("0.01", "0.0"), ("0.01", "0.02")]
    for r in rows:
        assert r["inside_layer"] == "True"
        assert float(r["measured_crossover_rad_s"]) == pytest.approx(float(r["crossover_rad_s"]), rel=1e-3)
        assert float(r["measured_phase_margin_deg"]) == pytest.approx(float(r["phase_margin_deg"]), abs=0.05)
        assert abs(float(r["measured_gain_db"])) < 0.01  # |L| = 1 at the predicted crossover
        assert float(r["measured_phase_deg"]) == pytest.approx(float(r["predicted_phase_deg"]), abs=0.05)
    assert float(rows[1]["measured_phase_margin_deg"]) == pytest.approx(31.0, abs=0.1)
    assert "## The loop gain measured by injection" in (out / "report.md").read_text()
    assert "measured by injection (roll, sat)" in done.stdout and "injection.csv (2 rows)" in done.stdout


def test_analyze_refuses_bad_input_with_one_message(built, tmp_path):
    done = run_cli("analyze", "RealisticSta", "--out", str(tmp_path / "a"))
    assert done.returncode == 2 and "no ISMC attitude controller" in done.stderr
    done = run_cli("analyze", "--widths", "0", "--no-flights", "--out", str(tmp_path / "b"))
    assert done.returncode == 2 and "--widths: 0 is not a positive number" in done.stderr
    done = run_cli("analyze", "--motor-time-constants", "0.02", "--out", str(tmp_path / "c"), "--stop-time", "1")
    assert done.returncode == 0, done.stderr  # analysed; the sign cycle is flown at tau_m = 0 only
    assert "no motor block" in done.stderr
