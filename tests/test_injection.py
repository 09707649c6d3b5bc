"""model §18's cross-check of the linear analysis: the loop gain at the actuator measured by injecting a small
sinusoid into the FMI-free loop (orchestrator/studies/injection.py) against linear.open_loop.

Tolerances. Inside the boundary layer the sat loop is linear, so what separates the measurement from the
prediction is only what the linear model leaves out: the plant's trigonometry and the rotor speeds squared
(second order in the tiny amplitudes: |phi| < 1e-4 rad), the RMS-held motor against the continuous lag behind
a ZOH (O((w Tc)^2): 0.003 deg at 130 rad/s), RK4 and the decaying transient in the window. Measured, these are
below 1e-4 in |L| and 0.005 deg. The tolerances, 0.1 % and 0.05 deg, are 10 times that and still far below
every effect the model does include: one sample of delay is w Tc = 3.8 deg at 66 rad/s, a 1 % inertia error
is 0.09 dB (1 %), 1 ms more motor lag is 1.4 deg at 66 rad/s.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import pytest

from fmus.core.parameters import QuadrotorParameters
from orchestrator.studies import injection as inj
from orchestrator.studies import linear as la

GAIN_TOL = 1e-3  # relative, in |L|
PHASE_TOL_DEG = 0.05


def _crossover(loop: la.AxisLoop) -> float:
    return la.loop_margins(loop).crossover_rad_s


@pytest.mark.parametrize("tau_m", [0.0, 0.02])
@pytest.mark.parametrize("factor", [0.5, 1.0, 2.0])
def test_measured_loop_gain_matches_the_prediction_around_crossover(tau_m, factor):
    loop = la.axis_loop("roll", "sat", 0.01, 1e-3, tau_m)
    m = inj.measure_loop_gain(loop, factor * _crossover(loop))
    assert m.inside_layer and m.s_peak_rad_s > 0.1 * loop.width  # linear, and not lost in round-off
    assert m.gain_ratio == pytest.approx(1.0, abs=GAIN_TOL)
    assert abs(m.phase_error_deg) < PHASE_TOL_DEG
    assert m.predicted == la.frequency_response(la.open_loop(loop), [m.omega_rad_s])[0]
    assert m.window_s >= inj.MIN_WINDOW_S and m.settle_s >= inj.SETTLE_S and m.settling_error < 1e-3


@pytest.mark.parametrize("loop", [
    la.axis_loop("roll", "sat", 0.01, 1e-3, 0.02, motor_held=True),  # the motor's output sampled and held
    la.axis_loop("roll", "sat", 0.01, 1e-3, 0.02, delay_samples=1),  # the jacobi master
    la.axis_loop("roll", "sat", 0.01, 1e-3, 0.02, plant=QuadrotorParameters(Ix=9e-3)),  # inertia mismatch
    la.axis_loop("roll", "sat", 0.001, 1e-3, 0.0),  # a narrow layer: crossover at 1 kHz of 3.1 kHz Nyquist
    la.axis_loop("roll", "sat", 0.01, 5e-4, 0.01),
    la.axis_loop("pitch", "sat", 0.01, 1e-3, 0.02),
    la.axis_loop("yaw", "sat", 0.01, 1e-3, 0.02),
], ids=["held-motor", "delay", "mismatch", "narrow", "half-ms", "pitch", "yaw"])
def test_every_modelled_case_is_measured_as_predicted(loop):
    m = inj.measure_loop_gain(loop, _crossover(loop))
    assert m.inside_layer
    assert m.gain_ratio == pytest.approx(1.0, abs=GAIN_TOL)
    assert abs(m.phase_error_deg) < PHASE_TOL_DEG


@pytest.mark.parametrize("switching,gain_tol", [("tanh", 3e-3), ("erf", 5e-3), ("quasi", 1e-2)])
def test_the_other_smooth_functions_within_their_curvature(switching, gain_tol):
    """tanh and erf are linear only to (|s|/w)^2 / 4 in gain, quasi to 0.85 |s|/w (LAYER_SHARE keeps |s|/w
    below 0.12 and 0.006 here): the tolerance in |L| is that bound; the phase is unaffected."""
    loop = la.axis_loop("roll", switching, 0.01, 1e-3, 0.02)
    m = inj.measure_loop_gain(loop, _crossover(loop))
    share = m.s_peak_rad_s / loop.width
    bound = 0.85 * share if switching == "quasi" else share ** 2 / 4.0
    assert bound < gain_tol
    assert abs(m.gain_ratio - 1.0) < gain_tol
    assert abs(m.phase_error_deg) < PHASE_TOL_DEG


@pytest.mark.parametrize("tau_m", [0.0, 0.02])
def test_measured_crossover_and_phase_margin(tau_m):
    loop = la.axis_loop("roll", "sat", 0.01, 1e-3, tau_m)
    predicted = la.loop_margins(loop)
    c = inj.measured_crossover(loop)
    assert abs(c.measurement.measured_gain_db) < 1e-3
    assert c.crossover_rad_s == pytest.approx(predicted.crossover_rad_s, rel=GAIN_TOL)
    assert c.phase_margin_deg == pytest.approx(predicted.phase_margin_deg, abs=PHASE_TOL_DEG)


def test_the_measurement_sees_what_a_wrong_model_leaves_out():
    """Judged against the model without the jacobi master's sample of delay, the measured phase lags by w Tc,
    and against the nominal inertia the measured gain is I_nominal / I_true: the check has the resolution."""
    delayed = la.axis_loop("roll", "sat", 0.01, 1e-3, 0.02, delay_samples=1)
    w = _crossover(delayed)
    m = inj.measure_loop_gain(delayed, w)
    undelayed = la.frequency_response(la.open_loop(replace(delayed, delay_samples=0)), [w])[0]
    lag = math.degrees(math.atan2((m.measured / undelayed).imag, (m.measured / undelayed).real))
    assert lag == pytest.approx(-math.degrees(w * 1e-3), abs=PHASE_TOL_DEG)

    heavy = la.axis_loop("roll", "sat", 0.01, 1e-3, 0.0, plant=QuadrotorParameters(Ix=9e-3))
    m = inj.measure_loop_gain(heavy, 110.0)
    nominal = la.frequency_response(la.open_loop(replace(heavy, inertia_true=heavy.inertia_nominal)), [110.0])[0]
    assert abs(m.measured / nominal) == pytest.approx(7.5 / 9.0, rel=GAIN_TOL)


def test_an_injection_that_leaves_the_layer_is_flagged(caplog):
    """Ten times the default amplitude takes |s| out of the layer: sat saturates, the apparent gain drops
    (the describing function of sat), and the measurement says so."""
    loop = la.axis_loop("roll", "sat", 0.01, 1e-3, 0.0)
    with caplog.at_level(logging.WARNING, logger="orchestrator.studies.injection"):
        m = inj.measure_loop_gain(loop, 110.0, 10.0 * inj.default_amplitude(loop, 110.0), settle_s=1.0)
    assert not m.inside_layer and m.gain_ratio < 0.9
    assert "outside the layer" in caplog.text


def test_bad_cases_are_refused():
    with pytest.raises(ValueError, match="no linear loop gain"):
        inj.measure_loop_gain(la.axis_loop("roll", "sign", 1.0), 100.0)
    with pytest.raises(ValueError, match="period_s must be > 0"):
        inj.measure_loop_gain(la.axis_loop("roll", "sat", 0.01, 0.0), 100.0)
    with pytest.raises(ValueError, match="frequency must be in"):
        inj.measure_loop_gain(la.axis_loop("roll", "sat", 0.01, 1e-3), 4000.0)
