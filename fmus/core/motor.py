"""Rotor (motor + ESC) dynamics of model §14: tau_m Omega' = Omega_cmd - Omega, clamped to [0, Omega_max],
solved exactly over each ESC update period T (the command is latched at the start of it).

Options: a rate limit |Omega'| <= rate_max (0 = none), which makes the response a ramp until
|Omega_cmd - Omega| = tau_m rate_max and the exponential after; and a command quantisation q (0 = none), the
ESC's resolution: Omega_cmd -> q round(Omega_cmd / q).

What the plant gets over the period is the RMS speed sqrt(mean of Omega^2 over [t_k, t_k + T]), computed in
closed form: thrust and torques are linear in Omega_i^2 (eq. 9), so a plant that holds this value delivers the
exact mean thrust and torques of the continuous response, and the hold adds no lag of T/2 (what holding the
speed at t_k would add: a full period as tau_m -> 0). With tau_m = 0 the rotors reach the latched command at
once and the loop is model Part I's.
"""

from __future__ import annotations

import math
from typing import NamedTuple


class MotorParameters(NamedTuple):
    tau_m: float  # s, time constant (0 = instantaneous)
    Omega_max: float  # rad/s
    rate_max: float  # rad/s^2, 0 = no rate limit
    quantum: float  # rad/s, command resolution, 0 = none
    period: float  # s, ESC update period T


def motor_parameters(tau_m: float = 0.02, Omega_max: float = 400.0, rate_max: float = 0.0, quantum: float = 0.0,
                     period: float = 1e-3) -> MotorParameters:
    """Raises ValueError for a negative tau_m, rate_max or quantum, or Omega_max or period <= 0."""
    for name, value in (("tau_m", tau_m), ("rate_max", rate_max), ("quantum", quantum)):
        if not (value >= 0.0 and math.isfinite(value)):
            raise ValueError(f"{name} must be >= 0 (got {value!r})")
    for name, value in (("Omega_max", Omega_max), ("period", period)):
        if not (value > 0.0 and math.isfinite(value)):
            raise ValueError(f"{name} must be > 0 (got {value!r})")
    return MotorParameters(tau_m, Omega_max, rate_max, quantum, period)


def latched_command(command: float, p: MotorParameters) -> float:
    """The speed the ESC drives towards: quantised, then clamped to [0, Omega_max]."""
    if p.quantum > 0.0:
        command = p.quantum * round(command / p.quantum)
    return min(max(command, 0.0), p.Omega_max)


def _ramp_square_integral(start: float, slope: float, t: float) -> float:
    """Integral over [0, t] of (start + slope s)^2."""
    return t * (start * start + start * slope * t + slope * slope * t * t / 3.0)


def _exponential_square_integral(target: float, gap: float, tau: float, t: float) -> float:
    """Integral over [0, t] of (target + gap exp(-s/tau))^2."""
    e1 = -math.expm1(-t / tau)  # 1 - exp(-t/tau), accurate for t << tau
    e2 = -math.expm1(-2.0 * t / tau)
    return target * target * t + 2.0 * target * gap * tau * e1 + gap * gap * 0.5 * tau * e2


def motor_interval(omega: float, command: float, T: float, p: MotorParameters) -> tuple[float, float]:
    """(speed at the end of the period, RMS speed over it) from the speed `omega` [rad/s] at its start and the
    latched command [rad/s] (already quantised and clamped), over a period T [s]."""
    gap = omega - command
    tau, rate = p.tau_m, p.rate_max
    if gap == 0.0:
        return command, command
    if tau == 0.0 and rate == 0.0:
        return command, command
    area = 0.0
    elapsed = 0.0
    if rate > 0.0 and abs(gap) > tau * rate:  # rate-limited ramp first
        slope = -math.copysign(rate, gap)
        ramp = min(T, (abs(gap) - tau * rate) / rate)
        area += _ramp_square_integral(omega, slope, ramp)
        omega += slope * ramp
        elapsed = ramp
        gap = omega - command
    rest = T - elapsed
    if rest > 0.0:
        if tau == 0.0:  # reached the command at the end of the ramp
            area += command * command * rest
            omega = command
        else:
            area += _exponential_square_integral(command, gap, tau, rest)
            omega = command + gap * math.exp(-rest / tau)
    return omega, math.sqrt(max(area, 0.0) / T)
