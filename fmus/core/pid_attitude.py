"""A conventional attitude controller to swap in for the ISMC: computed-torque PID without switching.

Per axis a: u = I_a [a_d'' - kP e - kD e' - kI sum(Tc e)], e = a - a_d. It uses the same desired-angle
derivative estimator as the ISMC (model §8) and, by default, no model of the gyroscopic and cross-coupling
terms: the difference a user sees when swapping the blocks. With `drift_ff` it also cancels them as the ISMC
does (from its Omega_d input), and with the gains of `matched_gains` it is then exactly the ISMC's law inside
the boundary layer (model §16, §18): the fair linear baseline.
"""

from __future__ import annotations

from typing import NamedTuple

import math

from . import derivative_filter as dfilt
from . import switching as sw
from .ismc import IsmcParameters, attitude_errors, drifts, ismc_parameters
from .parameters import AxisIsmcGains, QuadrotorParameters


class AxisPidGains(NamedTuple):
    kP: float = 36.0  # 1/s^2 (natural frequency 6 rad/s)
    kD: float = 12.0  # 1/s (critically damped with kP = 36)
    kI: float = 0.0  # 1/s^3


def linear_layer_slope(switching: int | str, width: float) -> float:
    """c/w: the slope at s = 0 of a smooth switching function (c = 1 for sat, quasi, tanh; 2/sqrt(pi) for erf),
    given by its code or its name.

    Raises ValueError for sign (no linear layer), an unknown function or a width <= 0.
    """
    if isinstance(switching, str):
        switching = sw.code_of(switching)
    if switching == sw.SIGN:
        raise ValueError("sign has no boundary layer: there is no linear law to match")
    if switching not in sw.FUNCTIONS:
        raise ValueError(f"unknown switching function code {switching!r}")
    if not width > 0.0:
        raise ValueError(f"the boundary-layer width must be > 0 (got {width})")
    c = 2.0 / math.sqrt(math.pi) if switching == sw.ERF else 1.0
    return c / width


def matched_gains(g: AxisIsmcGains, switching: int = sw.SAT, width: float = 0.01) -> AxisPidGains:
    """The PID gains of the ISMC's law inside its boundary layer (model §16, §18), per unit inertia.

    With sw(s) = (c/w) s the ISMC is u = I[ff - k1 e' - k2 e - lambda s], lambda = lambda2 + lambda1 c/w and
    s = e' + k1 e + k2 int(e): kD = k1 + lambda [1/s], kP = k2 + lambda k1 [1/s^2], kI = lambda k2 [1/s^3].
    """
    return lambda_gains(g, g.lambda2 + g.lambda1 * linear_layer_slope(switching, width))


def lambda_gains(g: AxisIsmcGains, lam: float) -> AxisPidGains:
    """The PID of the ISMC's surface (k1, k2 of `g`) at the gain lam [1/s] (model §16): kD = k1 + lam,
    kP = k2 + lam k1, kI = lam k2, whose closed loop on the double integrator has the poles -lam and the roots of
    s^2 + k1 s + k2. The PID family over lambda (model §16) is this at several lam. Raises ValueError for lam <= 0."""
    if not (lam > 0.0 and math.isfinite(lam)):
        raise ValueError(f"the gain lambda must be > 0 1/s (got {lam!r})")
    return AxisPidGains(kP=g.k2 + lam * g.k1, kD=g.k1 + lam, kI=lam * g.k2)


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
    #: the ISMC's law constants when the drifts are cancelled (drift_ff), else None
    drift_model: IsmcParameters | None = None


def pid_parameters(Ix: float = 7.5e-3, Iy: float = 7.5e-3, Iz: float = 1.3e-2,
                   phi: AxisPidGains = AxisPidGains(), theta: AxisPidGains = AxisPidGains(),
                   psi: AxisPidGains = AxisPidGains(), derivative_mode: int = dfilt.FILTER,
                   omega_f: float = 100.0, zeta: float = 1.0, yaw_feedforward: bool = True,
                   Tc: float = 1e-3, drift_ff: bool = False, Jr: float = 6e-5, gyro: int = 0) -> PidParameters:
    """Raises ValueError for inertias or Tc <= 0 or an unknown derivative mode."""
    if not (Ix > 0 and Iy > 0 and Iz > 0 and Tc > 0):
        raise ValueError("inertias and Tc must be > 0")
    if derivative_mode not in dfilt.MODE_NAMES:
        raise ValueError(f"unknown derivative mode {derivative_mode!r}: use 0 zero, 1 filter, 2 diff, 3 inst")
    uses_filter = derivative_mode in (dfilt.FILTER, dfilt.FILTER_INSTANTANEOUS)
    drift_model = ismc_parameters(QuadrotorParameters(Ix=Ix, Iy=Iy, Iz=Iz, Jr=Jr), derivative_mode=dfilt.ZERO,
                                  Tc=Tc, gyro=gyro) if drift_ff else None
    return PidParameters(Ix, Iy, Iz, phi, theta, psi, derivative_mode,
                         dfilt.discretise(omega_f, zeta, Tc) if uses_filter else None, yaw_feedforward, Tc,
                         drift_model)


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
    Omega_d: float = 0.0  # rad/s, read only with drift_ff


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
    e = attitude_errors(x.phi_d_filter, x.theta_d_filter, u, p.derivative_mode, p.Tc, p.filter, p.yaw_feedforward)
    acc_phi, acc_theta, acc_psi = e.accel_d_phi, e.accel_d_theta, e.accel_d_psi
    if p.drift_model is not None:  # cancel the drifts as the ISMC does: u = I[a_d'' - drift - ...]
        d_phi, d_theta, d_psi = drifts(p.drift_model, u)
        acc_phi, acc_theta, acc_psi = acc_phi - d_phi, acc_theta - d_theta, acc_psi - d_psi
    out = PidOutputs(
        _axis(p.Ix, acc_phi, e.e_phi, e.e_dot_phi, x.I_phi, p.phi),
        _axis(p.Iy, acc_theta, e.e_theta, e.e_dot_theta, x.I_theta, p.theta),
        _axis(p.Iz, acc_psi, e.e_psi, e.e_dot_psi, x.I_psi, p.psi),
        e.e_phi, e.e_theta, e.e_psi)
    Tc = p.Tc
    return out, PidState(x.I_phi + Tc * e.e_phi, x.I_theta + Tc * e.e_theta, x.I_psi + Tc * e.e_psi,
                         e.phi_d_filter, e.theta_d_filter)
