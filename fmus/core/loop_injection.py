"""The sinusoid a loop-gain measurement adds at the actuator (model §18): u_applied = u_c + d sin(w t_k).

Between the attitude controller and the allocator, on one axis's torque, from `start` on, sampled at t_k and
held over each period like every command. `orchestrator/studies/injection.py` adds the same sinusoid in its
FMI-free loop; the LoopInjection block adds it in a co-simulation, so that the loop gain
L = -U_c / U_applied of any controller can be measured without knowing its equations.
"""

from __future__ import annotations

import math
from typing import NamedTuple

#: the axes by code: 0 none (the block passes the torques through), 1 roll (u2), 2 pitch (u3), 3 yaw (u4)
AXES = {0: "none", 1: "roll", 2: "pitch", 3: "yaw"}


class InjectionParameters(NamedTuple):
    axis: int  # 0 none, 1 roll, 2 pitch, 3 yaw
    amplitude_Nm: float  # d
    omega_rad_s: float  # w
    start_s: float  # no injection before this time


def injection_parameters(axis: int = 0, amplitude_Nm: float = 0.0, omega_rad_s: float = 10.0,
                         start_s: float = 0.0) -> InjectionParameters:
    """Raises ValueError for an unknown axis, a negative or non-finite amplitude, or a frequency <= 0."""
    if axis not in AXES:
        raise ValueError(f"axis must be one of {', '.join(f'{k} ({v})' for k, v in AXES.items())} (got {axis!r})")
    if not (amplitude_Nm >= 0.0 and math.isfinite(amplitude_Nm)):
        raise ValueError(f"the amplitude must be >= 0 N m (got {amplitude_Nm!r})")
    if not (omega_rad_s > 0.0 and math.isfinite(omega_rad_s)):
        raise ValueError(f"the frequency must be > 0 rad/s (got {omega_rad_s!r})")
    return InjectionParameters(axis, amplitude_Nm, omega_rad_s, start_s)


def injected(u2: float, u3: float, u4: float, t: float, p: InjectionParameters) -> tuple[float, float, float, float]:
    """(u2, u3, u4) applied at the sample instant t [s], and the injected torque d sin(w t) [N m] (0 on no axis or
    before the start)."""
    d = p.amplitude_Nm * math.sin(p.omega_rad_s * t) if p.axis and t >= p.start_s else 0.0
    if p.axis == 1:
        return u2 + d, u3, u4, d
    if p.axis == 2:
        return u2, u3 + d, u4, d
    if p.axis == 3:
        return u2, u3, u4 + d, d
    return u2, u3, u4, 0.0
