"""Incremental nonlinear dynamic inversion (INDI) attitude control (model §22).

Per axis, eq. (8) reads a'' = f(x) + tau / I. Over one sample f changes little, so the torque that gives the
angular acceleration nu is the one applied plus I (nu - a''): an increment on measurements, with no model of f
(drifts, gusts, a CG offset, an inertia error of the drift terms). Here both are measured and filtered alike:

    alpha[k] = F[(w[k] - w[k-1]) / Tc]            the angular acceleration from the measured rate (the gyro)
    t[k]     = F[tau_meas[k] / I]                  the torque the measured rotor speeds make (eq. 9, nominal b d l)
    u[k]     = t[k] + nu[k] - alpha[k],    nu = a_d'' - kP e - kD e'     (the outer law: linear on the attitude)

with F the same second-order low-pass (omega_a, zeta_a; `derivative_filter.discretise`), so that the two
estimates stay synchronous. The backward difference of a sampled rate is exactly the mean acceleration over the
last sample, which the plant's held rotor speeds produce: on the nominal plant alpha - t = F[disturbance / I],
the applied torque cancels, and the loop the outer law sees is the motor lag behind a double integrator. The
rotor speeds come through the sensor block with their own noise and delay; `sync` delays the acceleration by
as many samples as the rotor speeds lag the gyro.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from . import derivative_filter as dfilt
from .attitude_model import axis_model
from .ismc import attitude_errors
from .mixer import mix

#: the filter F of the acceleration and the torque: at 1/tau_m of the 20 ms motors, critically damped (model §22)
OMEGA_A = 50.0  # rad/s
ZETA_A = 1.0


class AxisIndiGains(NamedTuple):
    kP: float = 100.0  # 1/s^2, nu = a_d'' - kP e - kD e' (10 rad/s, critically damped: model §22)
    kD: float = 20.0  # 1/s


class IndiParameters(NamedTuple):
    Ix: float  # kg m^2, nominal inertias: the control effectiveness 1/I
    Iy: float
    Iz: float
    b: float  # N s^2, nominal rotor coefficients: measured speeds -> torques (eq. 9)
    d: float  # N m s^2
    l: float  # m
    phi: AxisIndiGains
    theta: AxisIndiGains
    psi: AxisIndiGains
    acceleration_filter: dfilt.FilterCoefficients  # F
    sync: int  # samples by which the acceleration estimate is delayed (the rotor speeds' extra delay)
    derivative_mode: int
    filter: dfilt.FilterCoefficients | None  # the desired angles' derivative estimator (model §8)
    yaw_feedforward: bool
    Tc: float


def indi_parameters(Ix: float = 7.5e-3, Iy: float = 7.5e-3, Iz: float = 1.3e-2, b: float = 3.13e-5,
                    d: float = 7.5e-7, l: float = 0.23,
                    gains: tuple[AxisIndiGains, AxisIndiGains, AxisIndiGains] = (AxisIndiGains(),) * 3,
                    omega_a: float = OMEGA_A, zeta_a: float = ZETA_A, sync: float = 0.0,
                    derivative_mode: int = dfilt.FILTER, omega_f: float = 100.0, zeta: float = 1.0,
                    yaw_feedforward: bool = True, Tc: float = 1e-3) -> IndiParameters:
    """The law's constants. Raises ValueError for inertias, rotor coefficients, omega_a, zeta_a or Tc <= 0, a
    sync delay [s] that is not a whole multiple of Tc, or an unknown derivative mode."""
    for name, value in (("Ix", Ix), ("Iy", Iy), ("Iz", Iz), ("b", b), ("d", d), ("l", l), ("Tc", Tc)):
        if not (value > 0.0 and math.isfinite(value)):
            raise ValueError(f"{name} must be > 0 (got {value!r})")
    n = round(sync / Tc)
    if not (sync >= 0.0 and abs(n * Tc - sync) <= 1e-9 * max(Tc, sync)):
        raise ValueError(f"the synchronisation delay {sync!r} s must be a whole multiple of Tc = {Tc!r} s")
    if derivative_mode not in dfilt.MODE_NAMES:
        raise ValueError(f"unknown derivative mode {derivative_mode!r}: use 0 zero, 1 filter, 2 diff, 3 inst")
    uses_filter = derivative_mode in (dfilt.FILTER, dfilt.FILTER_INSTANTANEOUS)
    return IndiParameters(Ix, Iy, Iz, b, d, l, *gains, dfilt.discretise(omega_a, zeta_a, Tc), int(n),
                          derivative_mode, dfilt.discretise(omega_f, zeta, Tc) if uses_filter else None,
                          yaw_feedforward, Tc)


class IndiInputs(NamedTuple):
    phi: float  # rad, measured attitude
    theta: float
    psi: float
    phi_dot: float  # rad/s, measured Euler-angle rates
    theta_dot: float
    psi_dot: float
    phi_d: float
    theta_d: float
    psi_d: float
    psi_d_dot: float
    psi_d_ddot: float
    Omega1: float  # rad/s, measured rotor speeds (held over the last step, through the sensors)
    Omega2: float
    Omega3: float
    Omega4: float


class Filtered(NamedTuple):
    """The state (x1, x2) of one filter F; x1 is its output."""

    x1: float = 0.0
    x2: float = 0.0


class AxisIndiState(NamedTuple):
    rate: float = 0.0  # rad/s, the measured rate of the last sample
    accelerations: tuple[float, ...] = ()  # rad/s^2, the last `sync` backward differences, oldest first
    acceleration: Filtered = Filtered()  # F of the backward differences
    torque: Filtered = Filtered()  # F of the measured torque / I


class IndiState(NamedTuple):
    phi: AxisIndiState = AxisIndiState()
    theta: AxisIndiState = AxisIndiState()
    psi: AxisIndiState = AxisIndiState()
    phi_d_filter: dfilt.DerivativeState = dfilt.DerivativeState()
    theta_d_filter: dfilt.DerivativeState = dfilt.DerivativeState()
    started: bool = False


class IndiOutputs(NamedTuple):
    u2: float  # N m
    u3: float
    u4: float
    e_phi: float  # rad
    e_theta: float
    e_psi: float
    accel_phi: float  # rad/s^2, the filtered angular accelerations alpha
    accel_theta: float
    accel_psi: float


def filter_step(x: Filtered, value: float, c: dfilt.FilterCoefficients) -> Filtered:
    """F's state after the sample `value`, held over the period (exact ZOH discretisation); its x1 is the output."""
    return Filtered(c.a11 * x.x1 + c.a12 * x.x2 + c.b1 * value, c.a21 * x.x1 + c.a22 * x.x2 + c.b2 * value)


def axis_increment(x: AxisIndiState, rate: float, torque: float, nu: float, c: dfilt.FilterCoefficients,
                   Tc: float) -> tuple[float, float, AxisIndiState]:
    """(u [rad/s^2], the filtered acceleration alpha, the next state) of one axis from the measured rate [rad/s],
    the measured torque per unit inertia [rad/s^2] and the outer law's nu [rad/s^2]; the acceleration filter
    takes the backward difference of `len(x.accelerations)` samples ago (the synchronisation delay)."""
    differences = x.accelerations + ((rate - x.rate) / Tc,)
    acceleration = filter_step(x.acceleration, differences[0], c)
    applied = filter_step(x.torque, torque, c)
    u = applied.x1 + nu - acceleration.x1
    return u, acceleration.x1, AxisIndiState(rate, differences[1:], acceleration, applied)


def initial_axis(rate: float, torque: float, sync: int) -> AxisIndiState:
    """At the first sample: no acceleration yet (the difference is 0) and the torque filter at the measured torque,
    so that a trimmed start stays trimmed."""
    return AxisIndiState(rate, (0.0,) * sync, Filtered(), Filtered(torque, 0.0))


def measured_torques(u: IndiInputs, p: IndiParameters) -> tuple[float, float, float]:
    """The torques per unit inertia [rad/s^2] the measured rotor speeds make (eq. 9, nominal b, d, l)."""
    _, u2, u3, u4 = mix((u.Omega1 * u.Omega1, u.Omega2 * u.Omega2, u.Omega3 * u.Omega3, u.Omega4 * u.Omega4),
                        p.b, p.d, p.l)
    return u2 / p.Ix, u3 / p.Iy, u4 / p.Iz


def indi_step(x: IndiState, u: IndiInputs, p: IndiParameters) -> tuple[IndiOutputs, IndiState]:
    """Outputs at sample k and the state at k+1."""
    torques = measured_torques(u, p)
    rates = (u.phi_dot, u.theta_dot, u.psi_dot)
    if x.started:
        axes = (x.phi, x.theta, x.psi)
    else:
        axes = tuple(initial_axis(w, t, p.sync) for w, t in zip(rates, torques))
    e = attitude_errors(x.phi_d_filter, x.theta_d_filter, u, p.derivative_mode, p.Tc, p.filter, p.yaw_feedforward)
    nus = (e.accel_d_phi - p.phi.kP * e.e_phi - p.phi.kD * e.e_dot_phi,
           e.accel_d_theta - p.theta.kP * e.e_theta - p.theta.kD * e.e_dot_theta,
           e.accel_d_psi - p.psi.kP * e.e_psi - p.psi.kD * e.e_dot_psi)
    c, Tc = p.acceleration_filter, p.Tc
    (u_phi, acc_phi, n_phi), (u_theta, acc_theta, n_theta), (u_psi, acc_psi, n_psi) = (
        axis_increment(s, w, t, nu, c, Tc) for s, w, t, nu in zip(axes, rates, torques, nus))
    out = IndiOutputs(p.Ix * u_phi, p.Iy * u_theta, p.Iz * u_psi, e.e_phi, e.e_theta, e.e_psi,
                      acc_phi, acc_theta, acc_psi)
    return out, IndiState(n_phi, n_theta, n_psi, e.phi_d_filter, e.theta_d_filter, True)


def outer_loop_matrix(gains: AxisIndiGains, tau_m: float, Tc: float) -> tuple[tuple[float, ...], ...]:
    """The closed loop the outer law designs, x[k+1] = (A - B [kP, kD, 0]) x for x = (a, w, m): the motor lag behind
    the double integrator (`lqg.axis_model`) under nu = -kP a - kD w, which is what the increment leaves on the
    nominal plant. Its eigenvalues are the design's poles."""
    m = axis_model(tau_m, Tc)
    k = (gains.kP, gains.kD, 0.0)
    return tuple(tuple(m.a[i][j] - m.b[i] * k[j] for j in range(3)) for i in range(3))
