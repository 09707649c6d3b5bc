"""model Part II's laws as plain functions: allocation, motors, sensors, estimator, super-twisting, the matched PID,
the true ISM start, the outer-loop guards and the smoothness-4 reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from fmus.core import derivative_filter as dfilt
from fmus.core import mixer, realistic_loop, sensors, switching
from fmus.core.allocation import ATTITUDE_PRIORITY, allocate
from fmus.core.estimator import EstimatorState, blend, estimator_step
from fmus.core.ismc import IsmcInputs, IsmcState, ismc_parameters, ismc_step
from fmus.core.motor import latched_command, motor_interval, motor_parameters
from fmus.core.parameters import AxisIsmcGains, AxisPdGains, HelixParameters, QuadrotorParameters
from fmus.core.pid_attitude import PidInputs, PidState, matched_gains, pid_parameters, pid_step
from fmus.core.plant import Forcing, advance, initial_state, plant_model
from fmus.core.position import PositionInputs, PositionState, guarded_inversion, position_parameters, position_step
from fmus.core.reference import helix, ramp4, smoothstep4
from fmus.core.sensors import (GROUPS, SensorStreams, initial_sensor_state, normal_samples, sensor_parameters,
                               sensor_tick)
from fmus.core.sta import AxisStaGains, StaState, levant_gains, sta_parameters, sta_step

P = QuadrotorParameters()
W = P.Omega_max**2


# ---- allocation --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("u", [(P.m * P.g, 0.0, 0.0, 0.0), (7.0, 2e-3, -1e-3, 5e-4), (4.0, -3e-3, 2e-3, -2e-4)])
def test_allocation_is_the_exact_inverse_of_eq_9_when_unsaturated(u):
    a = allocate(*u, P.b, P.d, P.l, P.Omega_max)
    assert a.alpha == 1.0
    assert (a.Omega1, a.Omega2, a.Omega3, a.Omega4) == tuple(math.sqrt(w) for w in mixer.unmix(*u, P.b, P.d, P.l))
    assert np.allclose(mixer.mix([o * o for o in a[:4]], P.b, P.d, P.l), u, rtol=1e-12, atol=1e-15)
    assert np.allclose(a[5:], u, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("u", [(P.m * P.g, 1.0, 0.0, 0.0), (18.0, 0.2, -0.3, 0.01), (0.8, -0.05, 0.1, 0.003),
                               (P.m * P.g, 0.0, 0.0, 0.2)])
def test_thrust_priority_scales_every_torque_by_the_largest_alpha_that_fits(u):
    a = allocate(*u, P.b, P.d, P.l, P.Omega_max)
    w = np.array(a[:4]) ** 2
    assert 0.0 < a.alpha < 1.0
    assert np.all(w >= 0.0) and np.all(w <= W * (1 + 1e-12))
    assert a.u1 == pytest.approx(u[0], rel=1e-12)  # the thrust is kept
    assert np.allclose(a[6:], a.alpha * np.array(u[1:]), rtol=1e-10, atol=1e-15)  # torque direction kept
    # the largest alpha: a rotor sits on a limit, and a slightly larger alpha leaves [0, Omega_max^2]
    assert min(w.min(), W - w.max()) <= 1e-9 * W
    thrust, parts = u[0] / (4 * P.b), np.array(mixer.unmix(0.0, *u[1:], P.b, P.d, P.l))
    bigger = thrust + a.alpha * 1.001 * parts
    assert bigger.min() < 0.0 or bigger.max() > W


def test_a_thrust_beyond_the_rotors_is_clamped_first_and_leaves_no_torque_authority():
    a = allocate(30.0, 0.01, 0.0, 0.0, P.b, P.d, P.l, P.Omega_max)  # 4 b Omega_max^2 = 20 N
    assert a.u1 == pytest.approx(4 * P.b * W) and a.alpha == 0.0
    assert (a.Omega1, a.Omega2, a.Omega3, a.Omega4) == (P.Omega_max,) * 4
    low = allocate(-1.0, 0.01, 0.0, 0.0, P.b, P.d, P.l, P.Omega_max)
    assert low.u1 == 0.0 and low.alpha == 0.0


def test_attitude_priority_keeps_the_torques_and_moves_the_thrust_least():
    u = (P.m * P.g, 1.0, 0.0, 0.0)  # rotor 2 would need Omega^2 < 0 at hover thrust
    a = allocate(*u, P.b, P.d, P.l, P.Omega_max, priority=ATTITUDE_PRIORITY)
    assert a.alpha == 1.0 and a.u2 == pytest.approx(1.0, rel=1e-12)
    assert a.Omega2 == 0.0 and a.u1 > u[0]  # thrust raised just enough
    huge = allocate(P.m * P.g, 5.0, 0.0, 0.0, P.b, P.d, P.l, P.Omega_max, priority=ATTITUDE_PRIORITY)
    assert huge.alpha < 1.0 and huge.Omega2 == 0.0 and huge.Omega4 == pytest.approx(P.Omega_max)


# ---- motors ------------------------------------------------------------------------------------------------
def test_motor_step_response_reaches_63_2_percent_at_tau_m():
    p = motor_parameters(tau_m=0.02, period=1e-3)
    omega, start, command = P.hover_rotor_speed_rad_s, P.hover_rotor_speed_rad_s, 300.0
    for _ in range(20):  # 20 ESC periods of 1 ms = tau_m
        omega, _ = motor_interval(omega, command, 1e-3, p)
    assert (omega - start) / (command - start) == pytest.approx(1.0 - math.exp(-1.0), rel=1e-12)


@pytest.mark.parametrize("omega0, command", [(225.7, 300.0), (300.0, 150.0), (100.0, 100.5)])
def test_motor_output_is_the_rms_speed_of_the_exact_exponential_over_the_period(omega0, command):
    tau, T = 0.02, 1e-3
    p = motor_parameters(tau_m=tau, period=T)
    end, rms = motor_interval(omega0, command, T, p)
    exact = lambda t: command + (omega0 - command) * math.exp(-t / tau)  # noqa: E731
    assert end == pytest.approx(exact(T), rel=1e-14)
    mean_square = quad(lambda t: exact(t) ** 2, 0.0, T, epsabs=1e-12, epsrel=1e-14)[0] / T
    assert rms == pytest.approx(math.sqrt(mean_square), rel=1e-13)
    # the plant holding the RMS speed gets the exact mean thrust b Omega^2 of the continuous response
    assert P.b * rms**2 == pytest.approx(P.b * mean_square, rel=1e-12)


def test_rate_limited_motor_matches_an_independent_ode_solution():
    tau, rate, T = 0.02, 2000.0, 5e-3
    p = motor_parameters(tau_m=tau, rate_max=rate, period=T)
    omega0, command = 225.7, 380.0  # gap 154 rad/s > tau rate = 40 rad/s: a ramp, then the exponential
    sol = solve_ivp(lambda t, y: [np.clip((command - y[0]) / tau, -rate, rate), y[0] ** 2], (0.0, 0.2),
                    [omega0, 0.0], rtol=1e-11, atol=1e-9, dense_output=True, max_step=1e-4)
    omega = omega0
    for k in range(40):
        start = sol.sol(k * T)
        omega_next, rms = motor_interval(omega, command, T, p)
        stop = sol.sol((k + 1) * T)
        assert omega == pytest.approx(start[0], abs=1e-6)
        assert rms == pytest.approx(math.sqrt((stop[1] - start[1]) / T), abs=1e-6)
        omega = omega_next
    slopes = np.diff([sol.sol(t)[0] for t in np.linspace(0, 0.2, 2001)]) / 1e-4
    assert slopes.max() <= rate * (1 + 1e-6)


def test_quantisation_clamp_and_instant_motors():
    p = motor_parameters(tau_m=0.0, quantum=5.0, Omega_max=400.0)
    assert latched_command(227.4, p) == 225.0 and latched_command(228.0, p) == 230.0
    assert latched_command(-10.0, p) == 0.0 and latched_command(480.0, p) == 400.0
    assert motor_interval(225.7, 230.0, 1e-3, p) == (230.0, 230.0)  # tau_m = 0: model Part I
    with pytest.raises(ValueError, match="tau_m must be >= 0"):
        motor_parameters(tau_m=-1.0)


# ---- sensors -----------------------------------------------------------------------------------------------
def _groups(**changes):
    base = {g: (0.0, 0.0, 0.0, 1e-3) for g in GROUPS}
    base.update(changes)
    return base


def _measure(p, true_values, n):
    state, streams, rows = initial_sensor_state(), SensorStreams(p.seed), []
    for j in range(n):
        held, state = sensor_tick(state, true_values(j), p, streams)
        rows.append(held)
    return np.array(rows)


def test_sensor_noise_has_the_given_mean_and_sigma_and_follows_its_stream():
    p = sensor_parameters(_groups(attitude=(0.002, 0.0, 0.0, 1e-3)), seed=7)
    n = 20000
    y = _measure(p, lambda j: (0.0,) * 6 + (0.1, -0.2, 0.3) + (0.0,) * 3, n)
    noise = y[:, 6] - 0.1
    assert abs(noise.mean()) < 4 * 0.002 / math.sqrt(n)
    assert noise.std() == pytest.approx(0.002, rel=0.03)
    assert np.allclose(noise, 0.002 * np.array(normal_samples(7, "phi", "noise", n)), rtol=0, atol=1e-16)
    assert abs(np.corrcoef(noise[:-1], noise[1:])[0, 1]) < 0.03  # white
    assert abs(np.corrcoef(y[:, 6], y[:, 7])[0, 1]) < 0.03  # each signal its own stream
    assert np.all(y[:, :6] == 0.0) and np.all(y[:, 9:] == 0.0)  # the other groups are exact


def test_bias_random_walk_has_independent_increments_of_sigma_b_sqrt_ts():
    Ts, sigma_b = 1e-3, 1e-4
    p = sensor_parameters(_groups(gyro=(0.0, sigma_b, 0.0, Ts)), seed=3)
    n = 40000
    bias = _measure(p, lambda j: (0.0,) * 12, n)[:, 9]
    steps = np.diff(bias)
    assert bias[0] == 0.0
    assert steps.std() == pytest.approx(sigma_b * math.sqrt(Ts), rel=0.03)
    assert abs(np.corrcoef(steps[:-1], steps[1:])[0, 1]) < 0.03  # a random walk: independent increments
    # over many independent walks (one per seed) the variance grows as sigma_b^2 t
    ends = [_measure(sensor_parameters(_groups(gyro=(0.0, sigma_b, 0.0, 0.01)), seed=s), lambda j: (0.0,) * 12,
                     1001)[-1, 10] for s in range(300)]
    assert np.var(ends) == pytest.approx(sigma_b**2 * 1.0, rel=0.25)  # 100 samples of 10 ms: t = 1 s


def test_delay_and_sample_period_semantics():
    """y_k = x(t_k - D), sampled every Ts and held; before t0 + D the first value is reported."""
    p = sensor_parameters(_groups(position=(0.0, 0.0, 0.01, 0.01)))  # D = 10 ms, Ts = 10 ms, clock 1 ms
    y = _measure(p, lambda j: (float(j), 0.0, 0.0) + (0.0,) * 9, 100)[:, 0]
    expected = [max(0.0, 10.0 * (j // 10) - 10.0) for j in range(100)]
    assert list(y) == expected
    with pytest.raises(ValueError, match="delay_gyro = 0.0015 s must be a whole multiple of the sensor clock"):
        sensor_parameters(_groups(gyro=(0.0, 0.0, 1.5e-3, 1e-3)))


def test_switching_one_stream_off_leaves_the_others_unchanged():
    true = lambda j: (0.0,) * 12  # noqa: E731
    both = _measure(sensor_parameters(_groups(attitude=(0.002, 0.0, 0.0, 1e-3), gyro=(0.005, 1e-4, 0.0, 1e-3))),
                    true, 500)
    attitude_only = _measure(sensor_parameters(_groups(attitude=(0.002, 0.0, 0.0, 1e-3))), true, 500)
    assert np.array_equal(both[:, 6:9], attitude_only[:, 6:9])


def test_the_realistic_loop_flies_as_with_the_standard_librarys_normalvariate(monkeypatch):
    """fmus/core/normal.py's draws (compiled where `quadcosim build` ran) change no number: 30 s of the realistic
    loop, every float of every sample, against the same loop drawing with random.Random.normalvariate."""
    def run() -> list:
        return [np.array(s.state + s.measured).tobytes() for s in
                realistic_loop.run(realistic_loop.RealisticConfig(), 30.0)]

    ours = run()
    monkeypatch.setattr(sensors, "standard_normal", lambda rng: rng.normalvariate(0.0, 1.0))
    stdlib = run()
    assert len(ours) == 30001 and ours == stdlib
    assert ours[-1] != ours[-2]  # a flight, not a rest


# ---- estimator ---------------------------------------------------------------------------------------------
def test_complementary_filter_tracks_a_constant_rate_exactly_and_converges_at_tau_c():
    alpha, Tc = blend(0.1, 1e-3), 1e-3
    state = EstimatorState()
    for k in range(3000):  # exact measurements of a = 0.2 + 0.3 t with an exact gyro: no error at all
        a = 0.2 + 0.3 * k * Tc
        est, state = estimator_step(state, (a, -a, 0.5 * a), (0.3, -0.3, 0.15), alpha, Tc)
        assert est[0] == pytest.approx(a, abs=1e-12) and est[1] == pytest.approx(-a, abs=1e-12)
    # a measurement step with a silent gyro: the estimate follows as 1 - alpha^k (time constant ~tau_c)
    state = EstimatorState()
    est, state = estimator_step(state, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), alpha, Tc)
    for k in range(1, 301):
        est, state = estimator_step(state, (0.1, 0.0, 0.0), (0.0, 0.0, 0.0), alpha, Tc)
        assert est[0] == pytest.approx(0.1 * (1.0 - alpha**k), rel=1e-12)
    assert est[0] == pytest.approx(0.1 * (1 - math.exp(-300 * Tc / 0.1)), rel=0.01)


def test_estimator_error_statistics_and_the_bias_error_tau_c_b():
    tau_c, Tc, sa, sg, bias = 0.1, 1e-3, 0.002, 0.005, 0.01
    alpha = blend(tau_c, Tc)
    rng = np.random.default_rng(5)
    state, errors = EstimatorState(), []
    for k in range(60000):
        a = 0.05 * math.sin(2.0 * k * Tc)
        rate = 0.1 * math.cos(2.0 * k * Tc)
        est, state = estimator_step(state, (a + sa * rng.standard_normal(), 0.0, 0.0),
                                    (rate + sg * rng.standard_normal() + bias, 0.0, 0.0), alpha, Tc)
        errors.append(est[0] - a)
    e = np.array(errors[2000:])  # after ~20 tau_c
    assert e.mean() == pytest.approx(tau_c * bias, rel=0.1)  # the steady error of a rate bias: tau_c b
    predicted = math.sqrt((alpha**2 * Tc**2 * sg**2 + (1 - alpha) ** 2 * sa**2) / (1 - alpha**2))
    assert e.std() == pytest.approx(predicted, rel=0.1)
    assert e.std() < sa / 10  # ten times better than the raw attitude measurement


# ---- super-twisting --------------------------------------------------------------------------------------
def _attitude_run(step, params, state, Tc, seconds, x0):
    c = plant_model(P)
    x, rows = x0, []
    for _ in range(int(round(seconds / Tc))):
        out, state = step(state, IsmcInputs(*x[6:12], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), params)
        rows.append((out.s_phi, out.u2))
        x = advance(x, Tc, Forcing(P.m * P.g, out.u2, out.u3, out.u4, 0.0), c, 1e-4)
    return np.array(rows), x


def test_super_twisting_reaches_a_band_of_order_tc_squared_in_finite_time_with_continuous_torque():
    x0 = initial_state(phi=0.3, theta=0.2, psi=-0.4)
    bands, steps = [], []
    for Tc in (1e-3, 5e-4):
        p = sta_parameters(derivative_mode=dfilt.ZERO, Tc=Tc)
        rows, x = _attitude_run(sta_step, p, StaState(), Tc, 3.0, x0)
        s, u2 = rows[:, 0], rows[:, 1]
        band = np.abs(s[int(2.0 / Tc):]).max()
        reached = (np.nonzero(np.abs(s) > 2 * band)[0][-1] + 1) * Tc  # in twice the band from then on
        # from |s(0)| = 1.5 rad/s: finite time; the linear term alone (s' = -lambda2 s) would take
        # ln(1.5 / 2 band) / lambda2 = 2.3 s to get there
        assert reached < 0.5 < math.log(abs(s[0]) / (2 * band)) / 5.0 / 4
        bands.append(band)
        steps.append(np.abs(np.diff(u2[int(2.0 / Tc):])).max())
    assert 2.5 < bands[0] / bands[1] < 6.0  # second-order sliding: |s| = O(Tc^2)
    assert bands[0] < 5e-5
    # continuous control: per-sample torque change O(I beta Tc), not sign's 2 I lambda1 = 1.5e-2 N m
    alpha, beta = levant_gains(10.0)
    assert steps[0] < 3 * P.Ix * beta * 1e-3 < 2 * P.Ix * 1.0 / 20
    assert 1.5 < steps[0] / steps[1] < 3.0  # O(Tc)


def test_super_twisting_cancels_a_constant_matched_disturbance_with_its_integral_term():
    Tc, torque = 1e-3, 0.003 * P.m * P.g  # a 3 mm CG offset at hover: 2.5 x Ix lambda1
    p = sta_parameters(derivative_mode=dfilt.ZERO, Tc=Tc)
    c = plant_model(P)
    x, state = initial_state(), StaState()
    for k in range(20000):
        out, state = sta_step(state, IsmcInputs(*x[6:12], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), p)
        x = advance(x, Tc, Forcing(P.m * P.g, out.u2, out.u3, out.u4, 0.0, tau_x=torque), c, 1e-3)
        if k == 500:
            assert abs(out.s_phi) < 1e-4  # on the surface after 0.5 s (z absorbed the disturbance)
    # then the error decays with the surface's slow mode (-0.438 1/s) and z carries -Delta/I alone, to within
    # its discrete step beta Tc (z moves by +-beta Tc every sample; the |s|^1/2 term takes the rest)
    beta = levant_gains(10.0)[1]
    assert abs(state.z_phi + torque / P.Ix) <= beta * Tc
    assert abs(x[6]) < 1e-4


def test_levant_gains():
    assert levant_gains(10.0) == pytest.approx((1.5 * math.sqrt(10.0), 11.0))
    with pytest.raises(ValueError):
        levant_gains(0.0)
    with pytest.raises(ValueError, match="must be >= 0"):
        sta_parameters(gains=(AxisStaGains(-1.0, 1.0),) * 3)


# ---- the true integral sliding mode ----------------------------------------------------------------------
def test_ism_initialisation_starts_on_the_surface_and_removes_the_reaching_phase():
    Tc = 1e-3
    x0 = initial_state(phi=0.1, phi_dot=0.2)
    paper = _attitude_run(ismc_step, ismc_parameters(derivative_mode=dfilt.ZERO, Tc=Tc), IsmcState(), Tc, 5.0, x0)[0]
    true_ism = _attitude_run(ismc_step, ismc_parameters(derivative_mode=dfilt.ZERO, Tc=Tc, ism_init=True),
                             IsmcState(), Tc, 5.0, x0)[0]
    assert abs(paper[0, 0]) == pytest.approx(0.2 + 5 * 0.1)  # s(0) = e'(0) + k1 e(0): a reaching phase
    assert abs(true_ism[0, 0]) < 1e-15
    assert np.abs(true_ism[:, 0]).max() < 1e-3 * abs(paper[0, 0])  # it never leaves the surface
    with pytest.raises(ValueError, match="ism_init needs k2"):
        ismc_parameters(phi=AxisIsmcGains(k2=0.0), ism_init=True)


# ---- the bandwidth-matched PID ---------------------------------------------------------------------------
def test_matched_gains_are_the_linear_law_of_spec_16():
    g = matched_gains(AxisIsmcGains(), switching.SAT, 0.01)
    lam = 5.0 + 1.0 / 0.01
    assert (g.kD, g.kP, g.kI) == pytest.approx((5.0 + lam, 2.0 + lam * 5.0, lam * 2.0))
    assert (g.kD, g.kP, g.kI) == pytest.approx((110.0, 527.0, 210.0))
    erf = matched_gains(AxisIsmcGains(), switching.ERF, 0.01)
    assert erf.kD == pytest.approx(5.0 + 5.0 + 2 / math.sqrt(math.pi) / 0.01)
    with pytest.raises(ValueError, match="sign has no boundary layer"):
        matched_gains(AxisIsmcGains(), switching.SIGN, 0.01)


@pytest.mark.parametrize("code", [switching.SAT, switching.QUASI, switching.TANH, switching.ERF])
def test_matched_pid_equals_the_ismc_inside_the_layer(code):
    """The same torques for any inputs with |s| << w (quasi, tanh, erf are linear there to O(s/w)^2)."""
    w = 0.01
    ismc = ismc_parameters(switching=code, width=w)
    g = matched_gains(AxisIsmcGains(), code, w)
    pid = pid_parameters(phi=g, theta=g, psi=g, drift_ff=True)
    rng = np.random.default_rng(1)
    for _ in range(200):
        v = rng.normal(size=12) * [0.1, 0.1, 0.1, 0.3, 0.3, 0.3, 0.1, 0.1, 0.1, 0.2, 0.1, 2.0]
        integral = rng.normal(size=3) * 0.01
        x_ismc = IsmcState(*integral)
        # choose the attitude rates so that s is tiny: e' = -k1 e - k2 I + s
        e = v[0:3] - v[6:9]
        s = rng.normal(size=3) * 1e-4 * w
        rates = -5.0 * e - 2.0 * integral + s + [0.0, 0.0, v[9]]
        inputs = (*v[0:3], *rates, *v[6:9], v[9], v[10], v[11])
        out_i, _ = ismc_step(x_ismc, IsmcInputs(*inputs), ismc)
        out_p, _ = pid_step(PidState(*integral), PidInputs(*inputs), pid)
        scale = max(abs(out_i.u2), abs(out_i.u3), abs(out_i.u4))
        tol = 1e-12 if code == switching.SAT else 1e-6
        assert np.allclose(out_p[:3], out_i[:3], rtol=0, atol=tol * max(scale, 1e-6)), (out_p, out_i)


# ---- outer-loop guards -----------------------------------------------------------------------------------
def test_guard_keeps_the_lift_up_when_vz_plus_g_is_not_positive():
    m, g, tilt = P.m, P.g, math.radians(35)
    for vz in (-g, -1.5 * g, -3 * g):
        inv = guarded_inversion(1.0, 0.0, vz, 0.0, m, g, tilt)
        assert inv.lift_guarded
        assert inv.theta_d == pytest.approx(math.atan2(1.0, g / 4))  # finite, thrust pointing up
        assert inv.u1 * math.cos(inv.phi_d) * math.cos(inv.theta_d) == pytest.approx(m * g / 4)
    unguarded = guarded_inversion(1.0, 0.0, -1.5 * g, 0.0, m, g, tilt, guards=False)
    assert unguarded.theta_d == pytest.approx(tilt)  # atan2 past 90 deg, then clamped: the thrust points down-ish


def test_under_the_tilt_clamp_the_vertical_thrust_still_holds_the_lift():
    m, g, tilt = P.m, P.g, math.radians(35)
    for v, psi in (((20.0, -20.0, 0.5), 0.0), ((15.0, 3.0, -1.0), 0.7)):
        inv = guarded_inversion(*v, psi, m, g, tilt)
        assert inv.tilt_clamped and abs(inv.theta_d) == pytest.approx(tilt)
        assert inv.u1 / m * math.cos(inv.phi_d) * math.cos(inv.theta_d) == pytest.approx(v[2] + g, rel=1e-12)
        old = guarded_inversion(*v, psi, m, g, tilt, guards=False)
        assert old.u1 / m * math.cos(old.phi_d) * math.cos(old.theta_d) > (v[2] + g) * 1.2  # it climbed


def test_integrals_freeze_while_their_axes_are_limited():
    p = position_parameters(AxisPdGains(kI=0.5), AxisPdGains(kI=0.5), AxisPdGains(kI=0.5))
    far = PositionInputs(-30.0, 0.0, 0.0, 0.0, 0.0, 0.0, *(0.0,) * 9, 0.0)  # 30 m away in x: tilt clamped
    out, nxt = position_step(PositionState(1.0, 2.0, 3.0), far, p)
    assert abs(out.theta_d) == pytest.approx(p.tilt_max)
    assert (nxt.Ix, nxt.Iy) == (1.0, 2.0) and nxt.Iz == 3.0  # frozen x, y; z error 0
    free = position_step(PositionState(1.0, 2.0, 3.0), far, p._replace(guards=False))[1]
    assert free.Ix == pytest.approx(1.0 - 30.0 * p.Tc)
    high = PositionInputs(0.0, 0.0, 40.0, *(0.0,) * 12, 0.0)  # 40 m above: vz + g < g/4 commanded
    out, nxt = position_step(PositionState(), high, p)
    assert nxt.Iz == 0.0 and out.u1 == pytest.approx(P.m * P.g / 4)


# ---- the smoothness-4 reference ----------------------------------------------------------------------
def test_s4_and_its_ramp():
    S4 = np.polynomial.Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])
    for order in range(1, 5):
        d = S4.deriv(order)
        assert abs(d(0.0)) < 1e-9 and abs(d(1.0)) < 1e-9, order
    assert S4(1.0) == pytest.approx(1.0) and S4.deriv(5)(1.0) != 0.0  # C4, not C5
    ramp = S4.integ()
    assert ramp(1.0) == pytest.approx(0.5)  # p(Tr) = omega Tr / 2, as model §17 says
    for u in (0.1, 0.37, 0.5, 0.9):
        assert smoothstep4(u) == pytest.approx((S4(u), S4.deriv(1)(u), S4.deriv(2)(u)), rel=1e-12)
        assert ramp4(u) == pytest.approx(ramp(u), rel=1e-12)


def _jumps(h: HelixParameters, t0: float, delta: float = 1e-3) -> dict[str, tuple[float, float]]:
    """Jumps across t0 of the jerk and the snap of each desired acceleration, from second-order one-sided
    differences of its analytic value (each side sees only its own smooth piece: errors O(delta^2))."""
    out = {}
    for name in ("ax", "ay", "az", "psi_ddot"):
        a = lambda t, name=name: getattr(helix(t, h), name)  # noqa: E731
        right = [a(t0 + k * delta) for k in range(4)]
        left = [a(t0 - k * delta) for k in range(4)]
        jerk_right = (-3 * right[0] + 4 * right[1] - right[2]) / (2 * delta)
        jerk_left = (3 * left[0] - 4 * left[1] + left[2]) / (2 * delta)
        snap_right = (2 * right[0] - 5 * right[1] + 4 * right[2] - right[3]) / delta**2
        snap_left = (2 * left[0] - 5 * left[1] + 4 * left[2] - left[3]) / delta**2
        out[name] = (abs(jerk_right - jerk_left), abs(snap_right - snap_left))
    return out


def test_smoothness_4_keeps_every_desired_signal_continuous_up_to_the_snap():
    smooth, default = HelixParameters(smoothness=4), HelixParameters()
    for t0 in (1e-9, default.Tz, default.Tr):
        jumps = _jumps(smooth, t0)
        for name, (jerk, snap) in jumps.items():
            assert jerk < 1e-5 and snap < 1e-3, (t0, name, jerk, snap)
    z = _jumps(default, default.Tz)["az"]
    assert z[0] > 0.5  # smoothness 2: the jerk of z jumps by H S'''(1)/Tz^3 = 0.94 m/s^3 at 4 s
    x = _jumps(default, default.Tr)["ax"]
    assert x[1] > 0.1  # and the snap of the path at 5 s
    assert helix(0.0, default).psi_ddot > 0.05 and helix(0.0, smooth).psi_ddot == 0.0


def test_smoothness_4_derivatives_agree_with_finite_differences():
    h, d = HelixParameters(smoothness=4), 1e-5
    for t in (0.7, 2.0, 3.9, 4.6, 5.3, 12.0, 27.0):
        a, b, c = helix(t - d, h), helix(t, h), helix(t + d, h)
        for pos, vel, acc in (("x", "vx", "ax"), ("y", "vy", "ay"), ("z", "vz", "az"), ("psi", "psi_dot", "psi_ddot")):
            assert getattr(b, vel) == pytest.approx((getattr(c, pos) - getattr(a, pos)) / (2 * d), abs=1e-7)
            assert getattr(b, acc) == pytest.approx((getattr(c, vel) - getattr(a, vel)) / (2 * d), abs=1e-6)
    assert helix(30.0, h).z == pytest.approx(helix(30.0).z)  # the same climb after the ramps
    with pytest.raises(ValueError, match="smoothness must be 2"):
        helix(1.0, HelixParameters(smoothness=3))


# ---- plant driven by rotor speeds ----------------------------------------------------------------------
def test_rotor_speed_input_gives_the_mixer_of_the_commanded_u_and_the_cg_moment():
    u = (7.0, 2e-3, -1e-3, 5e-4)
    ref = mixer.realise(*u, P.b, P.d, P.l, P.Omega_max)
    by_speed = mixer.from_speeds(ref.Omega1, ref.Omega2, ref.Omega3, ref.Omega4, P.b, P.d, P.l, P.Omega_max)
    assert np.allclose(by_speed, ref, rtol=1e-12, atol=1e-16)
    assert mixer.from_speeds(500.0, -3.0, 0.0, 0.0, P.b, P.d, P.l, P.Omega_max)[4:6] == (P.Omega_max, 0.0)
