"""The linear analysis of model §18 (orchestrator/studies/linear.py): analytic cases, an independent
discretisation and frequency sweep, and the co-simulation of the Fig. 3 loop as the judge of its predictions."""

from __future__ import annotations

import dataclasses
import math

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure
from scipy import optimize, signal

from fmus.core.parameters import AxisIsmcGains, QuadrotorParameters
from orchestrator.studies.metrics import sign_changes_per_second
from orchestrator.outputs import analysis_report
from orchestrator.studies import linear as la
from orchestrator.studies.statistics import dominant_frequency

from .conftest import REPO
from .helpers import simulate

GAINS = AxisIsmcGains()  # k1 = 5, k2 = 2, lambda1 = 1, lambda2 = 5
SLOW_ROOTS = np.sort(np.roots([1.0, GAINS.k1, GAINS.k2]).real)  # -4.56, -0.438
PURE_INTEGRATOR = AxisIsmcGains(k1=0.0, k2=0.0, lambda1=1.0, lambda2=5.0)  # L = lambda / s


# ---- gains ---------------------------------------------------------------------------------------------------
def test_effective_lambda_and_matched_pid_gains():
    assert la.effective_lambda(GAINS, "sat", 0.01) == pytest.approx(105.0)
    assert la.effective_lambda(GAINS, "quasi", 0.01) == pytest.approx(105.0)
    assert la.effective_lambda(GAINS, "tanh", 0.01) == pytest.approx(105.0)
    assert la.effective_lambda(GAINS, "erf", 0.01) == pytest.approx(5.0 + 100.0 * 2.0 / math.sqrt(math.pi))
    # the paper-literal tanh(s) and erf(s): w = 1, lambda = 6 and 6.128 (the issue's "width confound")
    assert la.width_for("tanh", 0.01, paper_literal=True) == 1.0
    assert la.width_for("sat", 0.01, paper_literal=True) == 0.01
    assert la.effective_lambda(GAINS, "tanh", la.width_for("tanh", 0.01, True)) == pytest.approx(6.0)
    assert la.effective_lambda(GAINS, "erf", la.width_for("erf", 0.01, True)) == pytest.approx(6.1284, abs=1e-4)
    assert la.matched_pid(GAINS, 105.0) == la.MatchedPid(kD=110.0, kP=527.0, kI=210.0)
    with pytest.raises(ValueError, match="no linear part"):
        la.effective_lambda(GAINS, "sign", 0.01)
    with pytest.raises(ValueError, match="width must be > 0"):
        la.effective_lambda(GAINS, "sat", 0.0)
    with pytest.raises(ValueError, match="unknown switching"):
        la.axis_loop("roll", "relay")


def test_paper_literal_table_uses_width_one_for_tanh_and_erf():
    rows = la.margins_table([0.01, 0.001], [1e-3], [0.0], ("sat", "tanh", "erf"), axes=("roll",), paper_literal=True)
    widths = {(r["switching"], r["width"]) for r in rows}
    assert widths == {("sat", 0.01), ("sat", 0.001), ("tanh", 1.0), ("erf", 1.0)}
    tanh = next(r for r in rows if r["switching"] == "tanh")
    assert tanh["lambda_eff"] == pytest.approx(6.0) and tanh["stable"]


# ---- poles -----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("switching,width", [("sat", 0.01), ("erf", 0.01), ("tanh", 1.0), ("quasi", 0.001)])
def test_ideal_limit_poles_are_minus_lambda_and_the_sliding_manifold_roots(switching, width):
    loop = la.axis_loop("roll", switching, width, period_s=0.0, tau_m=0.0)
    poles = np.sort(la.closed_loop_poles(loop).real)
    expected = np.sort([-loop.lambda_eff, *SLOW_ROOTS])
    assert np.allclose(poles, expected, rtol=1e-9)
    assert np.allclose(SLOW_ROOTS, [-4.5616, -0.43845], atol=1e-4)
    # sampled fast enough, the discrete loop has the same poles (s = ln z / Tc)
    fine = la.closed_loop_poles(la.axis_loop("roll", switching, width, period_s=1e-6))
    assert np.allclose(np.sort(fine.real), expected, rtol=2e-3)
    assert np.max(np.abs(fine.imag)) < 1e-6


def test_axes_share_the_loop_per_unit_inertia_and_a_mismatch_scales_its_gain():
    roll, yaw = la.axis_loop("roll"), la.axis_loop("yaw")
    assert yaw.inertia_nominal == QuadrotorParameters().Iz
    assert la.loop_margins(roll).phase_margin_deg == pytest.approx(la.loop_margins(yaw).phase_margin_deg, abs=1e-9)
    heavy = la.axis_loop("roll", plant=QuadrotorParameters(Ix=1.2 * 7.5e-3))  # true inertia 20 % above nominal
    assert heavy.gain_ratio == pytest.approx(1 / 1.2)
    w = 50.0
    ratio = la.frequency_response(la.open_loop(heavy), [w])[0] / la.frequency_response(la.open_loop(roll), [w])[0]
    assert ratio == pytest.approx(1 / 1.2, rel=1e-12)


# ---- margins: analytic cases ---------------------------------------------------------------------------------------
def test_ideal_limit_margins_agree_with_the_hand_solution():
    loop = la.axis_loop("roll", "sat", 0.01, period_s=0.0, tau_m=0.0)
    Kd, Kp, Ki = loop.pid.kD, loop.pid.kP, loop.pid.kI
    # |L(jw)| = 1: (Ki - Kd w^2)^2 + Kp^2 w^2 = w^6, a cubic in x = w^2
    x = np.roots([1.0, -Kd**2, -(Kp**2 - 2 * Ki * Kd), -Ki**2])
    wc = math.sqrt(max(r.real for r in x if abs(r.imag) < 1e-6 and r.real > 0))
    L = (Ki - Kd * wc**2 + 1j * Kp * wc) / (1j * wc) ** 3
    pm = 180.0 + math.degrees(math.atan2(L.imag, L.real))
    m = la.loop_margins(loop)
    assert m.crossover_rad_s == pytest.approx(wc, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(pm, abs=1e-7)
    assert m.delay_margin_s == pytest.approx(math.radians(pm) / wc, rel=1e-9)
    assert m.gain_margin_db == math.inf and m.stable
    # the loop is conditionally stable: Im L = 0 at w = sqrt(Ki/Kd), where |L| = Kp Kd / Ki
    assert m.phase_crossings[0].omega_rad_s == pytest.approx(math.sqrt(Ki / Kd), rel=1e-9)
    assert m.gain_reduction_margin_db == pytest.approx(20 * math.log10(Ki / (Kp * Kd)), abs=1e-9)


def test_pure_integrator_continuous_and_sampled():
    """The margin machinery on L = lambda / s and its sampled form lambda Tc / (z - 1) (the attitude loop with
    k1 = k2 = 0: only the rate is fed back), whose margins are known in closed form."""
    import control

    lam, T = 105.0, 1e-3
    m = la.system_margins(control.tf([lam], [1.0, 0.0]))
    assert m.phase_margin_deg == pytest.approx(90.0, abs=1e-9)
    assert m.crossover_rad_s == pytest.approx(lam, rel=1e-9)
    assert m.delay_margin_s == pytest.approx(math.pi / 2 / lam, rel=1e-9)
    assert m.gain_margin_db == math.inf and m.gain_reduction_margin_db == -math.inf and m.stable
    assert m.sensitivity_peak == pytest.approx(1.0, abs=1e-6)  # |jw / (jw + lambda)| < 1, sup at w -> inf
    # sampled: closed-loop pole 1 - lambda Tc; |L| = 1 at 2 sin(w T / 2) = lambda T; at Nyquist L = -lambda T / 2
    m = la.system_margins(control.tf([lam * T], [1.0, -1.0], T))
    wc = 2.0 / T * math.asin(lam * T / 2.0)
    assert m.crossover_rad_s == pytest.approx(wc, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(90.0 - math.degrees(wc * T / 2.0), abs=1e-7)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(2.0 / (lam * T)), abs=1e-9)
    assert m.gain_margin_rad_s == pytest.approx(math.pi / T)
    assert m.sensitivity_peak == pytest.approx(1.0 / (1.0 - lam * T / 2.0), rel=1e-9)
    # the gain margin is the onset: lambda Tc = 2, i.e. model §7's w = lambda1 Tc / (2 - lambda2 Tc), exact for
    # this loop; with one sample of delay z^2 - z + lambda Tc = 0 loses stability at lambda Tc = 1
    m = la.system_margins(control.tf([lam * T], [1.0, -1.0, 0.0], T))
    assert m.gain_margin_db == pytest.approx(20 * math.log10(1.0 / (lam * T)), abs=1e-9)
    assert m.gain_margin_rad_s == pytest.approx(math.pi / 3 / T, rel=1e-9)  # z = e^{+-j pi/3}: period 6
    unstable = la.system_margins(control.tf([3.0], [1.0, -1.0], T))  # lambda T = 3 > 2
    assert not unstable.stable and unstable.sensitivity_peak == math.inf
    assert unstable.gain_margin_db == pytest.approx(20 * math.log10(2.0 / 3.0), abs=1e-9)  # reduce by 3.5 dB
    # the attitude loop with k1 = k2 = 0 is that loop, but its angle and integral drift (poles at z = 1)
    loop = la.AxisLoop(gains=PURE_INTEGRATOR, period_s=T)
    assert la.frequency_response(la.open_loop(loop), [300.0])[0] == pytest.approx(
        lam * T / (np.exp(1j * 300.0 * T) - 1.0), rel=1e-9)
    assert not la.is_stable(loop)


def test_spec_onset_estimate_against_the_full_loop():
    """model §13's onset lambda1 Tc / (2 - lambda2 Tc) holds to 0.5 % at 1 ms and 3 % at 10 ms for the full
    loop (the k1, k2 terms and the ZOH of the double integrator add the rest)."""
    for T, tol in ((1e-3, 5e-3), (1e-2, 3e-2)):
        estimate = T / (2.0 - 5.0 * T)
        assert la.critical_width(la.axis_loop("roll", "sat", 0.01, T)) == pytest.approx(estimate, rel=tol)


# ---- margins: an independent discretisation and sweep -----------------------------------------------------------------
def _independent_loop_response(lam: float, T: float, tau: float, omega: np.ndarray) -> np.ndarray:
    """L(e^{jwT}) built with scipy.signal (ZOH of angle and rate separately) and the law's z-transfer functions."""
    Kd, Kp, Ki = GAINS.k1 + lam, GAINS.k2 + lam * GAINS.k1, lam * GAINS.k2
    if tau > 0.0:
        angle = ([1.0], [tau, 1.0, 0.0, 0.0])
        rate = ([1.0], [tau, 1.0, 0.0])
    else:
        angle, rate = ([1.0], [1.0, 0.0, 0.0]), ([1.0], [1.0, 0.0])
    z = np.exp(1j * omega * T)

    def zoh(tf):
        num, den, _ = signal.cont2discrete(tf, T, method="zoh")
        return np.polyval(np.ravel(num), z) / np.polyval(den, z)

    e, r = zoh(angle), zoh(rate)
    integral = T / (z - 1.0)  # I[k+1] = I[k] + T e[k]
    return Kp * e + Kd * r + Ki * integral * e


@pytest.mark.parametrize("width,tau", [(0.01, 0.0), (0.01, 0.02), (0.001, 0.02), (0.01, 0.05), (0.001, 0.05)])
def test_margins_agree_with_an_independent_sweep(width, tau):
    T = 1e-3
    loop = la.axis_loop("roll", "sat", width, T, tau)
    omega = np.geomspace(1e-2, math.pi / T, 200_000)
    ours = la.frequency_response(la.open_loop(loop), omega)
    theirs = _independent_loop_response(loop.lambda_eff, T, tau, omega)
    # (both evaluations lose digits below 1 rad/s, where L ~ 1/(z - 1)^3 is 1e8 and more)
    assert np.allclose(ours[omega > 1.0], theirs[omega > 1.0], rtol=1e-6)
    assert np.allclose(ours, theirs, rtol=1e-3)
    i = np.nonzero(np.diff(np.sign(np.abs(theirs) - 1.0)))[0]
    assert len(i) == 1
    pm = 180.0 + math.degrees(np.angle(theirs[i[0]]))
    m = la.loop_margins(loop)
    assert m.crossover_rad_s == pytest.approx(omega[i[0]], rel=1e-4)
    assert m.phase_margin_deg == pytest.approx(pm, abs=0.01)
    assert 1.0 / np.min(np.abs(1.0 + theirs)) == pytest.approx(m.sensitivity_peak, rel=1e-4)
    # at low crossover the ZOH is half a sample of delay: the continuous loop with e^{-jwT/2} agrees
    if m.crossover_rad_s * T < 0.25:
        def cont(w):
            s = 1j * w
            return (loop.pid.kD * s**2 + loop.pid.kP * s + loop.pid.kI) / s**3 / (tau * s + 1) * np.exp(-s * T / 2)
        wc = optimize.brentq(lambda w: abs(cont(w)) - 1.0, 1.0, 1e3)
        assert 180.0 + math.degrees(np.angle(cont(wc))) == pytest.approx(m.phase_margin_deg, abs=0.1)


def test_motor_lag_and_delay_cases_of_the_issue():
    """The issue and model Part II: 'with a 20 ms motor lag and a one-sample delay, w = 0.001 leaves no phase
    margin (-1 deg) and w = 0.01 keeps about 29 deg (15 deg at 50 ms)'. That one-sample delay is what a motor
    block without feedthrough makes (its output sampled and held: z^-1 as tau_m -> 0)."""
    def pm(width, tau, **kw):
        return la.loop_margins(la.axis_loop("roll", "sat", width, 1e-3, tau, **kw))

    held = {(w, t): pm(w, t, motor_held=True) for w in (0.01, 0.001) for t in (0.02, 0.05)}
    assert held[0.01, 0.02].phase_margin_deg == pytest.approx(29.0, abs=0.5)
    assert held[0.01, 0.05].phase_margin_deg == pytest.approx(15.3, abs=0.5)
    assert held[0.001, 0.02].phase_margin_deg == pytest.approx(-1.4, abs=0.5)
    assert not held[0.001, 0.02].stable and not held[0.001, 0.05].stable
    assert held[0.01, 0.02].stable and held[0.01, 0.05].stable
    # a continuous motor (the airframe, `ordered` controller): w = 0.001 keeps a few degrees, Ms > 10
    airframe = pm(0.001, 0.02)
    assert airframe.stable and 3.0 < airframe.phase_margin_deg < 7.0 and airframe.sensitivity_peak > 10.0
    # every added lag costs margin
    assert pm(0.01, 0.02).phase_margin_deg > held[0.01, 0.02].phase_margin_deg > \
        pm(0.01, 0.02, delay_samples=1, motor_held=True).phase_margin_deg


def test_margins_table_rows_and_columns():
    rows = la.margins_table([0.01, 0.001], [1e-3], [0.0, 0.02])
    assert len(rows) == 3 * 2 * (1 + 4 * 2)  # axes x tau x (sign + 4 functions x 2 widths)
    for r in rows:
        assert list(r) == list(la.MARGINS_COLUMNS)
    sat = [r for r in rows if r["switching"] == "sat" and r["axis"] == "roll" and r["width"] == 0.01]
    assert [r["tau_m"] for r in sat] == [0.0, 0.02]
    assert all(r["stable"] and r["regime"] == "stable" for r in sat)
    roll = next(r for r in rows if r["axis"] == "roll" and r["switching"] == "sign")
    assert roll["matched_disturbance_Nm"] == pytest.approx(7.5e-3)
    assert roll["cg_offset_equivalent_m"] == pytest.approx(7.5e-3 / (0.65 * 9.81))  # 1.2 mm
    assert math.isnan(next(r for r in rows if r["axis"] == "yaw")["cg_offset_equivalent_m"])
    assert roll["regime"] == "limit cycle" and roll["stable_outside_layer"]
    with pytest.raises(ValueError, match="unknown axis"):
        la.margins_table([0.01], [1e-3], [0.0], axes=("heave",))


# ---- sliding-mode bounds -----------------------------------------------------------------------------------------
def test_reaching_time_closed_forms():
    s0 = 0.5
    # sign: s' = -lambda1 - lambda2 s from 0.5 to 0: ln(1 + lambda2 s0 / lambda1) / lambda2 <= s0 / lambda1
    t = la.reaching_time(s0, GAINS, "sign")
    assert t == pytest.approx(math.log(3.5) / 5.0, rel=1e-12)
    assert t < la.reaching_time_bound(s0, GAINS) == pytest.approx(0.5)
    assert la.reaching_time(s0, AxisIsmcGains(lambda2=0.0), "sign") == pytest.approx(0.5)
    # sat: the same law down to the layer; tanh has sw < 1 there, so it is slower, quasi slower still
    sat = la.reaching_time(s0, GAINS, "sat", 0.01)
    assert sat == pytest.approx(math.log(3.5 / 1.05) / 5.0, rel=1e-12)
    assert sat < la.reaching_time(s0, GAINS, "tanh", 0.01) < la.reaching_time(s0, GAINS, "quasi", 0.01)
    # quasi with lambda2 = 0: int_w^s0 (s + w)/(lambda1 s) ds = (s0 - w + w ln(s0/w)) / lambda1
    w = 0.01
    expected = (s0 - w + w * math.log(s0 / w)) / 1.0
    assert la.reaching_time(s0, AxisIsmcGains(lambda2=0.0), "quasi", w) == pytest.approx(expected, rel=1e-8)
    # the sampled law takes whole steps and is slightly faster per step (factor 1 + k1 Tc / 2)
    assert abs(la.reaching_time(s0, GAINS, "sign", period_s=1e-3) - t) <= 1e-3
    assert la.reaching_time(0.001, GAINS, "sat", 0.01) == 0.0


def test_rotor_ripple_of_the_relay_torque():
    """sign switches u2 by +-I lambda1 = 7.5 mN m: +-u2/(2 l b) on rotors 4 and 2's squared speeds."""
    p = QuadrotorParameters()
    dW = la.rotor_ripple_amplitude(7.5e-3, "roll", p)
    w0 = p.hover_rotor_speed_rad_s
    assert (w0 + dW) ** 2 - (w0 - dW) ** 2 == pytest.approx(7.5e-3 / (p.l * p.b), rel=1e-12)
    assert dW == pytest.approx(1.15, abs=0.01)


# ---- sign: describing function and the exact sampled cycles ------------------------------------------------------------
def test_describing_function_formula_and_the_sampled_period_two_cycle():
    T = 1e-3
    loop = la.axis_loop("roll", "sign", 1.0, T, 0.0)
    G = la.relay_linear_part(loop)
    df = la.describing_function_limit_cycle(loop)
    g_nyquist = la.frequency_response(G, [math.pi / T])[0]
    assert abs(g_nyquist.imag) < 1e-12 and g_nyquist.real < 0.0
    assert df.frequency_hz == pytest.approx(0.5 / T)
    assert df.amplitude_rad_s == pytest.approx(4.0 * 1.0 * abs(g_nyquist) / math.pi, rel=1e-12)  # N(A) = 4 I l1/(pi A)
    assert df.torque_amplitude_Nm == pytest.approx(7.5e-3)
    # exact: the only cycle is period 2 with s = -lambda1 G(-1) = lambda1 Tc (1 + k1 Tc/2)/(2 - lambda2 Tc) ~ lambda1 Tc/2
    (cycle,) = la.sampled_relay_limit_cycles(loop)
    assert cycle.period_samples == 2.0
    assert cycle.amplitude_rad_s == pytest.approx(abs(g_nyquist), rel=1e-9)
    assert cycle.amplitude_rad_s == pytest.approx(T * (1 + 5 * T / 2) / (2 - 5 * T), rel=2e-3)
    assert df.amplitude_rad_s / cycle.amplitude_rad_s == pytest.approx(4.0 / math.pi, rel=1e-9)
    # without sampling there is no cycle: G = 1/(s + lambda2) never reaches the negative real axis
    assert la.describing_function_limit_cycle(la.axis_loop("roll", "sign", 1.0, 0.0, 0.0)) is None


@pytest.mark.parametrize("tau,delay,held", [(0.0, 1, False), (0.02, 0, False), (0.02, 0, True), (0.05, 1, False)])
def test_relay_cycle_predictions_against_a_run_of_the_discrete_loop(tau, delay, held):
    """With a motor lag the sampled relay has a family of coexisting stable cycles; the one a run settles on
    is in the exact family, and the describing function predicts it to 20 % in frequency and 40 % in amplitude."""
    loop = la.axis_loop("roll", "sign", 1.0, 1e-3, tau, delay_samples=delay, motor_held=held)
    reached = la.relay_cycle_reached(loop, e0=0.1)
    assert reached is not None
    family = la.sampled_relay_limit_cycles(loop)
    if reached.period_samples == int(reached.period_samples):
        match = [c for c in family if c.period_samples == reached.period_samples]
        assert match and match[0].amplitude_rad_s == pytest.approx(reached.amplitude_rad_s, rel=1e-4)
    df = la.describing_function_limit_cycle(loop)
    assert df.frequency_hz == pytest.approx(reached.frequency_hz, rel=0.2)
    assert df.amplitude_rad_s == pytest.approx(reached.amplitude_rad_s, rel=0.4)


# ---- figures -------------------------------------------------------------------------------------------------------
def test_bode_and_nyquist_figures_are_plain_figures(tmp_path):
    backend = matplotlib.get_backend()
    loops = [la.axis_loop("roll", "sat", 0.01, 1e-3, 0.02), la.axis_loop("roll", "sat", 0.001, 1e-3, 0.02)]
    bode = analysis_report.bode_figure(loops)
    assert isinstance(bode, Figure) and len(bode.axes) == 2
    line = bode.axes[0].get_lines()[0]
    w, mag = line.get_data()
    assert np.allclose(mag, 20 * np.log10(np.abs(la.frequency_response(la.open_loop(loops[0]), w))))
    nyq = analysis_report.nyquist_figure(loops)
    assert isinstance(nyq, Figure) and len(nyq.axes) == 1
    bode.savefig(tmp_path / "bode.png")
    nyq.savefig(tmp_path / "nyquist.png")
    assert (tmp_path / "bode.png").stat().st_size > 10_000
    assert matplotlib.get_backend() == backend


# ---- the co-simulation of the Fig. 3 loop as the judge -----------------------------------------------------------------
SSD = REPO / "ssp" / "SystemStructure.ssd"


def _fly(built, switching: str, width: float, period: float, algorithm: str = "ordered", stop: float = 1.5,
         **extra) -> dict[str, np.ndarray]:
    overrides = {"AttitudeController.switching": switching, "AttitudeController.width": width,
                 "AttitudeController.Tc": period, "PositionController.Tc": period, **extra}
    return simulate(SSD, stop_time=stop, step=period, algorithm=algorithm, parameters=overrides)


def _oscillates(run: dict[str, np.ndarray], period: float) -> bool:
    """compare's criterion: the torque's increments reverse sign more than 0.25 times per sample."""
    u = run["Plant.u2_realised"]
    duration = run["time"][-1] - run["time"][0]
    return sign_changes_per_second(u, duration) > 0.25 / period


@pytest.mark.parametrize("width,period,algorithm", [
    (3e-4, 1e-3, "ordered"), (7e-4, 1e-3, "ordered"),  # the model §13 onset at 1 ms (5.0e-4)
    (3e-3, 1e-2, "ordered"), (1e-2, 1e-2, "ordered"),  # and at 10 ms (5.1e-3)
    (7e-4, 1e-3, "jacobi"), (1.5e-3, 1e-3, "jacobi"),  # jacobi = one sample of delay: onset 1.0e-3
])
def test_predicted_instability_iff_the_flight_oscillates(built, width, period, algorithm):
    loop = la.axis_loop("roll", "sat", width, period, 0.0, delay_samples=1 if algorithm == "jacobi" else 0)
    predicted_stable = la.is_stable(loop)
    run = _fly(built, "sat", width, period, algorithm, stop=1.5 if period < 5e-3 else 4.0)
    assert _oscillates(run, period) == (not predicted_stable), (width, period, algorithm, la.critical_width(loop))
    if not predicted_stable and algorithm == "jacobi":
        # the unstable poles' frequency is the oscillation's: z = e^{+-j pi/3}, period 6 samples, 167 Hz
        poles = la.closed_loop_poles(loop)
        f_pred = abs(poles[np.argmax(poles.real)].imag) / (2 * math.pi)
        f_run = dominant_frequency(run["AttitudeController.s_phi"][500:], period, 10.0)
        assert f_run == pytest.approx(f_pred, rel=0.1)


def test_sign_limit_cycle_in_the_cosimulation(built):
    """model §7, §18: sign's s alternates with amplitude ~ lambda1 Tc / 2 at fs/2. The exact
    sampled prediction holds to 5 %; the describing function is 4/pi above it (the sampled relay's output
    at fs/2 is a sequence whose fundamental is its value, not 4/pi of a continuous square wave)."""
    T = 1e-3
    run = _fly(built, "sign", 1.0, T, stop=2.0)
    s = run["AttitudeController.s_phi"][500:]
    amplitude = np.median(np.abs(np.diff(s))) / 2.0  # half the sample-to-sample jump of a period-2 cycle
    loop = la.axis_loop("roll", "sign", 1.0, T, 0.0)
    (exact,) = la.sampled_relay_limit_cycles(loop)
    assert amplitude == pytest.approx(exact.amplitude_rad_s, rel=0.05)
    assert dominant_frequency(s, T, 10.0) == pytest.approx(exact.frequency_hz, rel=1e-3)
    assert la.describing_function_limit_cycle(loop).amplitude_rad_s == pytest.approx(4 / math.pi * exact.amplitude_rad_s)
    # with the jacobi master's delay the relay's cycle slows to about 6 samples (167 Hz), as predicted
    run = _fly(built, "sign", 1.0, T, "jacobi", stop=2.0)
    reached = la.relay_cycle_reached(la.axis_loop("roll", "sign", 1.0, T, 0.0, delay_samples=1))
    assert reached.period_samples == 6.0
    f_run = dominant_frequency(run["AttitudeController.s_phi"][500:], T, 10.0)
    assert f_run == pytest.approx(reached.frequency_hz, rel=0.15)


@pytest.mark.parametrize("switching,width", [("sign", 1.0), ("sat", 0.01), ("tanh", 0.01), ("quasi", 0.01)])
def test_reaching_time_in_the_cosimulation(built, switching, width):
    """From a 0.1 rad roll error at rest (s(0) = k1 e(0) = 0.5), the time to the layer (sign: to s = 0)."""
    run = _fly(built, switching, width, 1e-3, stop=0.6, **{"Plant.phi0": 0.1})
    s = run["AttitudeController.s_phi"]
    assert s[0] == pytest.approx(la.initial_sliding_variable(GAINS, 0.1))
    if switching == "sign":
        k = np.nonzero(np.signbit(s) != np.signbit(s[0]))[0][0]
    else:
        k = np.nonzero(np.abs(s) <= width)[0][0]
    measured = run["time"][k]
    assert measured == pytest.approx(la.reaching_time(s[0], GAINS, switching, width), abs=2.5e-3)
    assert abs(measured - la.reaching_time(s[0], GAINS, switching, width, period_s=1e-3)) <= 1.01e-3
    assert measured < la.reaching_time_bound(s[0], GAINS)


# ---- the closed forms of issue 24 ------------------------------------------------------------------------------------
@pytest.mark.parametrize("period", [1e-3, 5e-3, 1e-2])
def test_the_period_two_cycle_and_the_onset_are_one_closed_form(period):
    """lambda1 Tc / (2 - (k1 + lambda2) Tc): the amplitude of sign's exact period-2 cycle (the code's numerical
    periodic solution) and the onset of sat (a bisection on the closed-loop poles) without a motor; erf's onset is
    2/sqrt(pi) times it."""
    exact = la.period_two_amplitude(la.TABLE2, period)
    assert exact == pytest.approx(1.0 * period / (2.0 - 10.0 * period), rel=1e-15)
    sign = la.axis_loop("roll", "sign", 1.0, period)
    (cycle,) = [c for c in la.sampled_relay_limit_cycles(sign) if c.period_samples == 2]
    assert cycle.amplitude_rad_s == pytest.approx(exact, rel=1e-9)
    for function, slope in (("sat", 1.0), ("erf", 2.0 / math.sqrt(math.pi))):
        loop = la.axis_loop("roll", function, 0.01, period)
        lo, hi = math.log(1e-9), math.log(1.0)
        while hi - lo > 1e-12:  # the bisection the closed form replaces
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if la.is_stable(dataclasses.replace(loop, width=math.exp(mid))) else (mid, hi)
        assert la.critical_width(loop) == pytest.approx(slope * exact, rel=1e-9)
        assert math.exp(hi) == pytest.approx(slope * exact, rel=1e-9)
    half = la.AxisLoop("roll", la.TABLE2, "sat", 0.01, period, 0.0, 0, False, 7.5e-3 * 0.8, 7.5e-3)  # a gain of 0.8
    assert la.critical_width(half) == pytest.approx(la.period_two_amplitude(la.TABLE2, period, 0.8), rel=1e-12)
    with pytest.raises(ValueError, match="no period-2 cycle"):
        la.period_two_amplitude(la.TABLE2, 0.2)


def test_the_random_input_gain_of_each_function():
    """Booton's N(sigma) = E[s sw(s)] / sigma^2: closed forms for sat and sign, Monte Carlo for the others, the
    slope at 0 for a small spread and sign's for a large one."""
    rng = np.random.default_rng(1)
    w = 0.01
    for sigma in (0.002, 0.01, 0.06):
        assert la.random_input_gain("sat", w, sigma) == pytest.approx(math.erf(w / (math.sqrt(2) * sigma)) / w, rel=1e-12)
        s = rng.normal(0.0, sigma, 400_000)
        for name, f in (("tanh", lambda x: np.tanh(x / w)), ("quasi", lambda x: x / (np.abs(x) + w)),
                        ("erf", lambda x: np.vectorize(math.erf)(x / w)), ("sat", lambda x: np.clip(x / w, -1, 1))):
            monte_carlo = float(np.mean(s * f(s)) / sigma ** 2)
            assert la.random_input_gain(name, w, sigma) == pytest.approx(monte_carlo, rel=0.01), (name, sigma)
    assert la.random_input_gain("sign", 0.0, 0.06) == pytest.approx(math.sqrt(2 / math.pi) / 0.06)
    assert la.random_input_gain("tanh", w, 1e-6) == pytest.approx(1.0 / w, rel=1e-6)
    assert la.random_input_gain("erf", w, 1e-6) == pytest.approx(2.0 / math.sqrt(math.pi) / w, rel=1e-6)
    assert la.random_input_gain("sat", w, 10.0) == pytest.approx(la.random_input_gain("sign", 0.0, 10.0), rel=1e-3)
    with pytest.raises(ValueError):
        la.random_input_gain("sat", w, 0.0)


def test_the_surface_transfer_function_against_a_simulation():
    """|T(jw)|: the attitude error of a sinusoidal matched disturbance with k2 over the error without it, inside the
    layer, from a simulation of the linear law (both error amplitudes fitted at steady state)."""
    omega, dt = 0.5, 5e-4
    t = np.arange(0.0, 100.0, dt)
    amplitudes = {}
    for k2 in (2.0, 0.0):
        g = AxisIsmcGains(k2=k2)
        lam = 105.0
        e = ed = integral = 0.0
        out = np.empty(len(t))
        for k, tk in enumerate(t):  # e'' = -k1 e' - k2 e - lam s + d, s = e' + k1 e + k2 I (the law on the double integrator)
            s = ed + g.k1 * e + g.k2 * integral
            edd = -g.k1 * ed - g.k2 * e - lam * s + math.sin(omega * tk)
            integral += e * dt
            e += ed * dt
            ed += edd * dt
            out[k] = e
        late = t > 50.0
        fit = np.linalg.lstsq(np.column_stack([np.sin(omega * t[late]), np.cos(omega * t[late])]), out[late], rcond=None)[0]
        amplitudes[k2] = math.hypot(*fit)
    assert amplitudes[2.0] / amplitudes[0.0] == pytest.approx(la.surface_transfer(la.TABLE2, omega), rel=3e-3)
    assert 1.0 - la.surface_transfer(la.TABLE2, 2 * math.pi / 15) == pytest.approx(0.243, abs=1e-3)
    assert la.surface_transfer(la.TABLE2, 100.0) == pytest.approx(1.0, abs=1e-3)


def test_margins_with_a_computation_delay_and_an_esc_latency():
    """The extra columns of margins.csv: the delay margin in whole samples (exact, from the poles), the margins with
    one more sample of delay and with the ESC's 2 ms, against loops built with that delay directly."""
    loop = la.axis_loop("roll", "sat", 0.01, 1e-3, 0.02)
    row = la.margins_row(loop)
    one = la.loop_margins(dataclasses.replace(loop, delay_samples=1))
    esc = la.loop_margins(dataclasses.replace(loop, delay_samples=2))
    assert row["phase_margin_one_sample_deg"] == pytest.approx(one.phase_margin_deg)
    assert row["phase_margin_esc_deg"] == pytest.approx(esc.phase_margin_deg) and row["esc_latency_s"] == 2e-3
    assert row["phase_margin_deg"] > row["phase_margin_one_sample_deg"] > row["phase_margin_esc_deg"] > 0
    d = row["delay_margin_samples"]
    assert la.is_stable(dataclasses.replace(loop, delay_samples=d))
    assert not la.is_stable(dataclasses.replace(loop, delay_samples=d + 1))
    assert d == math.floor(row["delay_margin_s"] / 1e-3 + 0.5) or abs(d - row["delay_margin_s"] / 1e-3) < 1.5
    narrow = la.margins_row(la.axis_loop("roll", "sat", 1e-3, 1e-3, 0.02))
    assert narrow["delay_margin_samples"] == 0 and not narrow["stable_one_sample"]
    assert math.isnan(narrow["phase_margin_one_sample_deg"])
