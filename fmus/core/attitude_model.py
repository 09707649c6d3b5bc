"""The attitude of one axis as the linear designs see it (model §21, §22): per unit inertia, the double integrator
a'' = m behind the first-order motor lag tau_m m' = u - m (each rotor's lag, linearised about hover, is the lag of
the torque it makes; model §18), sampled with a zero-order hold at Tc and discretised exactly.
"""

from __future__ import annotations

import math
from typing import NamedTuple


class AxisModel(NamedTuple):
    """x[k+1] = A x[k] + B u[k] for x = (a, w, m): the exact ZOH discretisation at Tc."""

    a: tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
    b: tuple[float, float, float]


def axis_model(tau_m: float, Tc: float) -> AxisModel:
    """The exact discretisation of the double integrator behind a first-order motor lag tau_m [s] at Tc [s].

    With e = exp(-Tc/tau_m), q = 1 - e: m+ = e m + q u, w+ = w + tau_m q m + (Tc - tau_m q) u,
    a+ = a + Tc w + tau_m (Tc - tau_m q) m + (Tc^2/2 - tau_m Tc + tau_m^2 q) u; tau_m = 0 gives m+ = u and the
    plain double integrator (m then acts at once: a+ = a + Tc w + Tc^2/2 u). Raises ValueError for tau_m < 0 or
    Tc <= 0.
    """
    if not (tau_m >= 0.0 and math.isfinite(tau_m)):
        raise ValueError(f"the motor time constant tau_m must be >= 0 s (got {tau_m!r})")
    if not (Tc > 0.0 and math.isfinite(Tc)):
        raise ValueError(f"the sample period Tc must be > 0 s (got {Tc!r})")
    if tau_m == 0.0:
        return AxisModel(((1.0, Tc, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 0.0)), (0.5 * Tc * Tc, Tc, 1.0))
    q = -math.expm1(-Tc / tau_m)
    e = 1.0 - q
    return AxisModel(((1.0, Tc, tau_m * (Tc - tau_m * q)), (0.0, 1.0, tau_m * q), (0.0, 0.0, e)),
                     (0.5 * Tc * Tc - tau_m * Tc + tau_m * tau_m * q, Tc - tau_m * q, q))
