"""The reference helix of SPEC §10, with analytic derivatives.

    u = t/Tr;  p(t) = w Tr (2.5u^4 - 3u^5 + u^6) for t < Tr,  p(t) = w (t - Tr/2) after
    x_d = R sin p,  y_d = R (1 - cos p),  z_d = H S(t/Tz) + vc p / w,  psi_d = (Psi/2)(1 - cos(w_psi t))
    S(u) = 10u^3 - 15u^4 + 6u^5 on [0, 1] (clamped), so p' = w S(t/Tr).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .parameters import HelixParameters


class ReferenceSample(NamedTuple):
    x: float  # m
    y: float
    z: float
    vx: float  # m/s
    vy: float
    vz: float
    ax: float  # m/s^2
    ay: float
    az: float
    psi: float  # rad
    psi_dot: float  # rad/s
    psi_ddot: float  # rad/s^2


def smoothstep(u: float) -> tuple[float, float, float]:
    """S(u) = 10u^3 - 15u^4 + 6u^5 clamped to [0, 1], and its first two derivatives in u."""
    if u <= 0.0:
        return 0.0, 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0, 0.0
    u2 = u * u
    return u2 * u * (10.0 - 15.0 * u + 6.0 * u2), 30.0 * u2 * (1.0 - u) ** 2, 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)


def phase(t: float, omega: float, Tr: float) -> tuple[float, float, float]:
    """Phase p(t) [rad] and its first two time derivatives, with the smooth ramp of duration Tr."""
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t >= Tr:
        return omega * (t - 0.5 * Tr), omega, 0.0
    u = t / Tr
    u4 = u ** 4
    S, dS, _ = smoothstep(u)
    return omega * Tr * u4 * (2.5 - 3.0 * u + u * u), omega * S, omega * dS / Tr


def helix(t: float, h: HelixParameters = HelixParameters()) -> ReferenceSample:
    """Desired position, velocity, acceleration and yaw (with derivatives) at time t [s]."""
    p, dp, ddp = phase(t, h.omega, h.Tr)
    sp, cp = math.sin(p), math.cos(p)
    Sz, dSz, ddSz = smoothstep(t / h.Tz)
    climb = h.vc / h.omega
    wy = h.omega_psi
    half = 0.5 * h.Psi
    return ReferenceSample(
        x=h.R * sp,
        y=h.R * (1.0 - cp),
        z=h.H * Sz + climb * p,
        vx=h.R * cp * dp,
        vy=h.R * sp * dp,
        vz=h.H * dSz / h.Tz + climb * dp,
        ax=h.R * (cp * ddp - sp * dp * dp),
        ay=h.R * (sp * ddp + cp * dp * dp),
        az=h.H * ddSz / (h.Tz * h.Tz) + climb * ddp,
        psi=half * (1.0 - math.cos(wy * t)),
        psi_dot=half * wy * math.sin(wy * t),
        psi_ddot=half * wy * wy * math.cos(wy * t),
    )
