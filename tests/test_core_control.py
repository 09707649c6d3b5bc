"""Mixer, switching functions, derivative filter, ISMC and PD laws, reference: formulas and their physics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from fmus.core import derivative_filter as dfilt
from fmus.core import mixer, switching
from fmus.core.ismc import IsmcInputs, IsmcState, ismc_parameters, ismc_step, wrap_angle
from fmus.core.parameters import AxisIsmcGains, HelixParameters, QuadrotorParameters
from fmus.core.plant import Forcing, advance, initial_state, plant_model
from fmus.core.position import invert_virtual_control
from fmus.core.reference import helix

P = QuadrotorParameters()


# ---- mixer -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("u", [(6.3765, 0.0, 0.0, 0.0), (7.0, 2e-3, -1e-3, 5e-4), (4.0, -3e-3, 2e-3, -2e-4)])
def test_mix_after_unmix_is_the_identity_inside_the_limits(u):
    w = mixer.unmix(*u, P.b, P.d, P.l)
    assert all(0 <= wi <= P.Omega_max**2 for wi in w)
    assert np.allclose(mixer.mix(w, P.b, P.d, P.l), u, rtol=1e-12, atol=1e-15)
    r = mixer.realise(*u, P.b, P.d, P.l, P.Omega_max)
    assert np.allclose(r[:4], u, rtol=1e-12, atol=1e-15)
    omegas = np.sqrt(w)
    assert r.Omega_d == pytest.approx(-omegas[0] + omegas[1] - omegas[2] + omegas[3], abs=1e-12)


def test_clamping_engages_outside_the_limits():
    r = mixer.realise(30.0, 0.0, 0.0, 0.0, P.b, P.d, P.l, P.Omega_max)  # beyond 4 b Omega_max^2 = 20 N
    assert r.u1 == pytest.approx(4 * P.b * P.Omega_max**2)
    assert r.Omega1 == pytest.approx(P.Omega_max)
    r = mixer.realise(1.0, 0.2, 0.0, 0.0, P.b, P.d, P.l, P.Omega_max)  # u2/(2lb) > u1/(4b): rotor 2 clamps at 0
    assert r.Omega2 == 0.0
    assert r.u2 < 0.2 and r.u1 > 1.0  # less torque than commanded, and more thrust
    assert mixer.realise(-5.0, 0, 0, 0, P.b, P.d, P.l, P.Omega_max).u1 == 0.0


def test_mixer_signs_follow_the_rotor_layout():
    """Rotor 4 (left, +y) gives +roll; rotor 3 (rear, -x) gives +pitch; CW rotors 2, 4 give +yaw (model §1)."""
    assert mixer.mix((0, 0, 0, 1.0), P.b, P.d, P.l)[1] > 0
    assert mixer.mix((0, 0, 1.0, 0), P.b, P.d, P.l)[2] > 0
    assert mixer.mix((0, 1.0, 0, 0), P.b, P.d, P.l)[3] > 0


# ---- switching functions -----------------------------------------------------------------------------
S = np.linspace(-0.2, 0.2, 401)


@pytest.mark.parametrize("code", list(switching.NAMES))
def test_switching_functions_are_odd_and_bounded(code):
    f = switching.FUNCTIONS[code]
    for s in S:
        assert f(-s, 0.01) == -f(s, 0.01)
        assert abs(f(s, 0.01)) <= 1.0
    assert f(0.0, 0.01) == 0.0


def test_switching_functions_match_their_formulas_and_widths():
    w = 0.01
    assert switching.sign(0.3) == 1.0 and switching.sign(-1e-300) == -1.0
    assert switching.sat(0.004, w) == pytest.approx(0.4) and switching.sat(0.02, w) == 1.0
    assert switching.sat(w, w) == 1.0  # FIX 6: |s/w| <= 1 is the linear branch
    assert switching.quasi(w, w) == pytest.approx(0.5) and switching.quasi(9 * w, w) == pytest.approx(0.9)
    assert switching.tanh(w, w) == pytest.approx(math.tanh(1.0))
    assert switching.erf(w, w) == pytest.approx(math.erf(1.0))
    h = 1e-9  # slopes at 0: 1/w, 1/w, 1/w and 2/(sqrt(pi) w) = 1.128/w (model §7)
    for code, slope in ((1, 1 / w), (2, 1 / w), (3, 1 / w), (4, 2 / math.sqrt(math.pi) / w)):
        assert switching.FUNCTIONS[code](h, w) / h == pytest.approx(slope, rel=1e-6)


def test_switching_names_and_codes():
    assert [switching.code_of(n) for n in ("sign", "SAT", "quasi", "tanh", "erf", 3, "4")] == [0, 1, 2, 3, 4, 3, 4]
    with pytest.raises(ValueError, match="choose one of"):
        switching.code_of("saturation")


# ---- derivative filter -------------------------------------------------------------------------------
@pytest.mark.parametrize("zeta", [0.5, 1.0, 2.0])
def test_filter_discretisation_matches_the_matrix_exponential(zeta):
    wf, Tc = 100.0, 1e-3
    A = np.array([[0, 1], [-wf**2, -2 * zeta * wf]])
    B = np.array([[0], [wf**2]])
    M = expm(np.block([[A, B], [np.zeros((1, 3))]]) * Tc)
    c = dfilt.discretise(wf, zeta, Tc)
    assert np.allclose([[c.a11, c.a12], [c.a21, c.a22]], M[:2, :2], rtol=1e-12, atol=1e-14)
    assert np.allclose([c.b1, c.b2], M[:2, 2], rtol=1e-11, atol=1e-14)
    assert c.a11 + c.b1 == pytest.approx(1.0, abs=1e-14)  # unit DC gain


def test_interval_mean_derivatives_of_a_ramp_converge_and_are_unbiased():
    Tc, slope = 1e-3, 0.2
    c = dfilt.discretise(100.0, 1.0, Tc)
    state = dfilt.DerivativeState()
    for k in range(2000):
        est = dfilt.estimate(dfilt.FILTER, state, slope * k * Tc, Tc, c)
        state = est.next_state
    assert est.rate == pytest.approx(slope, rel=1e-9)
    assert abs(est.acceleration) < 1e-9
    inst = dfilt.estimate(dfilt.FILTER_INSTANTANEOUS, state, slope * 2000 * Tc, Tc, c)
    assert abs(inst.acceleration) == pytest.approx(100.0**2 * Tc * slope / 2, rel=0.05)  # model §8 pitfall


# ---- ISMC law ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("code", list(switching.NAMES))
def test_ismc_makes_s_follow_the_reaching_law_on_the_attitude_subsystem(code):
    """With the torque of eq. (17) applied to eq. (8), s[k+1] - s[k] = Tc (-lambda1 sw(s) - lambda2 s) + O(Tc^2)."""
    Tc = 1e-4
    gains = AxisIsmcGains()
    p = ismc_parameters(switching=code, width=0.05, derivative_mode=dfilt.ZERO, Tc=Tc, yaw_feedforward=False)
    c = plant_model(P)
    x = initial_state(phi=0.2, theta=-0.1, psi=0.3, phi_dot=0.5, theta_dot=-0.4, psi_dot=0.2)
    state = IsmcState()
    s_prev = sw_prev = None
    worst = 0.0
    for _ in range(200):
        u = IsmcInputs(*x[6:12], 0.0, 0.0, 0.0, 0.0, 0.0, 1.5)
        out, state = ismc_step(state, u, p)
        if s_prev is not None:
            expected = -gains.lambda1 * sw_prev - gains.lambda2 * s_prev
            worst = max(worst, abs((out.s_phi - s_prev) / Tc - expected))
        s_prev, sw_prev = out.s_phi, switching.FUNCTIONS[code](out.s_phi, 0.05)
        x = advance(x, Tc, Forcing(P.m * P.g, out.u2, out.u3, out.u4, 1.5), c, Tc)
    assert worst < 0.05  # O(Tc) against |s'| ~ 1 rad/s^2: the law holds on the true plant


def test_lyapunov_function_decreases_with_every_switching_function():
    for code in switching.NAMES:
        p = ismc_parameters(switching=code, width=0.01, derivative_mode=dfilt.ZERO, Tc=1e-3)
        c = plant_model(P)
        x = initial_state(phi=0.3, theta=0.2, psi=-0.4)
        state = IsmcState()
        V, roll = [], []
        for _ in range(15000):
            out, state = ismc_step(state, IsmcInputs(*x[6:12], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), p)
            V.append(out.s_phi**2 / 2)
            roll.append(x[6])
            x = advance(x, 1e-3, Forcing(P.m * P.g, out.u2, out.u3, out.u4, 0.0), c, 1e-3)
        assert V[-1] < 1e-6 * V[0]
        # on s = 0 the error obeys e'' + k1 e' + k2 e = 0: slowest root (-k1 + sqrt(k1^2 - 4 k2)) / 2
        rate = (-5.0 + math.sqrt(25.0 - 8.0)) / 2
        assert roll[14999] / roll[9999] == pytest.approx(math.exp(rate * 5.0), rel=0.02)
        assert abs(x[6]) < 2e-3 and abs(x[8]) < 3e-3  # the attitude converges to the set point


def test_wrap_angle():
    assert wrap_angle(math.pi) == math.pi and wrap_angle(-math.pi) == math.pi
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


# ---- PD + inversion ------------------------------------------------------------------------------------
@pytest.mark.parametrize("v, psi", [((0.5, -0.3, 0.2), 0.7), ((-1.0, 2.0, -1.0), -2.0), ((0.0, 0.0, 0.0), 0.0)])
def test_inversion_realises_the_virtual_control(v, psi):
    """(u1/m) R(phi_d, theta_d, psi) e3 - g e3 equals the commanded acceleration v (model §8)."""
    u1, phi, theta = invert_virtual_control(*v, psi, P.m, P.g, math.radians(35))
    R_e3 = np.array([math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi),
                     math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi),
                     math.cos(phi) * math.cos(theta)])
    assert np.allclose(u1 / P.m * R_e3 - [0, 0, P.g], v, atol=1e-12)


def test_inversion_clamps_the_tilt():
    _, phi, theta = invert_virtual_control(20.0, -20.0, 0.0, 0.0, P.m, P.g, math.radians(35))
    assert abs(theta) == pytest.approx(math.radians(35)) and abs(phi) == pytest.approx(math.radians(35))


# ---- reference -----------------------------------------------------------------------------------------
def test_reference_derivatives_agree_with_finite_differences():
    h = 1e-5
    for t in (0.7, 2.0, 3.9, 4.6, 5.3, 12.0, 27.0):
        a, b, c = helix(t - h), helix(t), helix(t + h)
        for pos, vel, acc in (("x", "vx", "ax"), ("y", "vy", "ay"), ("z", "vz", "az"), ("psi", "psi_dot", "psi_ddot")):
            assert getattr(b, vel) == pytest.approx((getattr(c, pos) - getattr(a, pos)) / (2 * h), abs=1e-7)
            assert getattr(b, acc) == pytest.approx((getattr(c, vel) - getattr(a, vel)) / (2 * h), abs=1e-6)


def test_reference_is_the_spec_helix():
    r0 = helix(0.0)
    assert all(v == 0.0 for v in r0[:9])  # starts at rest at the origin
    assert helix(30.0).z == pytest.approx(3.75)  # z rises to 3.75 m over 30 s
    speeds = [math.hypot(*helix(t)[3:6]) for t in np.arange(0, 30, 0.01)]
    assert max(speeds) == pytest.approx(1.0, abs=0.01)  # peak speed 1.0 m/s
    yaw = [helix(t).psi for t in np.arange(0, 30, 0.01)]
    assert max(yaw) == pytest.approx(math.pi / 4, abs=1e-6)  # 0 -> 45 deg -> 0, twice
    h = HelixParameters()
    late = helix(20.0)
    assert math.hypot(late.x, late.y - h.R) == pytest.approx(h.R)  # on the circle of radius R
