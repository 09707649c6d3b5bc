"""Super-twisting (STA) attitude control (model §16): the ISMC's surface and feed-forward with a continuous
second-order sliding-mode law in place of the switching term.

Per axis, with the surface s = e' + k1 e + k2 I of eq. (14) and the integral I = sum(Tc e):
    u = I_a [a_d'' - drift_a - k1 e' - k2 e + nu - lambda2 s],   nu = -alpha |s|^(1/2) sgn(s) + z,
    z[k+1] = z[k] - Tc beta sgn(s[k]),   z[0] = 0,
so that on eq. (8) s' = -alpha |s|^(1/2) sgn(s) + z - lambda2 s + Delta/I_a, with Delta the matched
disturbance torque. If |d/dt (Delta/I_a)| <= L, Levant's gains alpha = 1.5 sqrt(L), beta = 1.1 L (Moreno's
Lyapunov proof) bring s and s' to 0 in finite time; the control is continuous (the switching is integrated
into z). The discrete-time law settles in a band |s| = O(L Tc^2), where the torque varies by O(I L Tc) per
sample instead of sign's 2 I lambda1.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from . import derivative_filter as dfilt
from .ismc import IsmcInputs, IsmcParameters, attitude_errors, drifts, ism_integrals, ismc_parameters
from .parameters import AxisIsmcGains, QuadrotorParameters
from .switching import sign

#: Default bound L [rad/s^3] of |d/dt(Delta/I)| (model §16): the rate of
#: change of the matched disturbance per unit inertia that the realistic scenario produces.
DEFAULT_L = 10.0


#: Levant's factors: alpha = 1.5 sqrt(L), beta = 1.1 L
ALPHA_FACTOR = 1.5
BETA_FACTOR = 1.1


def levant_gains(L: float, alpha_factor: float = ALPHA_FACTOR, beta_factor: float = BETA_FACTOR) -> tuple[float, float]:
    """(alpha [rad^1/2/s^3/2], beta [rad/s^3]) = (alpha_factor sqrt(L), beta_factor L) for a bound L [rad/s^3].

    Raises ValueError for L <= 0 or a negative factor.
    """
    if not L > 0.0:
        raise ValueError(f"the disturbance-rate bound L must be > 0 rad/s^3 (got {L!r})")
    if not (alpha_factor >= 0.0 and beta_factor >= 0.0):
        raise ValueError(f"the gain factors must be >= 0 (got {alpha_factor!r}, {beta_factor!r})")
    return alpha_factor * math.sqrt(L), beta_factor * L


class AxisStaGains(NamedTuple):
    alpha: float  # rad^(1/2)/s^(3/2), gain of |s|^(1/2) sgn(s)
    beta: float  # rad/s^3, rate of the integral term z


_ALPHA, _BETA = levant_gains(DEFAULT_L)


class StaParameters(NamedTuple):
    law: IsmcParameters  # surfaces (k1, k2, lambda2; lambda1 and the switching function are unused), model
    phi: AxisStaGains
    theta: AxisStaGains
    psi: AxisStaGains


def sta_parameters(
    nominal: QuadrotorParameters = QuadrotorParameters(),
    surfaces: tuple[AxisIsmcGains, AxisIsmcGains, AxisIsmcGains] = (AxisIsmcGains(),) * 3,
    gains: tuple[AxisStaGains, AxisStaGains, AxisStaGains] = (AxisStaGains(_ALPHA, _BETA),) * 3,
    derivative_mode: int = dfilt.FILTER, omega_f: float = 100.0, zeta: float = 1.0,
    yaw_feedforward: bool = True, Tc: float = 1e-3, gyro: int = 0, ism_init: bool = False,
) -> StaParameters:
    """Raises ValueError for gains < 0, or what ismc_parameters refuses."""
    for axis, g in zip(("phi", "theta", "psi"), gains):
        if not (g.alpha >= 0.0 and g.beta >= 0.0):
            raise ValueError(f"{axis}: the super-twisting gains must be >= 0 (got alpha {g.alpha!r}, beta {g.beta!r})")
    law = ismc_parameters(nominal, *surfaces, switching=0, width=0.0, derivative_mode=derivative_mode,
                          omega_f=omega_f, zeta=zeta, yaw_feedforward=yaw_feedforward, Tc=Tc, gyro=gyro,
                          ism_init=ism_init)
    return StaParameters(law, *gains)


class StaState(NamedTuple):
    I_phi: float = 0.0  # rad s, integrals of the attitude errors
    I_theta: float = 0.0
    I_psi: float = 0.0
    z_phi: float = 0.0  # rad/s^2, the super-twisting integral terms
    z_theta: float = 0.0
    z_psi: float = 0.0
    phi_d_filter: dfilt.DerivativeState = dfilt.DerivativeState()
    theta_d_filter: dfilt.DerivativeState = dfilt.DerivativeState()
    started: bool = False


class StaOutputs(NamedTuple):
    u2: float  # N m
    u3: float
    u4: float
    s_phi: float  # rad/s
    s_theta: float
    s_psi: float
    e_phi: float  # rad
    e_theta: float
    e_psi: float
    z_phi: float  # rad/s^2, the integral terms in use at this sample
    z_theta: float
    z_psi: float


def sta_axis(inertia: float, accel_d: float, drift: float, e: float, e_dot: float, integral: float, z: float,
             surface: AxisIsmcGains, gains: AxisStaGains, Tc: float) -> tuple[float, float, float]:
    """(torque [N m], s [rad/s], z at the next sample [rad/s^2]) of one axis."""
    s = e_dot + surface.k1 * e + surface.k2 * integral
    sgn = sign(s)
    nu = -gains.alpha * math.sqrt(abs(s)) * sgn + z
    torque = inertia * (accel_d - drift - surface.k1 * e_dot - surface.k2 * e + nu - surface.lambda2 * s)
    return torque, s, z - Tc * gains.beta * sgn


def sta_step(x: StaState, u: IsmcInputs, p: StaParameters) -> tuple[StaOutputs, StaState]:
    """Outputs at sample k and the state at k+1."""
    q = p.law
    Tc = q.Tc
    e = attitude_errors(x.phi_d_filter, x.theta_d_filter, u, q.derivative_mode, Tc, q.filter, q.yaw_feedforward)
    I_phi, I_theta, I_psi = ism_integrals(e, q) if (q.ism_init and not x.started) else (x.I_phi, x.I_theta, x.I_psi)
    d_phi, d_theta, d_psi = drifts(q, u)
    u2, s_phi, z_phi = sta_axis(q.Ix, e.accel_d_phi, d_phi, e.e_phi, e.e_dot_phi, I_phi, x.z_phi, q.phi, p.phi, Tc)
    u3, s_theta, z_theta = sta_axis(q.Iy, e.accel_d_theta, d_theta, e.e_theta, e.e_dot_theta, I_theta, x.z_theta,
                                    q.theta, p.theta, Tc)
    u4, s_psi, z_psi = sta_axis(q.Iz, e.accel_d_psi, d_psi, e.e_psi, e.e_dot_psi, I_psi, x.z_psi, q.psi, p.psi, Tc)
    out = StaOutputs(u2, u3, u4, s_phi, s_theta, s_psi, e.e_phi, e.e_theta, e.e_psi, x.z_phi, x.z_theta, x.z_psi)
    nxt = StaState(I_phi + Tc * e.e_phi, I_theta + Tc * e.e_theta, I_psi + Tc * e.e_psi, z_phi, z_theta, z_psi,
                   e.phi_d_filter, e.theta_d_filter, True)
    return out, nxt
