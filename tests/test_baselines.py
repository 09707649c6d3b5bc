"""The fair baselines of issue 27 (model §16, §21, §22): the LQG and INDI attitude controllers and the PID family
over lambda. Physics and numbers: the design against scipy, the implemented laws' closed-loop poles against the
design's, their equilibria, each block alone under fmpy against its fmus/core function, the realistic systems
against the FMI-free loop, the design step's parameter set, and the family in a sweep."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg as sl
from fmpy import simulate_fmu

from fmus.core import derivative_filter as dfilt
from fmus.core import indi, lqg
from fmus.core.attitude_model import axis_model
from fmus.core.ismc import IsmcInputs
from fmus.core.linalg import dare, kalman_gain
from fmus.core.parameters import AxisIsmcGains, QuadrotorParameters
from fmus.core.pid_attitude import matched_gains
from fmus.core.realistic_loop import REALISTIC_OMEGA_F, RealisticConfig, run
from fmus.core.sensors import REALISTIC_ROTOR_SENSORS, ROTOR_GROUPS, sensor_parameters
from orchestrator.studies import baselines

from .conftest import REPO, run_cli
from .helpers import simulate

P = QuadrotorParameters()
TC = 1e-3
SSP = REPO / "ssp"
HOVER = P.hover_rotor_speed_rad_s


def exact_axis(tau_m: float, Tc: float = TC) -> tuple[np.ndarray, np.ndarray]:
    """The axis model (a, w, m) discretised by scipy's matrix exponential: independent of fmus.core."""
    Ac = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0 / tau_m]])
    Bc = np.array([[0.0], [0.0], [1.0 / tau_m]])
    M = sl.expm(np.block([[Ac, Bc], [np.zeros((1, 4))]]) * Tc)
    return M[:3, :3], M[:3, 3:]


def charpoly(eigenvalues) -> np.ndarray:
    return np.real(np.poly(np.asarray(eigenvalues, dtype=complex)))


# ---- the design --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("tau_m", [0.01, 0.02, 0.05])
def test_the_axis_model_is_the_exact_discretisation_of_the_motor_lag_behind_a_double_integrator(tau_m):
    A, B = exact_axis(tau_m)
    m = axis_model(tau_m, TC)
    assert np.max(np.abs(np.array(m.a) - A)) < 1e-15 and np.max(np.abs(np.array(m.b) - B[:, 0])) < 1e-15
    instant = axis_model(0.0, TC)  # the rotors reach the command at once: the plain double integrator
    assert instant.a[0][:2] == (1.0, TC) and instant.b[:2] == (0.5 * TC * TC, TC)


@pytest.mark.parametrize("tau_m, weights", [(0.02, lqg.LqgWeights()), (0.05, lqg.LqgWeights(command_tolerance=10.0)),
                                            (0.01, lqg.LqgWeights(rate_tolerance=0.1, integral_tolerance=0.02))])
def test_the_plain_python_riccati_solutions_are_scipys(tau_m, weights):
    """The LQR and the Kalman filter of `design_axis` against scipy's solve_discrete_are on scipy's model."""
    A, B = exact_axis(tau_m)
    A4 = np.block([[A, np.zeros((3, 1))], [np.array([[TC, 0.0, 0.0, 1.0]])]])
    B4 = np.vstack([B, [[0.0]]])
    inv2 = [0.0 if math.isinf(t) else 1.0 / t**2 for t in (weights.angle_tolerance, weights.rate_tolerance)]
    Q = np.diag([*inv2, 0.0, 1.0 / weights.integral_tolerance**2])
    R = np.array([[1.0 / weights.command_tolerance**2]])
    X = sl.solve_discrete_are(A4, B4, Q, R)
    K = np.linalg.solve(R + B4.T @ X @ B4, B4.T @ X @ A4)[0]
    assert np.max(np.abs(np.array(dare(A4.tolist(), B4.tolist(), Q.tolist(), R.tolist())) - X)) <= 1e-9 * np.abs(X).max()
    noise = lqg.LqgNoise()
    Ak = np.block([[A, np.zeros((3, 1))], [np.array([[0.0, 0.0, 0.0, 1.0]])]])
    Ck = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 1.0]])
    G = np.array([[TC**2 / 2], [TC], [0.0], [0.0]])
    W = noise.disturbance**2 * G @ G.T + np.diag([0.0, 0.0, noise.torque**2, noise.bias_walk**2 * TC])
    V = np.diag([noise.sigma_angle**2, noise.sigma_rate**2])
    Pp = sl.solve_discrete_are(Ak.T, Ck.T, W, V)
    L = Pp @ Ck.T @ np.linalg.inv(Ck @ Pp @ Ck.T + V)
    g = lqg.design_axis(tau_m, TC, weights, noise)
    assert np.allclose([g.k_e, g.k_e_dot, g.k_m, g.k_int], K, rtol=1e-9, atol=0)
    ours = np.array([[g.l_a_angle, g.l_a_gyro], [g.l_w_angle, g.l_w_gyro], [g.l_m_angle, g.l_m_gyro],
                     [g.l_b_angle, g.l_b_gyro]])
    assert np.allclose(ours, L, rtol=1e-8, atol=1e-14)
    assert np.allclose(kalman_gain(Ak.tolist(), Ck.tolist(), W.tolist(), V.tolist())[0], L, rtol=1e-8, atol=1e-14)


@pytest.mark.parametrize("delay_samples", [0, 2])
def test_the_implemented_lqg_loop_has_the_designs_poles(delay_samples):
    """The law as fmus/core/lqg.py runs it (linearised by probing its axis functions) on the axis model with
    delayed sensors: by the separation principle its closed loop has eig(A - B K), eig(A - A L C) of the
    prediction error, and 3 D poles at z = 0 (the delayed measurements and the commands in flight). The design's
    matrices are scipy's here."""
    d = lqg.design(delay=delay_samples * TC)
    g = d.gains[0]
    A, B = exact_axis(d.tau_m)
    A4 = np.block([[A, np.zeros((3, 1))], [np.array([[TC, 0.0, 0.0, 1.0]])]])
    B4 = np.vstack([B, [[0.0]]])
    Ak = np.block([[A, np.zeros((3, 1))], [np.array([[0.0, 0.0, 0.0, 1.0]])]])
    Ck = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 1.0]])
    K = np.array([[g.k_e, g.k_e_dot, g.k_m, g.k_int]])
    L = np.array([[g.l_a_angle, g.l_a_gyro], [g.l_w_angle, g.l_w_gyro], [g.l_m_angle, g.l_m_gyro],
                  [g.l_b_angle, g.l_b_gyro]])
    designed = [*np.linalg.eigvals(A4 - B4 @ K), *np.linalg.eigvals(Ak - Ak @ L @ Ck), *[0.0] * (3 * delay_samples)]
    closed = baselines.closed_loop_poles(d, 0)
    assert len(closed) == len(designed) == 8 + 3 * delay_samples
    assert np.allclose(charpoly(closed), charpoly(designed), rtol=0, atol=1e-9)
    assert np.max(np.abs(closed)) < 1.0
    # the design as documented in model §21: the LQR's poles -9.7 +- 10.2j, -2.0, -50.2 1/s; 20 rad/s of crossover
    lqr = np.sort_complex(np.log(np.linalg.eigvals(A4 - B4 @ K).astype(complex)) / TC)
    assert np.allclose(lqr, [-50.16, -9.735 - 10.23j, -9.735 + 10.23j, -2.000], atol=0.02)
    m = baselines.axis_margins(d, 0)
    assert m.stable and 19.0 < m.crossover_rad_s < 21.5 and 48.0 < m.phase_margin_deg < 52.0
    assert m.sensitivity_peak < 1.35


def _axis_flight(law, steps: int, disturbance: float, tau_m: float = 0.02) -> list[tuple[float, float]]:
    """One roll axis flown FMI-free: the exact axis model (per unit inertia) with a constant disturbance
    acceleration [rad/s^2], the reference at rest, `law(k, angle, rate, mean torque of the last sample)` -> u.
    Returns (angle, u) per sample."""
    A, B = exact_axis(tau_m)
    x, out, rate_before = np.zeros(3), [], 0.0
    for k in range(steps):
        torque = (x[1] - rate_before) / TC - (disturbance if k else 0.0)  # the rotors' mean over the last sample
        u = law(k, x[0], x[1], torque)
        out.append((x[0], u))
        rate_before = x[1]
        x = A @ x + B[:, 0] * u + np.array([0.5 * TC * TC, TC, 0.0]) * disturbance
    return out


def test_the_lqg_holds_hover_and_its_integral_removes_a_constant_disturbance():
    p = lqg.lqg_parameters(gains=lqg.default_design().gains)
    state = [lqg.LqgState()]

    def law(k, angle, rate, torque):
        out, state[0] = lqg.lqg_step(state[0], IsmcInputs(angle, 0.0, 0.0, rate, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                                           0.0), p)
        return out.u2 / P.Ix

    at_rest = _axis_flight(law, 2000, 0.0)
    assert all(a == 0.0 and u == 0.0 for a, u in at_rest)  # the equilibrium: nothing moves
    state[0] = lqg.LqgState()
    d = 2.55  # rad/s^2: the 3 mm CG offset of model §20 per unit inertia
    pushed = _axis_flight(law, 15000, d)
    assert max(abs(a) for a, _ in pushed) > 1e-3  # it is pushed ...
    assert pushed[-1][1] == pytest.approx(-d, rel=1e-9)  # ... the rotors cancel the disturbance ...
    # ... and the integral removes the error of the estimate; the filter, which models no constant disturbance,
    # is itself 1.4e-5 rad off (model §21): 0.13 % of the d / k_e a loop without the integral would keep
    steady = pushed[-1][0]
    assert abs(steady - pushed[-1000][0]) < 1e-9 and 1e-6 < steady < 1.5e-5
    assert steady < 2e-3 * d / lqg.default_design().gains[0].k_e


def test_indi_rejects_a_constant_disturbance_without_an_integral():
    """The increment cancels what acts besides the torque: a PD alone settles at e = d/kP, INDI at e = 0."""
    p = indi.indi_parameters()
    state = [indi.IndiState()]

    def law(k, angle, rate, torque):
        # rotors 2 and 4 about hover, making the measured roll torque I torque = l b (O4^2 - O2^2)
        delta = P.Ix * torque / (2.0 * P.l * P.b)
        o2, o4 = math.sqrt(HOVER**2 - delta), math.sqrt(HOVER**2 + delta)
        out, state[0] = indi.indi_step(state[0], indi.IndiInputs(angle, 0.0, 0.0, rate, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                                                 0.0, HOVER, o2, HOVER, o4), p)
        return out.u2 / P.Ix

    assert all(a == 0.0 and abs(u) < 1e-15 for a, u in _axis_flight(law, 1000, 0.0))
    state[0] = indi.IndiState()
    d = 2.55
    pushed = _axis_flight(law, 5000, d)
    assert max(abs(a) for a, _ in pushed) > 1e-4
    assert abs(pushed[-1][0]) < 1e-7 and pushed[-1][1] == pytest.approx(-d, rel=1e-5)
    assert d / p.phi.kP > 0.02  # what the outer PD alone would leave [rad]


def _indi_loop(p: indi.IndiParameters, rotor_delay: int, tau_m: float = 0.02) -> np.ndarray:
    """The closed-loop matrix of one INDI axis (fmus/core/indi.py's axis_increment, probed) on the axis model: the
    state is the plant (a, w, m), the last rate (the rotors' mean torque over a sample is the rate's difference),
    the rotor speeds' delay line and the law's own state."""
    A, B = exact_axis(tau_m)
    c, g, sync = p.acceleration_filter, p.phi, p.sync

    def step(z, _):
        a, w, m, w_before = z[:4]
        line = list(z[4:4 + rotor_delay])
        own = z[4 + rotor_delay:]
        s = indi.AxisIndiState(own[0], tuple(own[1:1 + sync]), indi.Filtered(*own[1 + sync:3 + sync]),
                               indi.Filtered(*own[3 + sync:5 + sync]))
        measured = (line + [(w - w_before) / TC])[0]
        u, _, n = indi.axis_increment(s, w, measured, -g.kP * a - g.kD * w, c, TC)
        x = A @ np.array([a, w, m]) + B[:, 0] * u
        nxt = [*x, w, *(line + [(w - w_before) / TC])[1:], n.rate, *n.accelerations, *n.acceleration, *n.torque]
        return np.array([u]), np.array(nxt)

    n = 4 + rotor_delay + 5 + sync
    Acl, _, _, _ = baselines.linearise(step, n, 1)
    return Acl


def test_the_implemented_indi_loop_has_the_outer_laws_poles_when_synchronised():
    """Synchronised (sync = the rotor speeds' delay), the increment cancels the applied torque: the closed loop is
    the outer law on the motor lag behind the double integrator (`outer_loop_matrix`), plus the two filters' own
    poles and zeros. Out of sync it is not."""
    p = indi.indi_parameters(sync=TC)
    filt = np.array([[p.acceleration_filter.a11, p.acceleration_filter.a12],
                     [p.acceleration_filter.a21, p.acceleration_filter.a22]])
    designed = [*np.linalg.eigvals(np.array(indi.outer_loop_matrix(p.phi, 0.02, TC))), *np.linalg.eigvals(filt),
                *np.linalg.eigvals(filt)]
    closed = np.linalg.eigvals(_indi_loop(p, rotor_delay=1))
    nonzero = [z for z in closed if abs(z) > 1e-6]
    assert len(closed) == 11 and len(nonzero) == 7
    assert np.allclose(charpoly(nonzero), charpoly(designed), rtol=0, atol=1e-9)
    # model §22: kP, kD place a double pole at -10 1/s on the double integrator; the 20 ms motor moves them
    outer = np.sort_complex(np.log(np.linalg.eigvals(np.array(indi.outer_loop_matrix(p.phi, 0.02, TC))).astype(complex)) / TC)
    assert np.allclose(outer, [-21.13 - 15.66j, -21.13 + 15.66j, -7.225], atol=0.01)
    # the acceleration a sample ahead of the torque: the outer law's pair moves from -21.1 +- 15.7j to -18.8 +- 14.8j
    unsynchronised = np.linalg.eigvals(_indi_loop(indi.indi_parameters(sync=0.0), rotor_delay=1))
    s_plane = np.log(unsynchronised[np.abs(unsynchronised) > 1e-6].astype(complex)) / TC
    assert np.min(np.abs(s_plane - outer[1])) > 2.0


# ---- the blocks alone, and in the realistic loop ------------------------------------------------------------
def test_the_lqg_block_alone_answers_its_default_roll_step_as_its_core_function(fmu_paths):
    r = simulate_fmu(fmu_paths["LqgAttitudeController"])
    g = lqg.default_design().gains[0]
    assert r["u2"][0] == pytest.approx(P.Ix * g.k_e * 0.1, rel=1e-12)  # e = -0.1 rad, nothing else yet
    p, x, expected = lqg.lqg_parameters(gains=lqg.default_design().gains), lqg.LqgState(), []
    for _ in r["time"]:
        out, x = lqg.lqg_step(x, IsmcInputs(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0), p)
        expected.append(out)
    assert np.max(np.abs(r["u2"] - [o.u2 for o in expected])) <= 1e-15
    assert np.max(np.abs(r["phi_hat"] - [o.phi_hat for o in expected])) <= 1e-15
    # the filter believes its own commands against the measured 0: its estimate moves towards the target
    assert 0.0 < r["phi_hat"][-1] < 0.1 and np.all(r["u3"] == 0.0) and np.all(r["u4"] == 0.0)


def test_the_indi_block_alone_answers_its_default_roll_step(fmu_paths):
    """At hover (equal rotor speeds, no rate) nothing is applied and nothing accelerates: u2 = Ix kP 0.1."""
    r = simulate_fmu(fmu_paths["IndiAttitudeController"])
    assert np.allclose(r["u2"], P.Ix * indi.AxisIndiGains().kP * 0.1, rtol=1e-12, atol=0)
    assert np.all(r["accel_phi"] == 0.0) and np.allclose(r["u3"], 0.0, atol=1e-18)


def test_the_rotor_speed_sensors_are_off_by_default_and_noisy_and_late_when_set(fmu_paths):
    r = simulate_fmu(fmu_paths["SensorModel"])
    assert np.all(r["Omega1"] == HOVER)
    sigma, _, delay, _ = REALISTIC_ROTOR_SENSORS["rotor"]
    noisy = simulate_fmu(fmu_paths["SensorModel"], start_values={"sigma_rotor": sigma, "delay_rotor": delay})
    assert np.std(noisy["Omega3"] - HOVER) == pytest.approx(sigma, rel=0.1)
    assert np.all(noisy["phi"] == r["phi"])  # the other signals' streams are their own


ROTOR = sensor_parameters(REALISTIC_ROTOR_SENSORS, layout=ROTOR_GROUPS)
CONFIGS = {
    "RealisticLqg": lambda: RealisticConfig(attitude=lqg.lqg_parameters(gains=lqg.default_design().gains,
                                                                        omega_f=REALISTIC_OMEGA_F)),
    "RealisticIndi": lambda: RealisticConfig(attitude=indi.indi_parameters(sync=TC, omega_f=REALISTIC_OMEGA_F),
                                             rotor_sensors=ROTOR),
}


@pytest.fixture(scope="module")
def realistic_ismc(built):
    return simulate(SSP / "Realistic.ssd", stop_time=5.0)


def _rmse_mm(d) -> float:
    return 1e3 * float(np.sqrt(np.mean(sum((d[f"Plant.{a}"] - d[f"Reference.{a}_d"]) ** 2 for a in "xyz"))))


@pytest.mark.parametrize("name", list(CONFIGS))
def test_the_realistic_baselines_fly_the_helix_as_the_fmi_free_loop_does(built, realistic_ismc, name):
    d = simulate(SSP / f"{name}.ssd", stop_time=5.0)
    direct = list(run(CONFIGS[name](), 5.0))
    assert len(direct) == len(d["time"]) == 5001
    states = np.array([s.state[:9] for s in direct])
    for i, var in enumerate(("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi")):
        assert np.max(np.abs(d[f"Plant.{var}"] - states[:, i])) <= 1e-12, var
    for u in ("u2", "u3", "u4"):
        assert np.max(np.abs(d[f"AttitudeController.{u}"] - [getattr(s.inner, u) for s in direct])) <= 1e-9, u
    assert _rmse_mm(d) < 1.5 * _rmse_mm(realistic_ismc)  # as well as the ISMC, within half again
    assert np.all(d["Allocator.alpha"] == 1.0)
    if name == "RealisticIndi":  # it reads the speeds the plant held over the step before last, with their noise
        noise = d["Sensors.Omega2"][1:] - d["Plant.Omega2"][:-1]
        assert np.std(noise) == pytest.approx(REALISTIC_ROTOR_SENSORS["rotor"][0], rel=0.1)


# ---- the design step ---------------------------------------------------------------------------------------
def test_design_lqg_writes_the_committed_parameter_set_and_follows_the_system(built, tmp_path):
    done = run_cli("design", "lqg", "--out", str(tmp_path / "Lqg.ssv"))
    assert done.returncode == 0, done.stderr[-2000:]
    assert (tmp_path / "Lqg.ssv").read_bytes() == (SSP / "parameters" / "Lqg.ssv").read_bytes()
    assert "phase margin 50.4 deg" in done.stdout
    import orchestrator

    slow = orchestrator.design_lqg(parameters={"Motors.tau_m": 0.05, "Sensors.delay_attitude": 2e-3,
                                               "Sensors.delay_gyro": 2e-3})
    assert slow.design.tau_m == 0.05 and slow.design.delay == 2e-3
    assert slow.design.gains[0] == lqg.design(0.05, TC, (P.Ix, P.Iy, P.Iz), delay=2e-3).gains[0]
    refused = run_cli("design", "lqg", "RealisticMotors")
    assert refused.returncode == 2 and "no SensorModel" in refused.stderr and "Traceback" not in refused.stderr
    skewed = run_cli("design", "lqg", "--set", "Sensors.delay_gyro=0.002")
    assert skewed.returncode == 2 and "delay_attitude = 0 s and delay_gyro = 0.002 s differ" in skewed.stderr


# ---- the PID family over lambda ------------------------------------------------------------------------------
def test_the_pid_family_is_the_ismcs_linear_law_at_each_lambda():
    lambdas = (5.0, 21.0, 105.0, 300.0)
    family = baselines.pid_family(lambdas)
    assert list(family) == [f"PID lambda={lam:g}" for lam in lambdas]
    g = AxisIsmcGains()
    for lam, level in zip(lambdas, family.values()):
        kP, kD, kI = (level[f"AttitudeController.{k}_theta"] for k in ("kP", "kD", "kI"))
        # s^3 + kD s^2 + kP s + kI = (s + lambda)(s^2 + k1 s + k2): the poles -lambda and the sliding manifold's
        assert np.allclose(np.poly([-lam, *np.roots([1.0, g.k1, g.k2])]), [1.0, kD, kP, kI], rtol=1e-12)
        # the drifts cancelled and the realistic world's desired-angle derivative filter, as in the matched PID
        assert level["AttitudeController.drift_ff"] is True
        assert (level["AttitudeController.derivative_mode"], level["AttitudeController.omega_f"],
                level["AttitudeController.zeta_f"]) == (dfilt.FILTER, REALISTIC_OMEGA_F, 1.0)
    assert baselines.matched_lambda() == 105.0
    matched = matched_gains(g)
    assert [family["PID lambda=105"][f"AttitudeController.{k}_phi"] for k in ("kP", "kD", "kI")] == list(matched)


def _toml(value) -> str:
    return ("true" if value else "false") if isinstance(value, bool) else repr(value) if isinstance(value, float) \
        else str(value) if isinstance(value, int) else json.dumps(value)


def test_the_pid_family_runs_in_a_sweep_and_meets_the_matched_pid_at_its_lambda(built, tmp_path):
    family = baselines.pid_family((105.0, 21.0))
    lines = ['title = "PID family"', f"system = {json.dumps(str(SSP / 'RealisticPidMatched.ssd'))}",
             "stop_time = 1.0", "step = 1e-3", 'metrics = ["rmse_attitude_rad", "rmse_position_m"]', "",
             '[grid."controller"]']
    lines += [f"{json.dumps(label)} = {{ {', '.join(f'{json.dumps(k)} = {_toml(v)}' for k, v in level.items())} }}"
              for label, level in family.items()]
    spec = tmp_path / "family.toml"
    spec.write_text("\n".join(lines) + "\n", encoding="utf-8")
    import orchestrator

    result = orchestrator.run_sweep(spec, tmp_path / "out", executor="serial")
    rows = {r["controller"]: r for r in result.rows}
    assert result.ok == 2
    plain = simulate(SSP / "RealisticPidMatched.ssd", stop_time=1.0)
    from orchestrator.studies.metrics import metrics_row

    expected = metrics_row(plain)
    assert rows["PID lambda=105"]["rmse_attitude_rad"] == pytest.approx(expected["rmse_attitude_rad"], rel=1e-12)
    assert rows["PID lambda=21"]["rmse_attitude_rad"] != pytest.approx(expected["rmse_attitude_rad"], rel=1e-3)

