"""Paired Monte Carlo statistics and physical chattering measures (model §19).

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
        except KeyError as absent:
            raise ValueError(f"row {i} has no {absent} column") from None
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


# ---- one decision rule for both worlds -------------------------------------------------------------------------
#: the practical difference: two controllers whose means differ by less than this share of the smaller one are
#: equivalent. It is the ideal world's 5 % (compare's TIE), so that one rule judges both worlds, and it is about the
#: change a 5 % error of the thrust coefficient b-hat makes in the attitude RMSE: a difference a calibration
#: error of that size hides is not one a control engineer can use.
EQUIVALENCE_MARGIN = 0.05
#: the family-wise error rate the Holm correction holds across a report's tests
ALPHA = 0.05
DECISIONS = ("a better", "b better", "equivalent", "undecided")


@dataclass
class Comparison:
    """Controller (or condition) a against b on one metric, paired by seed, judged by the study's one rule.

    With the margin delta = EQUIVALENCE_MARGIN x min(|mean a|, |mean b|) and the paired difference d = a - b:
    "a better" when d lies below -delta (the t test of H0: d >= -delta, two-sided since the estimate picks the
    direction: twice the one-sided p; for lower_is_better), "b better" when above +delta, "equivalent" when inside (-delta, +delta) (the two one-sided tests, TOST, whose p is the
    larger of the two), "undecided" when the test of the claim the estimate points to does not reject at ALPHA
    after the Holm correction across the report's family (`holm`). One run per side (the ideal world, which is
    deterministic) or runs that do not vary decide exactly (p = 0 or 1): the same rule without noise. The margin
    is set from the two means (a plug-in of the practical difference).
    """

    a: str
    b: str
    n: int
    a_mean: float
    b_mean: float
    mean_difference: float  # of a - b, over the paired seeds
    difference: Estimate | None  # its 95 % CI (None for one pair)
    margin: float  # delta, in the metric's unit
    p_a_better: float
    p_b_better: float
    p_equivalent: float
    lower_is_better: bool = True
    adjusted_p: float | None = None  # the Holm-adjusted p of `claim` (None before `holm`)

    @property
    def relative(self) -> float:
        """(mean a - mean b) / min(|mean a|, |mean b|): the difference in units of the smaller mean."""
        base = min(abs(self.a_mean), abs(self.b_mean))
        return self.mean_difference / base if base > 0.0 else math.nan

    @property
    def claim(self) -> str:
        """The hypothesis the estimate points to: 'a better', 'b better' or 'equivalent'."""
        if abs(self.mean_difference) < self.margin or (self.margin == 0.0 and self.mean_difference == 0.0):
            return "equivalent"
        lower = self.mean_difference < 0.0
        return "a better" if lower == self.lower_is_better else "b better"

    @property
    def p(self) -> float:
        """The raw p of `claim`."""
        return {"a better": self.p_a_better, "b better": self.p_b_better, "equivalent": self.p_equivalent}[self.claim]

    @property
    def decision(self) -> str:
        """`claim` if its (Holm-adjusted, once `holm` ran) p is below ALPHA, else 'undecided'."""
        p = self.p if self.adjusted_p is None else self.adjusted_p
        return self.claim if p < ALPHA else "undecided"

    @property
    def winner(self) -> str | None:
        d = self.decision
        return self.a if d == "a better" else self.b if d == "b better" else None

    @property
    def loser(self) -> str | None:
        d = self.decision
        return self.b if d == "a better" else self.a if d == "b better" else None

    @property
    def equivalent(self) -> bool:
        return self.decision == "equivalent"


def _one_sided(mean: float, se: float, dof: int, bound: float, below: bool) -> float:
    """p of H0 'd >= bound' against 'd < bound' (below) or of H0 'd <= bound' against 'd > bound'; se = 0 (one run,
    or runs that do not vary) decides exactly."""
    gap = (mean - bound) if below else (bound - mean)
    if se == 0.0 or dof < 1:
        return 0.0 if gap < 0.0 else 1.0
    return float(stats.t.cdf(gap / se, dof))


def compare_paired(a_samples: Sequence[float], b_samples: Sequence[float], a: str = "A", b: str = "B",
                   lower_is_better: bool = True, margin_share: float = EQUIVALENCE_MARGIN) -> Comparison:
    """The Comparison of a and b flown on the same seeds (a_samples[i] and b_samples[i] from seed i; one each for a
    deterministic world).

    Raises:
        ValueError: unequal lengths, no pair, or a non-finite value.
    """
    x, y = _finite(a_samples, a), _finite(b_samples, b)
    if len(x) != len(y) or not len(x):
        raise ValueError(f"paired samples must come from the same seeds: {a} has {len(x)}, {b} has {len(y)}")
    d = x - y
    n = len(d)
    mean = float(np.mean(d))
    se = float(np.std(d, ddof=1)) / math.sqrt(n) if n > 1 else 0.0
    am, bm = float(np.mean(x)), float(np.mean(y))
    delta = margin_share * min(abs(am), abs(bm))
    dof = n - 1
    lower_a = _one_sided(mean, se, dof, -delta, below=True)  # d < -delta
    upper_a = _one_sided(mean, se, dof, delta, below=False)  # d > +delta
    if n > 1 and se > 0.0:
        tost = max(float(stats.t.sf((mean + delta) / se, dof)), float(stats.t.cdf((mean - delta) / se, dof)))
    else:
        tost = 0.0 if abs(mean) < delta else 1.0
    # the direction of a difference is read from the estimate: a two-sided test, twice the one-sided p
    lower_a, upper_a = min(1.0, 2.0 * lower_a), min(1.0, 2.0 * upper_a)
    better_a, better_b = (lower_a, upper_a) if lower_is_better else (upper_a, lower_a)
    estimate = mean_ci(d, what=f"{a} - {b}") if n > 1 else None
    return Comparison(a, b, n, am, bm, mean, estimate, delta, better_a, better_b, tost, lower_is_better)


def holm(comparisons: Iterable[Comparison]) -> list[Comparison]:
    """Holm's step-down correction of the comparisons' claim p-values as one family: sets each one's adjusted_p
    (the smallest family-wise level at which its claim would be rejected) and returns them in the given order.
    Comparisons decided exactly (p = 0) stay at 0."""
    items = list(comparisons)
    m = len(items)
    order = sorted(range(m), key=lambda i: items[i].p)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * items[i].p))
        items[i].adjusted_p = running
    return items
