"""The plant's physics: equilibria, analytic cases, the gyroscopic sign, RK4's order, an independent run."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fmus.core import mixer
from fmus.core.parameters import QuadrotorParameters
from fmus.core.plant import (PAPER_MODEL, RIGID_MODEL, Forcing, advance, body_rates, derivatives, euler_rates,
                             initial_state, plant_model, rk4_step)

P = QuadrotorParameters()
C = plant_model(P)
HOVER = Forcing(P.m * P.g, 0.0, 0.0, 0.0, 0.0)


def test_hover_is_an_equilibrium_for_10_s():
    x0 = initial_state(z=1.5)
    x = advance(x0, 10.0, HOVER, C, 1e-3)
    assert x[2] == pytest.approx(1.5, abs=1e-12)
    assert max(abs(v - v0) for v, v0 in zip(x, x0)) < 1e-12


def test_hover_through_the_mixer_holds_the_altitude():
    rotor = mixer.realise(P.m * P.g, 0.0, 0.0, 0.0, P.b, P.d, P.l, P.Omega_max)
    assert rotor.Omega1 == pytest.approx(225.678, abs=1e-3)  # model §2: Omega_hover = 225.7 rad/s
    assert rotor.Omega_d == 0.0
    x = advance(initial_state(), 10.0, Forcing(rotor.u1, rotor.u2, rotor.u3, rotor.u4, rotor.Omega_d), C, 1e-4)
    assert abs(x[2]) < 1e-9


@pytest.mark.parametrize("dynamics", [PAPER_MODEL, RIGID_MODEL])
def test_free_fall_is_minus_g_t_squared_over_two(dynamics):
    c = plant_model(P, dynamics)
    x = initial_state(vx=0.3, dynamics=dynamics)
    t = 2.5
    x = advance(x, t, Forcing(0.0, 0.0, 0.0, 0.0, 0.0), c, 1e-3)
    assert x[2] == pytest.approx(-P.g * t * t / 2, rel=1e-12)
    assert x[5] == pytest.approx(-P.g * t, rel=1e-12)
    assert x[0] == pytest.approx(0.3 * t, rel=1e-12)  # no force along x


@pytest.mark.parametrize("axis, inertia", [(0, P.Ix), (1, P.Iy), (2, P.Iz)])
def test_pure_torque_gives_angular_acceleration_u_over_I(axis, inertia):
    torque = [0.0, 0.0, 0.0]
    torque[axis] = 2e-3
    f = Forcing(P.m * P.g, *torque, 0.0)
    d = derivatives(initial_state(), f, C)
    assert d[9 + axis] == pytest.approx(2e-3 / inertia, rel=1e-14)
    t = 0.2
    x = advance(initial_state(), t, f, C, 1e-4)
    assert x[6 + axis] == pytest.approx(0.5 * 2e-3 / inertia * t * t, rel=1e-9)


def test_gyroscopic_terms_have_the_spec_signs():
    """Rotor momentum -Jr Od e3 gives the torque Jr Od (q, -p, 0) (model §4, FIX 2)."""
    Od = 3.0
    x = initial_state(phi_dot=0.4, theta_dot=0.7)
    d = derivatives(x, Forcing(0.0, 0.0, 0.0, 0.0, Od), C)
    # a1 = (Iy - Iz)/Ix and a3 = (Iz - Ix)/Iy terms vanish with psi_dot = 0
    assert d[9] == pytest.approx(P.Jr * 0.7 * Od / P.Ix, rel=1e-12)  # + a2 theta' Od
    assert d[10] == pytest.approx(-P.Jr * 0.4 * Od / P.Iy, rel=1e-12)  # - a4 phi' Od
    printed = plant_model(P, gyro=1)
    assert derivatives(x, Forcing(0.0, 0.0, 0.0, 0.0, Od), printed)[10] == pytest.approx(P.Jr * 0.4 * Od / P.Iy)


def test_gyroscopic_torque_is_minus_omega_cross_h():
    """The rigid-body equations: I w' = -w x (I w) - w x h with h = -Jr Od e3, against a direct cross product."""
    c = plant_model(P, RIGID_MODEL)
    p, q, r, Od = 0.3, -0.5, 0.8, 2.0
    x = (0.0,) * 9 + (p, q, r)
    d = derivatives(x, Forcing(0.0, 0.0, 0.0, 0.0, Od), c)
    w = np.array([p, q, r])
    inertia = np.diag([P.Ix, P.Iy, P.Iz])
    h = np.array([0.0, 0.0, -P.Jr * Od])
    expected = np.linalg.solve(inertia, -np.cross(w, inertia @ w) - np.cross(w, h))
    assert np.allclose(d[9:], expected, rtol=1e-12, atol=1e-15)


def test_thrust_direction_is_R_e3():
    """Translational accelerations equal (u1/m) R e3 - g e3 with R = Rz Ry Rx (model §1)."""
    phi, theta, psi = 0.2, -0.3, 1.1
    x = initial_state(phi=phi, theta=theta, psi=psi)
    u1 = 7.0
    d = derivatives(x, Forcing(u1, 0.0, 0.0, 0.0, 0.0), C)

    def rot(axis, a):
        c, s = math.cos(a), math.sin(a)
        return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
                "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
                "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]

    R = rot("z", psi) @ rot("y", theta) @ rot("x", phi)
    expected = u1 / P.m * R[:, 2] - np.array([0, 0, P.g])
    assert np.allclose(d[3:6], expected, rtol=1e-13)


def test_rk4_converges_at_fourth_order():
    x0 = initial_state(phi=0.3, theta=-0.2, phi_dot=1.0, theta_dot=-0.5, psi_dot=2.0, vx=1.0)
    f = Forcing(6.0, 1e-3, -2e-3, 5e-4, 2.5)
    T = 0.5
    reference = advance(x0, T, f, C, 1e-4 / 8)
    errors = []
    for h in (0.05, 0.025, 0.0125):
        x = advance(x0, T, f, C, h)
        errors.append(max(abs(a - b) for a, b in zip(x, reference)))
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert all(3.8 < o < 4.3 for o in orders), orders


def test_plant_agrees_with_an_independent_adaptive_integrator():
    x0 = initial_state(phi=0.1, theta=0.05, psi=0.2, phi_dot=0.3, psi_dot=-0.4)
    f = Forcing(6.6, 2e-4, -1e-4, 3e-4, 1.5, Fx=0.1, tau_y=1e-4)
    T = 2.0
    sol = solve_ivp(lambda t, y: derivatives(tuple(y), f, C), (0, T), x0, method="DOP853", rtol=1e-12, atol=1e-12)
    x = advance(x0, T, f, C, 1e-3)
    assert np.allclose(x, sol.y[:, -1], rtol=1e-9, atol=1e-10)


def test_rigid_body_and_paper_model_agree_for_small_angles():
    """Eq. (8) is the small-angle form of the rigid-body model (model §4)."""
    f = Forcing(P.m * P.g, 1e-5, -1e-5, 1e-5, 0.0)
    xp = advance(initial_state(), 0.5, f, plant_model(P, PAPER_MODEL), 1e-3)
    cr = plant_model(P, RIGID_MODEL)
    xr = advance(initial_state(dynamics=RIGID_MODEL), 0.5, f, cr, 1e-3)
    assert np.allclose(xp[6:9], xr[6:9], atol=1e-7)
    assert np.allclose(xp[9:], euler_rates(xr, cr), atol=1e-6)


def test_body_rates_and_euler_rates_are_inverse_maps():
    c = plant_model(P, RIGID_MODEL)
    x = initial_state(phi=0.4, theta=-0.6, phi_dot=0.2, theta_dot=-0.7, psi_dot=1.3, dynamics=RIGID_MODEL)
    assert np.allclose(euler_rates(x, c), (0.2, -0.7, 1.3), rtol=1e-13)
    xp = initial_state(phi=0.4, theta=-0.6, phi_dot=0.2, theta_dot=-0.7, psi_dot=1.3)
    assert np.allclose(body_rates(xp, C), x[9:], rtol=1e-13)


def test_a_step_that_is_not_a_multiple_of_the_internal_step_is_split_evenly():
    x0 = initial_state(phi_dot=0.5)
    f = Forcing(P.m * P.g, 1e-3, 0.0, 0.0, 0.0)
    x = advance(x0, 0.00125, f, C, 1e-3)  # two sub-steps of 0.625 ms
    y = rk4_step(rk4_step(x0, 0.000625, f, C), 0.000625, f, C)
    assert x == y


@pytest.mark.parametrize("seed", range(5))
def test_the_unrolled_rk4_hot_path_is_bit_identical_to_rk4_over_derivatives(seed):
    rng = np.random.default_rng(seed)
    x0 = tuple(float(v) for v in rng.normal(0, 0.5, 12))
    f = Forcing(*(float(v) for v in rng.normal([6.4, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0], [1, 1e-3, 1e-3, 1e-3, 2, .1, .1, .1, 1e-4, 1e-4, 1e-4])))
    n, h = int(rng.integers(1, 12)), float(rng.uniform(1e-5, 1e-3))
    slow = x0
    for _ in range(n):
        slow = rk4_step(slow, h, f, C)
    assert advance(x0, n * h, f, C, h * (1 + 1e-12)) == slow
