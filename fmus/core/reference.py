"""The reference helix of model §10, with analytic derivatives, and its smoother option of model §17.

    u = t/Tr;  p(t) = w Tr (2.5u^4 - 3u^5 + u^6) for t < Tr,  p(t) = w (t - Tr/2) after
    x_d = R sin p,  y_d = R (1 - cos p),  z_d = H S(t/Tz) + vc p / w,  psi_d = (Psi/2)(1 - cos(w_psi t))
    S(u) = 10u^3 - 15u^4 + 6u^5 on [0, 1] (clamped), so p' = w S(t/Tr).

smoothness = 4 (model §17) replaces S by S4(u) = 126u^5 - 420u^6 + 540u^7 - 315u^8 + 70u^9, whose first four
derivatives vanish at 0 and 1, in z and in the phase ramp, p = w Tr (21u^6 - 60u^7 + 67.5u^8 - 35u^9 + 7u^10)
(p' = w S4(t/Tr), p(Tr) = w Tr/2 as before), and runs the yaw on the ramped time tau = p/w:
psi_d = (Psi/2)(1 - cos(w_psi tau)). With S the desired yaw starts with psi_d'' = Psi w_psi^2 / 2 from rest;
on tau every desired signal leaves rest with its derivatives up to the snap at zero (model §17).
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


#: smoothness codes: the order of the highest derivative that stays continuous (2: model §10, 4: model §17)
SMOOTHNESS = (2, 4)


def smoothstep4(u: float) -> tuple[float, float, float]:
    """S4(u) = 126u^5 - 420u^6 + 540u^7 - 315u^8 + 70u^9 clamped to [0, 1], and its first two derivatives.

    S4'(u) = 630 u^4 (1 - u)^4: the derivatives of orders 1 to 4 vanish at u = 0 and u = 1.
    """
    if u <= 0.0:
        return 0.0, 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0, 0.0
    v = 1.0 - u
    u4, v3 = u ** 4, v ** 3
    S = u4 * u * (126.0 + u * (-420.0 + u * (540.0 + u * (-315.0 + 70.0 * u))))
    return S, 630.0 * u4 * v3 * v, 2520.0 * u ** 3 * v3 * (1.0 - 2.0 * u)


def ramp4(u: float) -> float:
    """The integral of S4 from 0 to u (u in [0, 1]): 21u^6 - 60u^7 + 67.5u^8 - 35u^9 + 7u^10; 1/2 at u = 1."""
    return u ** 6 * (21.0 + u * (-60.0 + u * (67.5 + u * (-35.0 + 7.0 * u))))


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


def phase4(t: float, omega: float, Tr: float) -> tuple[float, float, float]:
    """The phase of smoothness 4 and its first two time derivatives: p' = omega S4(t/Tr)."""
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t >= Tr:
        return omega * (t - 0.5 * Tr), omega, 0.0
    u = t / Tr
    S, dS, _ = smoothstep4(u)
    return omega * Tr * ramp4(u), omega * S, omega * dS / Tr


def helix(t: float, h: HelixParameters = HelixParameters()) -> ReferenceSample:
    """Desired position, velocity, acceleration and yaw (with derivatives) at time t [s].

    h.smoothness 2 is model §10 (the default, for reproduction); 4 is model §17 (continuous up to the snap).
    Raises ValueError for any other smoothness.
    """
    if h.smoothness == 4:
        return _helix4(t, h)
    if h.smoothness != 2:
        raise ValueError(f"smoothness must be 2 (model §10) or 4 (model §17), got {h.smoothness!r}")
    p, dp, ddp = phase(t, h.omega, h.Tr)
    Sz, dSz, ddSz = smoothstep(t / h.Tz)
    wy = h.omega_psi
    half = 0.5 * h.Psi
    return _on_path(h, p, dp, ddp, Sz, dSz, ddSz, half * (1.0 - math.cos(wy * t)), half * wy * math.sin(wy * t),
                    half * wy * wy * math.cos(wy * t))


def _helix4(t: float, h: HelixParameters) -> ReferenceSample:
    p, dp, ddp = phase4(t, h.omega, h.Tr)
    Sz, dSz, ddSz = smoothstep4(t / h.Tz)
    # yaw on the ramped time tau = p / omega (tau' = S4(t/Tr)): it leaves rest as smoothly as the path
    tau, dtau, ddtau = p / h.omega, dp / h.omega, ddp / h.omega
    wy = h.omega_psi
    half = 0.5 * h.Psi
    sy, cy = math.sin(wy * tau), math.cos(wy * tau)
    return _on_path(h, p, dp, ddp, Sz, dSz, ddSz, half * (1.0 - cy), half * wy * sy * dtau,
                    half * wy * (wy * cy * dtau * dtau + sy * ddtau))


def _on_path(h: HelixParameters, p: float, dp: float, ddp: float, Sz: float, dSz: float, ddSz: float,
             psi: float, psi_dot: float, psi_ddot: float) -> ReferenceSample:
    """The helix's sample from its phase p (and its derivatives), the climb's smooth step Sz (and its
    derivatives in t/Tz) and the yaw: the geometry both smoothness orders share."""
    sp, cp = math.sin(p), math.cos(p)
    climb = h.vc / h.omega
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
        psi=psi,
        psi_dot=psi_dot,
        psi_ddot=psi_ddot,
    )
