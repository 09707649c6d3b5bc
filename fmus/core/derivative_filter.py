"""Estimators of the desired-angle derivatives fed to the ISMC law (model §8).

The default is a second-order filter x1' = x2, x2' = wf^2 (a_d - x1) - 2 zeta wf x2, discretised
exactly for a zero-order-held input, whose derivatives are taken as the means over the coming hold
interval: a_d' ~ (x1[k+1] - x1[k]) / Tc, a_d'' ~ (x2[k+1] - x2[k]) / Tc. This uses only a_d[k] (causal).
"""

from __future__ import annotations

import math
from typing import NamedTuple

ZERO = 0  # derivatives taken as zero (paper-literal)
FILTER = 1  # second-order filter, interval-mean derivatives (default)
DIFF = 2  # raw backward differences
FILTER_INSTANTANEOUS = 3  # second-order filter, instantaneous derivatives (biased; comparison only)

MODE_NAMES = {ZERO: "zero", FILTER: "filter", DIFF: "diff", FILTER_INSTANTANEOUS: "inst"}

#: the desired-angle filter's bandwidth where the position loop's samples are sensed (model §8 has 100 rad/s): the
#: bandwidth of least predicted attitude error under model §15's sensors (orchestrator.studies.feedforward,
#: model §8). At 100 rad/s the filter differentiates the 100 Hz staircase of phi_d twice
#: into the torque: 15 mN m of roll-torque ripple against 3.4 mN m at 30 rad/s.
REALISTIC_OMEGA_F = 30.0


class FilterCoefficients(NamedTuple):
    """x[k+1] = Ad x[k] + Bd a_d[k] for the state x = (x1, x2)."""

    a11: float
    a12: float
    a21: float
    a22: float
    b1: float
    b2: float
    omega_f: float
    zeta: float


def discretise(omega_f: float, zeta: float, Tc: float) -> FilterCoefficients:
    """Exact ZOH discretisation of the filter with natural frequency omega_f [rad/s] and damping zeta.

    Uses exp(A T) = exp(mu T) [c(T) I + s(T) (A - mu I)], mu = -zeta wf, for a 2x2 matrix,
    and Bd = A^-1 (Ad - I) B with B = (0, wf^2).
    """
    if omega_f <= 0.0 or zeta <= 0.0 or Tc <= 0.0:
        raise ValueError(f"filter needs omega_f > 0, zeta > 0 and Tc > 0 (got {omega_f}, {zeta}, {Tc})")
    w2 = omega_f * omega_f
    mu = -zeta * omega_f
    disc = w2 * (zeta * zeta - 1.0)  # ((a11 - a22)/2)^2 + a12 a21
    if disc > 0.0:
        delta = math.sqrt(disc)
        c, s = math.cosh(delta * Tc), math.sinh(delta * Tc) / delta
    elif disc < 0.0:
        delta = math.sqrt(-disc)
        c, s = math.cos(delta * Tc), math.sin(delta * Tc) / delta
    else:
        c, s = 1.0, Tc
    e = math.exp(mu * Tc)
    # A - mu I = [[-mu, 1], [-w2, -2 zeta wf - mu]]
    a11 = e * (c - mu * s)
    a12 = e * s
    a21 = e * (-w2 * s)
    a22 = e * (c + (-2.0 * zeta * omega_f - mu) * s)
    # A^-1 = (1/w2) [[-2 zeta wf, -1], [w2, 0]];  (Ad - I) B = wf^2 (a12, a22 - 1)
    v1, v2 = w2 * a12, w2 * (a22 - 1.0)
    b1 = (-2.0 * zeta * omega_f * v1 - v2) / w2
    b2 = v1
    return FilterCoefficients(a11, a12, a21, a22, b1, b2, omega_f, zeta)


class DerivativeState(NamedTuple):
    """State of one derivative estimator; `started` is False until the first sample is taken."""

    x1: float = 0.0
    x2: float = 0.0
    started: bool = False


class DerivativeEstimate(NamedTuple):
    rate: float  # estimate of a_d'
    acceleration: float  # estimate of a_d''
    next_state: DerivativeState


def estimate(mode: int, state: DerivativeState, a_d: float, Tc: float, coeffs: FilterCoefficients | None) -> DerivativeEstimate:
    """Derivative estimate at sample k from the estimator state and the raw sample a_d[k].

    For FILTER the state is (x1, x2), initialised at (a_d[0], 0); for DIFF it is
    (a_d[k-1], a_d'[k-1]) with zero derivatives at k = 0.
    """
    if mode == ZERO:
        return DerivativeEstimate(0.0, 0.0, state)
    if mode == DIFF:
        if not state.started:
            return DerivativeEstimate(0.0, 0.0, DerivativeState(a_d, 0.0, True))
        rate = (a_d - state.x1) / Tc
        return DerivativeEstimate(rate, (rate - state.x2) / Tc, DerivativeState(a_d, rate, True))
    if coeffs is None:
        raise ValueError("filter coefficients are required for the filter modes")
    x1, x2 = (state.x1, state.x2) if state.started else (a_d, 0.0)
    a11, a12, a21, a22, b1, b2, w, zeta = coeffs
    n1 = a11 * x1 + a12 * x2 + b1 * a_d
    n2 = a21 * x1 + a22 * x2 + b2 * a_d
    nxt = DerivativeState(n1, n2, True)
    if mode == FILTER:
        return DerivativeEstimate((n1 - x1) / Tc, (n2 - x2) / Tc, nxt)
    if mode == FILTER_INSTANTANEOUS:
        return DerivativeEstimate(x2, w * w * (a_d - x1) - 2.0 * zeta * w * x2, nxt)
    raise ValueError(f"unknown derivative mode {mode!r}: use 0 zero, 1 filter, 2 diff, 3 inst")
