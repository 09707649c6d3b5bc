"""Iso-chattering Pareto fronts: every attitude controller's tracking against its rotor ripple over the
parameter that trades one for the other, and comparisons between controllers only at equal ripple.

A *family* is one controller over its parameter (the ISMC over w, the PID over lambda, the STA over L, the LQG over
its command tolerance); a family of one level (INDI) is a point. Every level flies the same seeds, so a level of
family A and family B pair seed by seed: on each seed, B's tracking at A's ripple is interpolated linearly in
log(ripple) between the two of B's levels (consecutive in B's parameter) whose ripples on that seed bracket A's. There
is no extrapolation: where B's levels do not bracket A's ripple on every seed A finished, B cannot reach that ripple
and nothing is compared. The paired differences are judged by the study's rule (statistics.compare_paired: better
only beyond 5 % of the smaller mean, equivalent within it) and Holm-corrected together, as one family of their own.

Plain functions on rows (dicts with 'controller', 'seed', 'status' and the metrics); nothing here words a sentence.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from .compare import pareto_front
from .statistics import Comparison, Estimate, compare_paired, holm, mean_ci

#: what an equal-ripple comparison can come to: the rule's four decisions, or B out of range
OUT_OF_RANGE = "out of range"


@dataclass(frozen=True)
class FrontLevel:
    """One level of a family: its label, its parameter's value and, per metric, seed -> value of the finished runs."""

    family: str
    label: str
    parameter: float  # w [rad/s], lambda [1/s], L [rad/s^3], the command tolerance [rad/s^2]; NaN for a point
    values: Mapping[str, Mapping[Any, float]]
    runs: int
    failed: int

    def estimate(self, metric: str) -> Estimate | None:
        """The mean over the finished seeds with its 95 % CI (None with fewer than two)."""
        v = list(self.values.get(metric, {}).values())
        return mean_ci(v, what=f"{self.label}, {metric}") if len(v) >= 2 else None

    def mean(self, metric: str) -> float:
        v = list(self.values.get(metric, {}).values())
        return sum(v) / len(v) if v else math.nan


def _number(value: Any) -> float | None:
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def front_levels(rows: Iterable[Mapping[str, Any]], family: str, parameters: Mapping[str, float],
                 metrics: Sequence[str]) -> list[FrontLevel]:
    """The levels of one family from a part's rows, in the order of `parameters` (label -> the parameter's value).

    A run counts for a metric only when it finished ('ok') with a finite value; the others are counted as failed.
    Raises: ValueError for a label of `parameters` without a row."""
    by_label: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        by_label.setdefault(str(r["controller"]), []).append(r)
    levels = []
    for label, parameter in parameters.items():
        if label not in by_label:
            raise ValueError(f"front of {family}: no run of the level {label!r}")
        runs = by_label[label]
        ok = [r for r in runs if r.get("status") == "ok"]
        values = {m: {r.get("seed", 0): x for r in ok if (x := _number(r.get(m))) is not None} for m in metrics}
        levels.append(FrontLevel(family, label, float(parameter), values, len(runs), len(runs) - len(ok)))
    return levels


def value_at_ripple(points: Sequence[tuple[float, float]], ripple: float) -> float | None:
    """A family's tracking at `ripple` on one seed, from its levels' (ripple, tracking) in the parameter's order:
    linear in log(ripple) between two consecutive levels whose ripples bracket `ripple` (ends included). Where the
    curve crosses `ripple` more than once (a ripple not monotone in the parameter), the lowest tracking of the
    crossings: the family's best at that ripple. None outside the levels' range (no extrapolation).

    Raises: ValueError for a ripple <= 0 (the interpolation is in its logarithm)."""
    if not ripple > 0.0 or any(not r > 0.0 for r, _ in points):
        raise ValueError(f"value_at_ripple: ripples must be positive (got {ripple} and {[r for r, _ in points]})")
    x = math.log(ripple)
    found: list[float] = []
    for (r0, v0), (r1, v1) in zip(points, points[1:]):
        x0, x1 = math.log(r0), math.log(r1)
        if min(x0, x1) <= x <= max(x0, x1):
            found.append(min(v0, v1) if x0 == x1 else v0 + (v1 - v0) * (x - x0) / (x1 - x0))
    if len(points) == 1 and math.isclose(points[0][0], ripple, rel_tol=1e-12):
        found.append(points[0][1])
    return min(found) if found else None


@dataclass
class EqualRipple:
    """A level of family A against family B at A's ripple, paired by seed, on one tracking metric."""

    a: FrontLevel
    b_family: str
    metric: str
    seeds: int  # the seeds on which A finished
    reached: int  # of them, those on which B's levels bracket A's ripple
    b_at_ripple: dict[Any, float] = field(default_factory=dict)  # seed -> B's interpolated tracking
    comparison: Comparison | None = None  # a = A's level, b = B at A's ripple; None when out of range

    @property
    def outcome(self) -> str:
        """'a better' (A tracks better than B at A's ripple), 'b better', 'equivalent', 'undecided', or
        OUT_OF_RANGE (B cannot reach that ripple on every seed)."""
        return OUT_OF_RANGE if self.comparison is None else self.comparison.decision


def equal_ripple(a: FrontLevel, b: Sequence[FrontLevel], metric: str, ripple_metric: str) -> EqualRipple:
    """A's level against family B (its levels in the parameter's order) at A's ripple, seed by seed (see
    value_at_ripple); compared only when B reaches A's ripple on every seed on which A finished."""
    va, ra = a.values.get(metric, {}), a.values.get(ripple_metric, {})
    seeds = [s for s in va if s in ra]
    b_at: dict[Any, float] = {}
    for s in seeds:
        points = [(lv.values[ripple_metric][s], lv.values[metric][s]) for lv in b
                  if s in lv.values.get(ripple_metric, {}) and s in lv.values.get(metric, {})]
        v = value_at_ripple(points, ra[s]) if points else None
        if v is not None:
            b_at[s] = v
    family = b[0].family if b else "?"
    out = EqualRipple(a, family, metric, len(seeds), len(b_at), b_at)
    if seeds and len(b_at) == len(seeds):
        out.comparison = compare_paired([va[s] for s in seeds], [b_at[s] for s in seeds], a.label,
                                        f"{family} at equal ripple")
    return out


@dataclass
class Lead:
    """Where a family leads on one metric: its levels that no other family beats at their ripple and that beat at
    least one other family there, with their ripple range (of the means) and whom they beat."""

    metric: str
    family: str
    labels: list[str]
    low: float  # the lowest mean ripple of those levels
    high: float
    beats: list[str]  # the families they beat at equal ripple (in the families' order)
    equivalent: list[str]  # those found equivalent there


@dataclass
class Fronts:
    """Every family's levels, the Pareto-optimal ones, the equal-ripple comparisons and who leads where."""

    levels: dict[str, list[FrontLevel]]  # family -> levels, in the parameter's order
    tracking: tuple[str, ...]
    ripple_metric: str
    optimal: dict[str, dict[str, list[str]]]  # metric -> family -> its Pareto-optimal labels (on the means)
    joint: dict[str, list[tuple[str, str]]]  # metric -> the (family, label) optimal among every family's levels
    comparisons: list[EqualRipple]
    leads: dict[str, list[Lead]]  # metric -> each family's lead (families that lead nowhere left out)

    def against(self, a_label: str, b_family: str, metric: str) -> EqualRipple | None:
        return next((c for c in self.comparisons if c.a.label == a_label and c.b_family == b_family
                     and c.metric == metric), None)

    def level(self, label: str) -> FrontLevel | None:
        return next((lv for levels in self.levels.values() for lv in levels if lv.label == label), None)


def _means(levels: Sequence[FrontLevel], metric: str, ripple_metric: str) -> list[tuple[float, float]]:
    return [(lv.mean(ripple_metric), lv.mean(metric)) for lv in levels]


def fronts(levels: Mapping[str, Sequence[FrontLevel]], tracking: Sequence[str], ripple_metric: str) -> Fronts:
    """The fronts of `levels` (family -> its levels in the parameter's order): the Pareto-optimal levels of each
    family and of all together (on the means), every level against every other family of two levels or more at its
    ripple on each tracking metric (Holm-corrected together), and each family's lead."""
    levels = {k: list(v) for k, v in levels.items()}
    optimal: dict[str, dict[str, list[str]]] = {}
    joint: dict[str, list[tuple[str, str]]] = {}
    for m in tracking:
        optimal[m] = {f: [lv[i].label for i in pareto_front(_means(lv, m, ripple_metric))] for f, lv in levels.items()}
        every = [lv for f in levels for lv in levels[f]]
        joint[m] = [(every[i].family, every[i].label) for i in pareto_front(_means(every, m, ripple_metric))]
    comparisons = [equal_ripple(a, levels[fb], m, ripple_metric)
                   for m in tracking for fa in levels for a in levels[fa] for fb in levels
                   if fb != fa and len(levels[fb]) >= 2]
    holm([c.comparison for c in comparisons if c.comparison is not None])
    leads: dict[str, list[Lead]] = {}
    for m in tracking:
        leads[m] = []
        for f, lv in levels.items():
            leading, beaten, same = [], [], []
            for a in lv:
                mine = [c for c in comparisons if c.a is a and c.metric == m]
                if any(c.outcome == "b better" for c in mine) or not any(c.outcome == "a better" for c in mine):
                    continue
                leading.append(a)
                beaten += [c.b_family for c in mine if c.outcome == "a better"]
                same += [c.b_family for c in mine if c.outcome == "equivalent"]
            if leading:
                ripples = [a.mean(ripple_metric) for a in leading]
                order = list(levels)
                leads[m].append(Lead(m, f, [a.label for a in leading], min(ripples), max(ripples),
                                     sorted(set(beaten), key=order.index), sorted(set(same), key=order.index)))
    return Fronts(levels, tuple(tracking), ripple_metric, optimal, joint, comparisons, leads)
