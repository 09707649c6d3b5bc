"""Wind and other test disturbances as functions of time: constant, step, sinusoid, and a seeded gust.

The gust is the first-order (longitudinal) Dryden form: white noise through 1/(1 + tau s), scaled to
a standard deviation sigma, with tau = L/V (turbulence scale length over airspeed). Sampled at the
period Ts it is exactly the stationary Gauss-Markov sequence

    x[k+1] = a x[k] + sigma sqrt(1 - a^2) w[k],   a = exp(-Ts/tau),   w[k] ~ N(0, 1),

started from its stationary distribution, x[0] = sigma w[-1], and linearly interpolated between
samples (so the force is continuous). The white noise comes from a Mersenne Twister seeded with a
string of (seed, channel): a run is reproducible for a given seed and sample period, whatever the
communication step, and every channel has its own independent stream.
"""

from __future__ import annotations

import math
import random
from typing import NamedTuple

from .normal import standard_normal

CONSTANT = 0
STEP = 1
SINUSOID = 2
PROFILES: dict[int, str] = {CONSTANT: "constant", STEP: "step", SINUSOID: "sinusoid"}

#: the disturbance channels, in the order of the plant's disturbance inputs
CHANNELS = ("Fx", "Fy", "Fz", "tau_x", "tau_y", "tau_z")


def constant(t: float, level: float) -> float:
    return level


def step(t: float, level: float, t_step: float) -> float:
    """0 before t_step, `level` from t_step on."""
    return level if t >= t_step else 0.0


def sinusoid(t: float, level: float, frequency_hz: float, phase_rad: float) -> float:
    """level sin(2 pi f t + phase)."""
    return level * math.sin(2.0 * math.pi * frequency_hz * t + phase_rad)


def profile_value(kind: int, t: float, level: float, t_step: float, frequency_hz: float, phase_rad: float) -> float:
    """The deterministic part of a channel: kind 0 constant, 1 step, 2 sinusoid."""
    if kind == CONSTANT:
        return constant(t, level)
    if kind == STEP:
        return step(t, level, t_step)
    if kind == SINUSOID:
        return sinusoid(t, level, frequency_hz, phase_rad)
    raise ValueError(f"unknown profile {kind!r}: use 0 constant, 1 step or 2 sinusoid")


def gust_pole(time_constant: float, sample_period: float) -> float:
    """a = exp(-Ts/tau): the sample-to-sample correlation of the gust."""
    if not time_constant > 0.0:
        raise ValueError(f"the gust time constant must be > 0 s (got {time_constant!r})")
    if not sample_period > 0.0:
        raise ValueError(f"the gust sample period must be > 0 s (got {sample_period!r})")
    return math.exp(-sample_period / time_constant)


def gust_next(x: float, white: float, a: float, sigma: float) -> float:
    """One step of the discretised Dryden filter (keeps the variance at sigma^2)."""
    return a * x + sigma * math.sqrt(1.0 - a * a) * white


def white_noise(seed: int, channel: str) -> random.Random:
    """The channel's own N(0, 1) stream (string seeds are hashed with SHA-512: stable across processes)."""
    return random.Random(f"quadcosim-gust/{int(seed)}/{channel}")


class Gust:
    """The gust of one channel as a function of time t >= t0 (efficient for non-decreasing t)."""

    def __init__(self, seed: int, channel: str, sigma: float, time_constant: float, sample_period: float,
                 t0: float = 0.0) -> None:
        if sigma < 0.0 or not math.isfinite(sigma):
            raise ValueError(f"the gust intensity of {channel} must be >= 0 (got {sigma!r})")
        self.seed, self.channel, self.sigma = int(seed), channel, sigma
        self.a = gust_pole(time_constant, sample_period)
        self.Ts, self.t0 = sample_period, t0
        self._restart()

    def _restart(self) -> None:
        self._rng = white_noise(self.seed, self.channel)
        first = self.sigma * standard_normal(self._rng)  # stationary start
        self._k = 0  # index of self._x0
        self._x0 = first
        self._x1 = gust_next(first, standard_normal(self._rng), self.a, self.sigma)

    def state(self) -> dict:
        """What changes as the gust is sampled (the noise generator and the samples around the current
        time), as plain data that JSON round-trips exactly; `restore` takes it back."""
        version, words, gauss_next = self._rng.getstate()
        return {"k": self._k, "x0": self._x0, "x1": self._x1, "rng": [version, list(words), gauss_next]}

    def restore(self, state: dict) -> None:
        """Continue from a `state()` of a gust with the same seed, channel and parameters.

        Raises:
            ValueError: `state` is not what `state()` writes.
        """
        try:
            version, words, gauss_next = state["rng"]
            k, x0, x1 = state["k"], float(state["x0"]), float(state["x1"])
            if isinstance(k, bool) or not isinstance(k, int) or k < 0:
                raise ValueError(f"sample index {k!r}")
            rng = random.Random()
            rng.setstate((int(version), tuple(int(w) for w in words),
                          None if gauss_next is None else float(gauss_next)))
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"not a saved state of the {self.channel} gust: {error}") from None
        self._rng, self._k, self._x0, self._x1 = rng, k, x0, x1

    def sample(self, k: int) -> float:
        """x[k], the value at t0 + k Ts."""
        if k < self._k:
            self._restart()
        while self._k < k:
            self._k += 1
            self._x0, self._x1 = self._x1, gust_next(self._x1, standard_normal(self._rng), self.a, self.sigma)
        return self._x0

    def at(self, t: float) -> float:
        """The gust at time t, between its samples at and after t."""
        if self.sigma == 0.0:
            return 0.0
        u = (t - self.t0) / self.Ts
        k = max(0, math.floor(u + 1e-9))
        x0 = self.sample(k)
        frac = min(1.0, max(0.0, u - k))
        return x0 + (self._x1 - x0) * frac


def gust_samples(seed: int, channel: str, n: int, sigma: float, time_constant: float, sample_period: float) -> list[float]:
    """x[0..n-1] of a channel's gust, computed directly from the recursion (a reference for the tests)."""
    a = gust_pole(time_constant, sample_period)
    rng = white_noise(seed, channel)
    x = sigma * standard_normal(rng)
    out = []
    for _ in range(n):
        out.append(x)
        x = gust_next(x, standard_normal(rng), a, sigma)
    return out


class ChannelSpec(NamedTuple):
    level: float  # the constant value, the step height or the sinusoid's amplitude
    gust_sigma: float  # standard deviation of the added gust (0 = none)


class WindParameters(NamedTuple):
    profile: int
    t_step: float  # s
    frequency_hz: float
    phase_rad: float
    channels: tuple[ChannelSpec, ...]  # in CHANNELS order
    gust_time_constant: float  # s, tau = L/V
    gust_sample_period: float  # s
    seed: int


def wind_gusts(p: WindParameters, t0: float = 0.0) -> tuple[Gust | None, ...]:
    """One Gust per channel with a non-zero intensity."""
    if p.profile not in PROFILES:
        raise ValueError(f"profile must be 0 constant, 1 step or 2 sinusoid (got {p.profile!r})")
    if p.frequency_hz < 0.0:
        raise ValueError(f"the sinusoid frequency must be >= 0 Hz (got {p.frequency_hz!r})")
    gust_pole(p.gust_time_constant, p.gust_sample_period)
    return tuple(Gust(p.seed, name, c.gust_sigma, p.gust_time_constant, p.gust_sample_period, t0)
                 if c.gust_sigma != 0.0 else None
                 for name, c in zip(CHANNELS, p.channels))


def disturbance(t: float, p: WindParameters, gusts: tuple[Gust | None, ...]) -> tuple[float, ...]:
    """(Fx, Fy, Fz [N] earth frame, tau_x, tau_y, tau_z [N m] body frame) at time t."""
    profile, t_step, frequency_hz, phase_rad = p.profile, p.t_step, p.frequency_hz, p.phase_rad
    values = []
    for c, g in zip(p.channels, gusts):
        values.append(profile_value(profile, t, c.level, t_step, frequency_hz, phase_rad)
                      + (g.at(t) if g is not None else 0.0))
    return tuple(values)
