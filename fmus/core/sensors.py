"""Sensor models of model §15: sampled, delayed, biased and noisy measurements of the plant's states.

A measurement of signal x, sampled every Ts and held between samples, is
    y_k = x(t_k - D) + beta_k + n_k,   n_k ~ N(0, sigma^2),   beta_0 = 0,   beta_k+1 = beta_k + sigma_b sqrt(Ts) xi_k,
with xi_k ~ N(0, 1): white noise per sample and a bias random walk (rate-random-walk density sigma_b). The
sensor runs on a clock of period Tc (the control period); Ts and the transport delay D are whole numbers of
Tc, and D is a FIFO of the true values at the clock ticks (before t0 + D the oldest value, x(t0), is
reported). The data the controller holds are D to D + Ts - Tc old: D + (Ts - Tc)/2 on average.

Every signal has two streams of its own, noise and bias, each a Mersenne Twister seeded with a string of
(seed, signal, kind), indexed by the sample number: the same seed gives the same measurements at the same
sample instants whatever the communication step, and turning one signal's noise or bias off leaves every
other stream unchanged (paired experiments).
"""

from __future__ import annotations

import math
import random
from typing import NamedTuple

from .normal import standard_normal

#: groups of signals that share a sensor's parameters, and the signals of each
GROUPS: dict[str, tuple[str, ...]] = {
    "position": ("x", "y", "z"),
    "velocity": ("vx", "vy", "vz"),
    "attitude": ("phi", "theta", "psi"),
    "gyro": ("p", "q", "r"),
}
SIGNALS: tuple[str, ...] = tuple(s for group in GROUPS.values() for s in group)
#: model §15's "realistic" set: (sigma, bias walk, delay [s], sample period [s]) per group
REALISTIC_SENSORS: dict[str, tuple[float, float, float, float]] = {
    "position": (0.002, 0.0, 0.01, 0.01),
    "velocity": (0.01, 0.0, 0.01, 0.01),
    "attitude": (0.002, 0.0, 0.0, 1e-3),
    "gyro": (0.005, 1e-4, 0.0, 1e-3),
}


#: the rotor-speed measurements (ESC telemetry) that INDI feeds back (model §22): a group of their own, off by
#: default (no noise, no delay, every sample), so that a system that does not read them is unchanged
ROTOR_GROUPS: dict[str, tuple[str, ...]] = {"rotor": ("Omega1", "Omega2", "Omega3", "Omega4")}
ROTOR_SIGNALS: tuple[str, ...] = ROTOR_GROUPS["rotor"]
ROTOR_SENSORS_OFF: dict[str, tuple[float, float, float, float]] = {"rotor": (0.0, 0.0, 0.0, 1e-3)}
#: the rotor speeds as an ESC reports them (model §22): 1 rad/s of noise (0.44 % of hover), 1 ms late, at 1 kHz
REALISTIC_ROTOR_SENSORS: dict[str, tuple[float, float, float, float]] = {"rotor": (1.0, 0.0, 1e-3, 1e-3)}


class ChannelParameters(NamedTuple):
    sigma: float  # white noise standard deviation per sample, in the signal's unit
    bias_walk: float  # bias random-walk density sigma_b, in the signal's unit per sqrt(s)
    delay: int  # D / Tc
    period: int  # Ts / Tc
    walk_step: float  # sigma_b sqrt(Ts): the standard deviation of one bias increment


class SensorParameters(NamedTuple):
    channels: tuple[ChannelParameters, ...]  # one per signal, SIGNALS order
    Tc: float  # s, the sensor clock
    seed: int


def whole_multiple(value: float, Tc: float, what: str, minimum: int) -> int:
    """value / Tc as an integer >= minimum; raises ValueError (naming `what`) if it is not a whole multiple."""
    n = round(value / Tc)
    if abs(n * Tc - value) > 1e-9 * max(Tc, abs(value)) or n < minimum:
        least = "a positive" if minimum > 0 else "a"
        raise ValueError(f"{what} = {value:g} s must be {least} whole multiple of the sensor clock Tc = {Tc:g} s")
    return n


def sensor_parameters(groups: dict[str, tuple[float, float, float, float]], Tc: float = 1e-3,
                      seed: int = 1, layout: dict[str, tuple[str, ...]] = GROUPS) -> SensorParameters:
    """From {group: (sigma, bias_walk, delay [s], sample_period [s])} for every group of `layout` (GROUPS, or
    ROTOR_GROUPS, or both merged: one channel per signal, in the layout's order); raises ValueError on a bad
    value."""
    if not (Tc > 0.0 and math.isfinite(Tc)):
        raise ValueError(f"the sensor clock Tc must be > 0 s (got {Tc!r})")
    channels = []
    for group, signals in layout.items():
        sigma, bias_walk, delay, period = groups[group]
        for name, value in ((f"sigma_{group}", sigma), (f"bias_walk_{group}", bias_walk)):
            if not (value >= 0.0 and math.isfinite(value)):
                raise ValueError(f"{name} must be >= 0 (got {value!r})")
        n_delay = whole_multiple(delay, Tc, f"delay_{group}", 0)
        n_period = whole_multiple(period, Tc, f"sample_period_{group}", 1)
        c = ChannelParameters(sigma, bias_walk, n_delay, n_period, bias_walk * math.sqrt(n_period * Tc))
        channels.extend([c] * len(signals))
    return SensorParameters(tuple(channels), Tc, int(seed))


class IndexedNormal:
    """The k-th N(0, 1) sample of a seeded stream, drawn in order and remembered: asking again for the same k
    gives the same value (a block may evaluate its outputs several times at one instant)."""

    def __init__(self, seed: int, signal: str, kind: str) -> None:
        self._key = f"quadcosim-sensor/{int(seed)}/{signal}/{kind}"
        self._restart()

    def _restart(self) -> None:
        self._rng = random.Random(self._key)
        self._k = -1
        self._value = 0.0

    def at(self, k: int) -> float:
        """The k-th sample of the stream (k >= 0)."""
        if k < self._k:
            self._restart()
        while self._k < k:
            self._value = standard_normal(self._rng)
            self._k += 1
        return self._value


def normal_samples(seed: int, signal: str, kind: str, n: int) -> list[float]:
    """The first n values of a stream, drawn directly (a reference for the tests)."""
    rng = random.Random(f"quadcosim-sensor/{int(seed)}/{signal}/{kind}")
    return [standard_normal(rng) for _ in range(n)]


class SensorState(NamedTuple):
    tick: int  # index of the clock tick this state is for
    history: tuple[tuple[float, ...], ...]  # per signal: the true values at the last `delay` ticks, oldest first
    bias: tuple[float, ...]  # per signal: beta of its next sample
    held: tuple[float, ...]  # per signal: the measurement held since its last sample


def initial_sensor_state(n_signals: int = len(SIGNALS)) -> SensorState:
    return SensorState(0, (), (0.0,) * n_signals, (0.0,) * n_signals)


class SensorStreams:
    """The noise and bias streams of every signal."""

    def __init__(self, seed: int, signals: tuple[str, ...] = SIGNALS) -> None:
        self.noise = tuple(IndexedNormal(seed, s, "noise") for s in signals)
        self.bias = tuple(IndexedNormal(seed, s, "bias") for s in signals)


def sensor_tick(x: SensorState, true_values: tuple[float, ...], p: SensorParameters,
                streams: SensorStreams) -> tuple[tuple[float, ...], SensorState]:
    """(measurements held from this tick on, state at the next tick), from the true values at this tick."""
    j = x.tick
    first = not x.history
    out, bias = list(x.held), list(x.bias)
    history = [()] * len(out) if first else list(x.history)
    noise, walk = streams.noise, streams.bias
    for i, c in enumerate(p.channels):
        value = true_values[i]
        delay = c.delay
        if delay:
            past = (value,) * delay if first else history[i]  # before t0 + D: the value at t0
            history[i] = past[1:] + (value,)
        period = c.period
        if j % period == 0:
            k = j // period
            beta = bias[i]
            y = (past[0] if delay else value) + beta
            sigma, walk_step = c.sigma, c.walk_step
            if sigma != 0.0:
                stream = noise[i]
                y += sigma * stream.at(k)
            if walk_step != 0.0:
                stream = walk[i]
                bias[i] = beta + walk_step * stream.at(k)
            out[i] = y
    held = tuple(out)
    return held, SensorState(j + 1, tuple(history), tuple(bias), held)
