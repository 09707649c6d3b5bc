"""Control allocation on the controller side (model §14): (u1..u4) -> commanded rotor speeds, with the
controller's nominal b, d, l and a saturation that keeps the thrust and scales the torques.

Unsaturated it is the inverse of eq. (9) (`mixer.unmix`). Otherwise, with T = u1/(4b) and the torque part
tau_i of each rotor's Omega_i^2 = T + tau_i, thrust priority scales the torques by the largest
alpha in [0, 1] with 0 <= T + alpha tau_i <= Omega_max^2 for every rotor. Each constraint is linear in alpha
and holds at alpha = 0 when 0 <= T <= Omega_max^2, so the feasible alphas are the interval [0, alpha*] with
alpha* = min over the rotors of (Omega_max^2 - T)/tau_i (tau_i > 0) and T/(-tau_i) (tau_i < 0): a closed
form, no search. If T itself is outside [0, Omega_max^2] (no alpha helps), u1 is clamped first and alpha is
computed for the clamped thrust. Attitude priority (option) keeps the torques and moves the thrust instead.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .mixer import mix, unmix

THRUST_PRIORITY = 0
ATTITUDE_PRIORITY = 1
PRIORITIES = {THRUST_PRIORITY: "thrust", ATTITUDE_PRIORITY: "attitude"}


class Allocation(NamedTuple):
    Omega1: float  # rad/s, commanded rotor speeds
    Omega2: float
    Omega3: float
    Omega4: float
    alpha: float  # scale applied to the torques (1 = unsaturated)
    u1: float  # N, the thrust and torques the command gives with the nominal coefficients
    u2: float  # N m
    u3: float
    u4: float


def torque_scale(thrust: float, torque_parts: tuple[float, float, float, float], limit: float) -> float:
    """The largest alpha in [0, 1] with 0 <= thrust + alpha tau_i <= limit for all i (thrust in [0, limit])."""
    alpha = 1.0
    for tau in torque_parts:
        if tau > 0.0:
            alpha = min(alpha, (limit - thrust) / tau)
        elif tau < 0.0:
            alpha = min(alpha, thrust / -tau)
    return max(0.0, alpha)


def allocate(u1: float, u2: float, u3: float, u4: float, b: float, d: float, l: float, Omega_max: float,
             priority: int = THRUST_PRIORITY) -> Allocation:
    """Rotor speed commands for (u1 [N], u2, u3, u4 [N m]) with nominal b [N s^2], d [N m s^2], l [m].

    Raises ValueError for an unknown priority.
    """
    limit = Omega_max * Omega_max
    w = unmix(u1, u2, u3, u4, b, d, l)
    if all(0.0 <= wi <= limit for wi in w):  # the usual case: exactly the inverse of eq. (9)
        alpha = 1.0
    else:
        thrust = u1 / (4.0 * b)
        parts = unmix(0.0, u2, u3, u4, b, d, l)  # the torque part of each rotor's Omega^2
        if priority == THRUST_PRIORITY:
            thrust = min(max(thrust, 0.0), limit)
            alpha = torque_scale(thrust, parts, limit)
        elif priority == ATTITUDE_PRIORITY:
            lo, hi = min(parts), max(parts)
            spread = hi - lo
            alpha = 1.0 if spread <= limit else limit / spread
            # the thrust nearest the command that keeps every rotor inside: T in [-alpha lo, limit - alpha hi]
            thrust = min(max(thrust, -alpha * lo), limit - alpha * hi)
        else:
            raise ValueError(f"unknown allocation priority {priority!r}: use 0 thrust or 1 attitude")
        w = tuple(min(max(thrust + alpha * tau, 0.0), limit) for tau in parts)  # the clamp only removes round-off
    r = mix(w, b, d, l)
    return Allocation(math.sqrt(w[0]), math.sqrt(w[1]), math.sqrt(w[2]), math.sqrt(w[3]), alpha, *r)
