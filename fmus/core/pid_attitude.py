"""A conventional attitude controller to swap in for the ISMC: computed-torque PID without switching.

Per axis a: u = I_a [a_d'' - kP e - kD e' - kI sum(Tc e)], e = a - a_d. It uses the same desired-angle
derivative estimator as the ISMC (SPEC §8) and, unlike it, no model of the gyroscopic and
cross-coupling terms and no Omega_d input: the difference a user sees when swapping the blocks.
"""

from __future__ import annotations

from typing import NamedTuple

from . import derivative_filter as dfilt
from .ismc import wrap_angle


class AxisPidGains(NamedTuple):
    kP: float = 36.0  # 1/s^2 (natural frequency 6 rad/s)
    kD: float = 12.0  # 1/s (critically damped with kP = 36)
    kI: float = 0.0  # 1/s^3


class PidParameters(NamedTuple):
    Ix: float
    Iy: float
    Iz: float
    phi: AxisPidGains
    theta: AxisPidGains
    psi: AxisPidGains
    derivative_mode: int
    filter: dfilt.FilterCoefficients | None
    yaw_feedforward: bool
    Tc: float


def pid_parameters(Ix: float = 7.5e-3, Iy: float = 7.5e-3, Iz: float = 1.3e-2,
                   phi: AxisPidGains = AxisPidGains(), theta: AxisPidGains = AxisPidGains(),
                   psi: AxisPidGains = AxisPidGains(), derivative_mode: int = dfilt.FILTER,
                   omega_f: float = 100.0, zeta: float = 1.0, yaw_feedforward: bool = True,
                   Tc: float = 1e-3) -> PidParameters:
    if not (Ix > 0 and Iy > 0 and Iz > 0 and Tc > 0):
        raise ValueError("inertias and Tc must be > 0")
    if derivative_mode not in dfilt.MODE_NAMES:
        raise ValueError(f"unknown derivative mode {derivative_mode!r}: use 0 zero, 1 filter, 2 diff, 3 inst")
    uses_filter = derivative_mode in (dfilt.FILTER, dfilt.FILTER_INSTANTANEOUS)
    return PidParameters(Ix, Iy, Iz, phi, theta, psi, derivative_mode,
                         dfilt.discretise(omega_f, zeta, Tc) if uses_filter else None, yaw_feedforward, Tc)


class PidInputs(NamedTuple):
    phi: float
    theta: float
    psi: float
    phi_dot: float
    theta_dot: float
    psi_dot: float
    phi_d: float
    theta_d: float
    psi_d: float
    psi_d_dot: float
    psi_d_ddot: float


class PidState(NamedTuple):
    I_phi: float = 0.0
    I_theta: float = 0.0
    I_psi: float = 0.0
    phi_d_filter: dfilt.DerivativeState = dfilt.DerivativeState()
    theta_d_filter: dfilt.DerivativeState = dfilt.DerivativeState()


class PidOutputs(NamedTuple):
    u2: float
    u3: float
    u4: float
    e_phi: float
    e_theta: float
    e_psi: float


def _axis(inertia: float, accel_d: float, e: float, e_dot: float, integral: float, g: AxisPidGains) -> float:
    return inertia * (accel_d - g.kP * e - g.kD * e_dot - g.kI * integral)


def pid_step(x: PidState, u: PidInputs, p: PidParameters) -> tuple[PidOutputs, PidState]:
    roll_d = dfilt.estimate(p.derivative_mode, x.phi_d_filter, u.phi_d, p.Tc, p.filter)
    pitch_d = dfilt.estimate(p.derivative_mode, x.theta_d_filter, u.theta_d, p.Tc, p.filter)
    yaw_rate, yaw_acc = (u.psi_d_dot, u.psi_d_ddot) if p.yaw_feedforward else (0.0, 0.0)
    e_phi, e_theta, e_psi = u.phi - u.phi_d, u.theta - u.theta_d, wrap_angle(u.psi - u.psi_d)
    out = PidOutputs(
        _axis(p.Ix, roll_d.acceleration, e_phi, u.phi_dot - roll_d.rate, x.I_phi, p.phi),
        _axis(p.Iy, pitch_d.acceleration, e_theta, u.theta_dot - pitch_d.rate, x.I_theta, p.theta),
        _axis(p.Iz, yaw_acc, e_psi, u.psi_dot - yaw_rate, x.I_psi, p.psi),
        e_phi, e_theta, e_psi)
    Tc = p.Tc
    return out, PidState(x.I_phi + Tc * e_phi, x.I_theta + Tc * e_theta, x.I_psi + Tc * e_psi,
                         roll_d.next_state, pitch_d.next_state)
