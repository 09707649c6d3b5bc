"""Paired Monte Carlo statistics and physical chattering measures (SPEC §19).

Statistics: a condition (gusts, noise) is flown with n seeds, the same seeds for every controller, so
that the runs are paired. Means carry 95 % confidence intervals from Student's t distribution, and a
claim "A beats B" holds only when the confidence interval of the paired difference A - B excludes 0
(the paired t test at the 5 % level). Pairing removes the seed-to-seed variation that both
controllers share (a strong gust is strong for both), which is most of it.

Chattering in physical units (the torque ripple RMS above 10 Hz, the rotor-speed ripple amplitude, its
dominant frequency and TV rate, the allocator's saturation share) is measured where every metric is,
in `orchestrator/studies/metrics.py` (one power spectrum in the project); its functions are re-exported
here.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from itertools import combinations

import numpy as np
from scipy import stats

from .metrics import (RIPPLE_CUTOFF_HZ, SATURATION_TOLERANCE, PhysicalChattering, dominant_frequency,  # noqa: F401
                      physical_chattering, physical_chattering_of, ripple_amplitude, saturation_share)

CONFIDENCE = 0.95


# ---- means and paired differences -------------------------------------------------------------------------
@dataclass(frozen=True)
class Estimate:
    """A sample mean with its two-sided confidence interval (Student's t)."""

    mean: float
    low: float
    high: float
    std: float  # sample standard deviation (ddof = 1)
    n: int
    confidence: float

    @property
    def half_width(self) -> float:
        return 0.5 * (self.high - self.low)

    def excludes(self, value: float = 0.0) -> bool:
        """The interval lies strictly on one side of `value`."""
        return self.low > value or self.high < value


def _finite(samples: Iterable[float], what: str) -> np.ndarray:
    x = np.asarray(list(samples), dtype=float)
    if x.ndim != 1:
        raise ValueError(f"{what}: expected a flat sequence of numbers, got shape {x.shape}")
    bad = np.nonzero(~np.isfinite(x))[0]
    if len(bad):
        raise ValueError(f"{what}: sample {int(bad[0])} is {x[bad[0]]} (a failed or diverged run?): "
                         "drop it from every controller, or report the failure, before averaging")
    return x


def mean_ci(samples: Iterable[float], confidence: float = CONFIDENCE, what: str = "samples") -> Estimate:
    """Mean of `samples` with its confidence interval mean +- t_{n-1} s / sqrt(n).

    Raises:
        ValueError: with fewer than two samples, a non-finite sample, or a confidence outside (0, 1).
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"the confidence must lie in (0, 1) (got {confidence})")
    x = _finite(samples, what)
    n = len(x)
    if n < 2:
        raise ValueError(f"{what}: a confidence interval needs at least 2 samples (got {n})")
    mean = float(np.mean(x))
    std = float(np.std(x, ddof=1))
    half = float(stats.t.ppf(0.5 + confidence / 2.0, n - 1)) * std / math.sqrt(n)
    return Estimate(mean, mean - half, mean + half, std, n, confidence)


@dataclass(frozen=True)
class PairedDifference:
    """The paired difference a - b of one metric over the same seeds, and what it allows one to claim."""

    a: str
    b: str
    difference: Estimate  # of a - b, per seed
    a_mean: Estimate
    b_mean: Estimate
    lower_is_better: bool

    @property
    def winner(self) -> str | None:
        """The better of the two when the interval of the difference excludes 0, else None."""
        if not self.difference.excludes(0.0):
            return None
        a_lower = self.difference.high < 0.0
        return self.a if a_lower == self.lower_is_better else self.b

    @property
    def verdict(self) -> str:
        """'A beats B', 'B beats A' or 'A and B not distinguishable' (names as given)."""
        w = self.winner
        if w is None:
            return f"{self.a} and {self.b} not distinguishable"
        return f"{w} beats {self.b if w == self.a else self.a}"


def paired_difference(a_samples: Sequence[float], b_samples: Sequence[float], a: str = "A", b: str = "B",
                      confidence: float = CONFIDENCE, lower_is_better: bool = True) -> PairedDifference:
    """Compare two controllers flown on the same seeds: a_samples[i] and b_samples[i] come from seed i.

    Args:
        a_samples, b_samples: one metric per seed (e.g. the attitude RMSE), aligned by seed.
        a, b: the controllers' names (used in the verdict).
        confidence: of the intervals (0.95: the paired t test at 5 %).
        lower_is_better: True for errors and chattering, False for a margin.

    Raises:
        ValueError: unequal lengths, fewer than two pairs, or a non-finite value.
    """
    x = _finite(a_samples, a)
    y = _finite(b_samples, b)
    if len(x) != len(y):
        raise ValueError(f"paired samples must come from the same seeds: {a} has {len(x)}, {b} has {len(y)}")
    return PairedDifference(a, b, mean_ci(x - y, confidence, f"{a} - {b}"), mean_ci(x, confidence, a),
                            mean_ci(y, confidence, b), lower_is_better)


def paired_comparisons(samples: Mapping[str, Sequence[float]], confidence: float = CONFIDENCE,
                       lower_is_better: bool = True, family_wise: bool = False) -> list[PairedDifference]:
    """Every pair of controllers (in the mapping's order) compared on the same seeds.

    With family_wise=True each interval is widened to the Bonferroni level 1 - (1 - confidence) / m for the
    m pairs, so that the chance of any false "A beats B" among them stays below 1 - confidence (seven
    controllers make 21 pairs: at 95 % each, about one false claim is expected when all are equal).
    """
    names = list(samples)
    pairs = list(combinations(names, 2))
    level = 1.0 - (1.0 - confidence) / len(pairs) if family_wise and pairs else confidence
    return [paired_difference(samples[a], samples[b], a, b, level, lower_is_better) for a, b in pairs]


def pair_by_seed(rows: Iterable[Mapping[str, object]], metric: str, controller_key: str = "controller",
                 seed_key: str = "seed") -> dict[str, np.ndarray]:
    """Arrange result rows (one per run) as {controller: metric per seed}, every array in the same seed order.

    Raises:
        ValueError: when a controller lacks a seed another has, a (controller, seed) appears twice, or a row
            lacks one of the keys, naming the row.
    """
    table: dict[str, dict[object, float]] = {}
    for i, row in enumerate(rows):
        try:
            ctrl, seed, value = row[controller_key], row[seed_key], row[metric]
        except KeyError as missing:
            raise ValueError(f"row {i} has no {missing} column") from None
        per = table.setdefault(str(ctrl), {})
        if seed in per:
            raise ValueError(f"row {i}: {controller_key} {ctrl!r} has seed {seed!r} twice")
        per[seed] = float(value)  # type: ignore[arg-type]
    if not table:
        raise ValueError("no rows to pair")
    seeds = sorted(set().union(*(set(p) for p in table.values())), key=repr)
    for ctrl, per in table.items():
        missing = [s for s in seeds if s not in per]
        if missing:
            raise ValueError(f"{controller_key} {ctrl!r} has no run for {seed_key} {', '.join(map(repr, missing))}: "
                             "paired statistics need every controller on every seed")
    return {ctrl: np.array([per[s] for s in seeds]) for ctrl, per in table.items()}
