"""Integral sliding-mode attitude control, eq. (12)-(17) with FIX 2, 4, 5 (model §6).

Per axis a in (phi, theta, psi), with e = a - a_d and the integral I = sum(Tc e):
    s = e' + k1 e + k2 I                                    (eq. 14)
    s' = -lambda1 sw(s) - lambda2 s                         (eq. 16, the reaching law)
    u = I_a [a_d'' - drift_a - k1 e' - k2 e - lambda1 sw(s) - lambda2 s]
with the drifts of eq. (8): a1 theta' psi' + a2 theta' Omega_d (roll), a3 phi' psi' - a4 phi' Omega_d
(pitch) and a5 phi' theta' (yaw). The controller is a discrete-time system sampled every Tc:
ismc_step returns the outputs y[k] and the next state x[k+1] from x[k] and the inputs u[k].

The errors, the desired-angle derivative estimates and the drifts (`attitude_errors`, `drifts`) are shared
with the other attitude laws of this project (super-twisting, PID). Option `ism_init` (model §16) starts the
integrals at I(0) = -(e'(0) + k1 e(0))/k2, so s(0) = 0: the true integral sliding mode, with no reaching phase.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from . import derivative_filter as dfilt
from .parameters import AxisIsmcGains, QuadrotorParameters
from .switching import FUNCTIONS, code_of

TWO_PI = 2.0 * math.pi


def wrap_angle(angle: float) -> float:
    """Wrap an angle [rad] to (-pi, pi]."""
    r = math.remainder(angle, TWO_PI)
    return math.pi if r == -math.pi else r


class IsmcParameters(NamedTuple):
    Ix: float  # kg m^2, nominal inertias used by the law
    Iy: float
    Iz: float
    a1: float
    a2: float
    a3: float
    a4: float  # sign of the pitch gyroscopic term folded in (see plant.plant_model)
    a5: float
    phi: AxisIsmcGains
    theta: AxisIsmcGains
    psi: AxisIsmcGains
    switching: int  # switching.SIGN ... switching.ERF
    width: float  # boundary-layer width of the approximations [rad/s]
    derivative_mode: int  # derivative_filter.ZERO / FILTER / DIFF / FILTER_INSTANTANEOUS
    filter: dfilt.FilterCoefficients | None
    yaw_feedforward: bool  # use psi_d' and psi_d'' from the reference
    Tc: float  # s, sample period
    ism_init: bool = False  # I(0) = -(e'(0) + k1 e(0))/k2: s(0) = 0 (model §16); False: I(0) = 0 (the paper)


def ismc_parameters(
    nominal: QuadrotorParameters = QuadrotorParameters(),
    phi: AxisIsmcGains = AxisIsmcGains(),
    theta: AxisIsmcGains = AxisIsmcGains(),
    psi: AxisIsmcGains = AxisIsmcGains(),
    switching: int | str = 1,
    width: float = 0.01,
    derivative_mode: int = dfilt.FILTER,
    omega_f: float = 100.0,
    zeta: float = 1.0,
    yaw_feedforward: bool = True,
    Tc: float = 1e-3,
    gyro: int = 0,
    ism_init: bool = False,
) -> IsmcParameters:
    """Derive the law's constants; gyro = 1 reproduces the printed (+a4) sign in u3. `switching` is a code
    (switching.SIGN ... ERF) or its name ('sat').

    Raises ValueError for an unknown switching function or derivative mode, a width or Tc <= 0, or
    ism_init with a zero k2 (the integral could not cancel s(0)).
    """
    if isinstance(switching, str):
        switching = code_of(switching)
    if switching not in FUNCTIONS:
        raise ValueError(f"unknown switching function code {switching!r}: use 0 sign, 1 sat, 2 quasi, 3 tanh, 4 erf")
    if switching != 0 and not width > 0.0:
        raise ValueError(f"the boundary-layer width must be > 0 (got {width})")
    if not Tc > 0.0:
        raise ValueError(f"the sample period Tc must be > 0 (got {Tc})")
    if derivative_mode not in dfilt.MODE_NAMES:
        raise ValueError(f"unknown derivative mode {derivative_mode!r}: use 0 zero, 1 filter, 2 diff, 3 inst")
    if ism_init and any(g.k2 == 0.0 for g in (phi, theta, psi)):
        raise ValueError("ism_init needs k2 != 0 on every axis: I(0) = -(e'(0) + k1 e(0))/k2")
    uses_filter = derivative_mode in (dfilt.FILTER, dfilt.FILTER_INSTANTANEOUS)
    gyro_sign = 1.0 if gyro == 0 else -1.0
    n = nominal
    return IsmcParameters(
        Ix=n.Ix, Iy=n.Iy, Iz=n.Iz,
        a1=(n.Iy - n.Iz) / n.Ix, a2=n.Jr / n.Ix, a3=(n.Iz - n.Ix) / n.Iy,
        a4=gyro_sign * n.Jr / n.Iy, a5=(n.Ix - n.Iy) / n.Iz,
        phi=phi, theta=theta, psi=psi,
        switching=switching, width=width,
        derivative_mode=derivative_mode,
        filter=dfilt.discretise(omega_f, zeta, Tc) if uses_filter else None,
        yaw_feedforward=yaw_feedforward, Tc=Tc, ism_init=bool(ism_init),
    )


class IsmcInputs(NamedTuple):
    phi: float  # rad, measured attitude
    theta: float
    psi: float
    phi_dot: float  # rad/s, measured Euler-angle rates
    theta_dot: float
    psi_dot: float
    phi_d: float  # rad, desired roll and pitch from the position loop
    theta_d: float
    psi_d: float  # rad, desired yaw and its derivatives from the reference
    psi_d_dot: float
    psi_d_ddot: float
    Omega_d: float  # rad/s, gyroscopic rotor-speed sum of the last applied command


class IsmcState(NamedTuple):
    I_phi: float = 0.0  # rad s, integrals of the attitude errors
    I_theta: float = 0.0
    I_psi: float = 0.0
    phi_d_filter: dfilt.DerivativeState = dfilt.DerivativeState()
    theta_d_filter: dfilt.DerivativeState = dfilt.DerivativeState()
    started: bool = False  # True after the first sample (ism_init sets the integrals there)


class IsmcOutputs(NamedTuple):
    u2: float  # N m, commanded roll torque
    u3: float  # N m, commanded pitch torque
    u4: float  # N m, commanded yaw torque
    s_phi: float  # rad/s, sliding variables
    s_theta: float
    s_psi: float
    e_phi: float  # rad, attitude errors (yaw wrapped)
    e_theta: float
    e_psi: float


class AttitudeErrors(NamedTuple):
    """Errors, error rates and desired accelerations of the three axes at one sample (model §6, §8)."""

    e_phi: float  # rad
    e_theta: float
    e_psi: float  # wrapped to (-pi, pi]
    e_dot_phi: float  # rad/s
    e_dot_theta: float
    e_dot_psi: float
    accel_d_phi: float  # rad/s^2, desired angular accelerations (estimated for roll and pitch)
    accel_d_theta: float
    accel_d_psi: float
    phi_d_filter: dfilt.DerivativeState  # estimator states for the next sample
    theta_d_filter: dfilt.DerivativeState


def attitude_errors(phi_d_filter: dfilt.DerivativeState, theta_d_filter: dfilt.DerivativeState,
                    u: IsmcInputs, mode: int, Tc: float, coeffs: dfilt.FilterCoefficients | None,
                    yaw_feedforward: bool) -> AttitudeErrors:
    """The tracking errors and the feed-forward accelerations every attitude law of this project uses.

    `u` may be any inputs with the fields of IsmcInputs up to psi_d_ddot (Omega_d is not read).
    """
    roll_d = dfilt.estimate(mode, phi_d_filter, u.phi_d, Tc, coeffs)
    pitch_d = dfilt.estimate(mode, theta_d_filter, u.theta_d, Tc, coeffs)
    if yaw_feedforward:
        psi_d_dot, psi_d_ddot = u.psi_d_dot, u.psi_d_ddot
    else:
        psi_d_dot = psi_d_ddot = 0.0
    return AttitudeErrors(
        u.phi - u.phi_d, u.theta - u.theta_d, wrap_angle(u.psi - u.psi_d),
        u.phi_dot - roll_d.rate, u.theta_dot - pitch_d.rate, u.psi_dot - psi_d_dot,
        roll_d.acceleration, pitch_d.acceleration, psi_d_ddot,
        roll_d.next_state, pitch_d.next_state)


def drifts(p: IsmcParameters, u: IsmcInputs) -> tuple[float, float, float]:
    """The cross-coupling and gyroscopic accelerations of eq. (8) [rad/s^2] that the law cancels (FIX 2)."""
    return (p.a1 * u.theta_dot * u.psi_dot + p.a2 * u.theta_dot * u.Omega_d,
            p.a3 * u.phi_dot * u.psi_dot - p.a4 * u.phi_dot * u.Omega_d,
            p.a5 * u.phi_dot * u.theta_dot)


def ism_integrals(e: AttitudeErrors, p: IsmcParameters) -> tuple[float, float, float]:
    """I(0) = -(e'(0) + k1 e(0))/k2 per axis: the integrals that make s(0) = 0 (model §16)."""
    return (-(e.e_dot_phi + p.phi.k1 * e.e_phi) / p.phi.k2,
            -(e.e_dot_theta + p.theta.k1 * e.e_theta) / p.theta.k2,
            -(e.e_dot_psi + p.psi.k1 * e.e_psi) / p.psi.k2)


def axis_law(inertia: float, accel_d: float, drift: float, e: float, e_dot: float, integral: float,
             gains: AxisIsmcGains, switching: int, width: float) -> tuple[float, float]:
    """(torque [N m], s [rad/s]) of one axis: the unique torque that imposes the reaching law on (8)."""
    k1, k2, lambda1, lambda2 = gains.k1, gains.k2, gains.lambda1, gains.lambda2
    s = e_dot + k1 * e + k2 * integral
    sw = FUNCTIONS[switching](s, width)
    torque = inertia * (accel_d - drift - k1 * e_dot - k2 * e - lambda1 * sw - lambda2 * s)
    return torque, s


def ismc_step(x: IsmcState, u: IsmcInputs, p: IsmcParameters) -> tuple[IsmcOutputs, IsmcState]:
    """Outputs at sample k and the state at k+1 (model §9 steps 3-5)."""
    Tc = p.Tc
    e = attitude_errors(x.phi_d_filter, x.theta_d_filter, u, p.derivative_mode, Tc, p.filter, p.yaw_feedforward)
    I_phi, I_theta, I_psi = ism_integrals(e, p) if (p.ism_init and not x.started) else (x.I_phi, x.I_theta, x.I_psi)
    d_phi, d_theta, d_psi = drifts(p, u)
    sw, width = p.switching, p.width
    u2, s_phi = axis_law(p.Ix, e.accel_d_phi, d_phi, e.e_phi, e.e_dot_phi, I_phi, p.phi, sw, width)
    u3, s_theta = axis_law(p.Iy, e.accel_d_theta, d_theta, e.e_theta, e.e_dot_theta, I_theta, p.theta, sw, width)
    u4, s_psi = axis_law(p.Iz, e.accel_d_psi, d_psi, e.e_psi, e.e_dot_psi, I_psi, p.psi, sw, width)
    outputs = IsmcOutputs(u2, u3, u4, s_phi, s_theta, s_psi, e.e_phi, e.e_theta, e.e_psi)
    nxt = IsmcState(I_phi + Tc * e.e_phi, I_theta + Tc * e.e_theta, I_psi + Tc * e.e_psi,
                    e.phi_d_filter, e.theta_d_filter, True)
    return outputs, nxt
