"""Integral sliding-mode attitude control, eq. (12)-(17) with FIX 2, 4, 5 (SPEC §6).

Per axis a in (phi, theta, psi), with e = a - a_d and the integral I = sum(Tc e):
    s = e' + k1 e + k2 I                                    (eq. 14)
    s' = -lambda1 sw(s) - lambda2 s                         (eq. 16, the reaching law)
    u = I_a [a_d'' - drift_a - k1 e' - k2 e - lambda1 sw(s) - lambda2 s]
with the drifts of eq. (8): a1 theta' psi' + a2 theta' Omega_d (roll), a3 phi' psi' - a4 phi' Omega_d
(pitch) and a5 phi' theta' (yaw). The controller is a discrete-time system sampled every Tc:
ismc_step returns the outputs y[k] and the next state x[k+1] from x[k] and the inputs u[k].
"""

from __future__ import annotations

import math
from typing import NamedTuple

from . import derivative_filter as dfilt
from .parameters import AxisIsmcGains, QuadrotorParameters
from .switching import FUNCTIONS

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


def ismc_parameters(
    nominal: QuadrotorParameters = QuadrotorParameters(),
    phi: AxisIsmcGains = AxisIsmcGains(),
    theta: AxisIsmcGains = AxisIsmcGains(),
    psi: AxisIsmcGains = AxisIsmcGains(),
    switching: int = 1,
    width: float = 0.01,
    derivative_mode: int = dfilt.FILTER,
    omega_f: float = 100.0,
    zeta: float = 1.0,
    yaw_feedforward: bool = True,
    Tc: float = 1e-3,
    gyro: int = 0,
) -> IsmcParameters:
    """Derive the law's constants; gyro = 1 reproduces the printed (+a4) sign in u3."""
    if switching not in FUNCTIONS:
        raise ValueError(f"unknown switching function code {switching!r}: use 0 sign, 1 sat, 2 quasi, 3 tanh, 4 erf")
    if switching != 0 and not width > 0.0:
        raise ValueError(f"the boundary-layer width must be > 0 (got {width})")
    if not Tc > 0.0:
        raise ValueError(f"the sample period Tc must be > 0 (got {Tc})")
    if derivative_mode not in dfilt.MODE_NAMES:
        raise ValueError(f"unknown derivative mode {derivative_mode!r}: use 0 zero, 1 filter, 2 diff, 3 inst")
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
        yaw_feedforward=yaw_feedforward, Tc=Tc,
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


def axis_law(inertia: float, accel_d: float, drift: float, e: float, e_dot: float, integral: float,
             gains: AxisIsmcGains, switching: int, width: float) -> tuple[float, float]:
    """(torque [N m], s [rad/s]) of one axis: the unique torque that imposes the reaching law on (8)."""
    s = e_dot + gains.k1 * e + gains.k2 * integral
    sw = FUNCTIONS[switching](s, width)
    torque = inertia * (accel_d - drift - gains.k1 * e_dot - gains.k2 * e - gains.lambda1 * sw - gains.lambda2 * s)
    return torque, s


def ismc_step(x: IsmcState, u: IsmcInputs, p: IsmcParameters) -> tuple[IsmcOutputs, IsmcState]:
    """Outputs at sample k and the state at k+1 (SPEC §9 steps 3-5)."""
    mode, Tc = p.derivative_mode, p.Tc
    roll_d = dfilt.estimate(mode, x.phi_d_filter, u.phi_d, Tc, p.filter)
    pitch_d = dfilt.estimate(mode, x.theta_d_filter, u.theta_d, Tc, p.filter)
    if p.yaw_feedforward:
        psi_d_dot, psi_d_ddot = u.psi_d_dot, u.psi_d_ddot
    else:
        psi_d_dot = psi_d_ddot = 0.0

    e_phi = u.phi - u.phi_d
    e_theta = u.theta - u.theta_d
    e_psi = wrap_angle(u.psi - u.psi_d)
    sw, width = p.switching, p.width
    u2, s_phi = axis_law(p.Ix, roll_d.acceleration, p.a1 * u.theta_dot * u.psi_dot + p.a2 * u.theta_dot * u.Omega_d,
                         e_phi, u.phi_dot - roll_d.rate, x.I_phi, p.phi, sw, width)
    u3, s_theta = axis_law(p.Iy, pitch_d.acceleration, p.a3 * u.phi_dot * u.psi_dot - p.a4 * u.phi_dot * u.Omega_d,
                           e_theta, u.theta_dot - pitch_d.rate, x.I_theta, p.theta, sw, width)
    u4, s_psi = axis_law(p.Iz, psi_d_ddot, p.a5 * u.phi_dot * u.theta_dot,
                         e_psi, u.psi_dot - psi_d_dot, x.I_psi, p.psi, sw, width)
    outputs = IsmcOutputs(u2, u3, u4, s_phi, s_theta, s_psi, e_phi, e_theta, e_psi)
    nxt = IsmcState(x.I_phi + Tc * e_phi, x.I_theta + Tc * e_theta, x.I_psi + Tc * e_psi,
                    roll_d.next_state, pitch_d.next_state)
    return outputs, nxt
