"""Rotor mixer of eq. (9) (with FIX 3: u2, u3 are torques, l b (...)) and its clamped inverse.

Rotor layout (model §1): 1 front (+x), 2 right (-y), 3 rear (-x), 4 left (+y);
rotors 2 and 4 spin clockwise seen from above, 1 and 3 counter-clockwise.
"""

from __future__ import annotations

import math
from typing import NamedTuple

Quad = tuple[float, float, float, float]


class RotorCommand(NamedTuple):
    """What the rotors actually deliver for a commanded (u1, u2, u3, u4)."""

    u1: float  # N, realised total thrust
    u2: float  # N m, realised roll torque
    u3: float  # N m, realised pitch torque
    u4: float  # N m, realised yaw torque
    Omega1: float  # rad/s
    Omega2: float  # rad/s
    Omega3: float  # rad/s
    Omega4: float  # rad/s
    Omega_d: float  # rad/s, -O1 + O2 - O3 + O4 (eq. 10)


def mix(omega_sq: Quad, b: float, d: float, l: float) -> Quad:
    """Eq. (9): rotor speeds squared [rad^2/s^2] -> (u1 [N], u2, u3, u4 [N m])."""
    w1, w2, w3, w4 = omega_sq
    return (
        b * (w1 + w2 + w3 + w4),
        l * b * (w4 - w2),
        l * b * (w3 - w1),
        d * (-w1 + w2 - w3 + w4),
    )


def unmix(u1: float, u2: float, u3: float, u4: float, b: float, d: float, l: float) -> Quad:
    """Inverse of eq. (9): (u1, u2, u3, u4) -> rotor speeds squared, not clamped."""
    thrust = u1 / (4.0 * b)
    roll = u2 / (2.0 * l * b)
    pitch = u3 / (2.0 * l * b)
    yaw = u4 / (4.0 * d)
    return (thrust - pitch - yaw, thrust - roll + yaw, thrust + pitch - yaw, thrust + roll + yaw)


def realise(u1: float, u2: float, u3: float, u4: float, b: float, d: float, l: float, Omega_max: float) -> RotorCommand:
    """Clamp each rotor speed squared to [0, Omega_max^2] and return what the rotors deliver (model §5)."""
    limit = Omega_max * Omega_max
    w1, w2, w3, w4 = (min(max(w, 0.0), limit) for w in unmix(u1, u2, u3, u4, b, d, l))
    o1, o2, o3, o4 = math.sqrt(w1), math.sqrt(w2), math.sqrt(w3), math.sqrt(w4)
    r1, r2, r3, r4 = mix((w1, w2, w3, w4), b, d, l)
    return RotorCommand(r1, r2, r3, r4, o1, o2, o3, o4, -o1 + o2 - o3 + o4)


def from_speeds(o1: float, o2: float, o3: float, o4: float, b: float, d: float, l: float,
                Omega_max: float) -> RotorCommand:
    """What rotors at the given speeds [rad/s] deliver (eq. 9 with the true b, d, l), each speed clamped to
    [0, Omega_max] (model §14, plant input mode 1)."""
    o1, o2, o3, o4 = (min(max(o, 0.0), Omega_max) for o in (o1, o2, o3, o4))
    r1, r2, r3, r4 = mix((o1 * o1, o2 * o2, o3 * o3, o4 * o4), b, d, l)
    return RotorCommand(r1, r2, r3, r4, o1, o2, o3, o4, -o1 + o2 - o3 + o4)
