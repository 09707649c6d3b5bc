"""The numbers behind the study's report: the parts' rows pooled by (condition, controller, seed), means with
95 % confidence intervals, paired comparisons judged by the study's one decision rule (statistics.Comparison,
Holm-corrected across the realistic world's family), the ideal world's runs judged by the same rule, the noise
paths, the mismatches one at a time against the surface's transfer function, lambda1 at a fixed gain, the Pareto
fronts, the control period, the large errors and the linear analysis against the flights.

Nothing here words a sentence (orchestrator.outputs.study_report does, from these structures), and nothing
is averaged over a failed run: a (condition, controller, seed) that did not finish is left out of every
comparison that needs it, and counted.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fmus.core.parameters import AxisIsmcGains, HelixParameters

from .analysis import agrees, measured_regime
from .compare import Case, Outcome, effective_gain, pareto_front
from .fronts import FrontLevel, Fronts, front_levels, fronts
from .feedforward import (CANDIDATES_RAD_S, QUICK_CANDIDATES_RAD_S, BandwidthChoice, FeedforwardLoop, NoiseSources,
                          Prediction, choose_bandwidth, noise_sources, predict)
from .linear import (axis_loop, critical_width, describing_function_limit_cycle, is_stable, loop_margins,
                     period_two_amplitude, random_input_gain, relay_cycle_reached, sampled_relay_limit_cycles, spectral_radius,
                     surface_transfer)
from .statistics import Comparison, Estimate, compare_paired, holm, mean_ci
from .study import ABLATION, CG, ISMC, NOMINAL, PID, SMOOTH, STA, WIDTH, WIND, StudyRun

DEG = 180.0 / math.pi
PERIOD_S = 1e-3
GAINS = AxisIsmcGains()
LAMBDA2 = GAINS.lambda2
HELIX = HelixParameters(smoothness=4)
#: the frequencies at which the helix drives each axis [rad/s]: the path's rate (roll, pitch) and the yaw's
AXIS_FREQUENCY = {"roll": HELIX.omega, "pitch": HELIX.omega, "yaw": HELIX.omega_psi}
#: the parts whose rows are pooled by (condition, controller, seed)
POOLED_PARTS = ("realistic", "mismatch", "sta", "pid", "wind", "wind_sta", "wind_pid")


@dataclass(frozen=True)
class Metric:
    name: str
    label: str
    unit: str
    scale: float  # from the metric's SI unit to `unit`
    lower_is_better: bool = True


METRICS: dict[str, Metric] = {m.name: m for m in (
    Metric("rmse_position_m", "position RMSE", "mm", 1e3),
    Metric("rmse_attitude_clean_rad", "attitude RMSE", "deg", DEG),
    Metric("rmse_attitude_rad", "attitude RMSE against the commanded angle", "deg", DEG),
    Metric("rmse_phi_clean_rad", "roll RMSE", "deg", DEG),
    Metric("rmse_phi_rad", "roll RMSE against the commanded angle", "deg", DEG),
    Metric("rmse_z_m", "height RMSE", "mm", 1e3),
    Metric("u2_rms_above_10hz", "roll-torque ripple", "mN m", 1e3),
    Metric("rotor_ripple_amplitude_rad_s", "rotor-speed ripple", "rad/s", 1.0),
    Metric("rotor_ripple_frequency_hz", "its frequency", "Hz", 1.0),
    Metric("rotor_tv_rate_rad_s2", "rotor TV rate", "rad/s^2", 1.0),
    Metric("u2_command_tv_rate", "TV rate of the commanded u2", "N m/s", 1.0),
    Metric("u2_tv_rate", "TV rate of u2", "N m/s", 1.0),
    Metric("saturation_share", "allocator saturated", "%", 100.0),
    Metric("max_attitude_error_rad", "largest attitude error", "deg", DEG),
    Metric("s_phi_ripple_amplitude_rad_s", "ripple of s_phi", "rad/s", 1.0),
    Metric("s_phi_rms_rad_s", "spread of s_phi (RMS)", "rad/s", 1.0),
    Metric("rms_attitude_difference_rad", "RMS of the mismatch's error signal", "deg", DEG),
)}
POSITION, ATTITUDE, COMMANDED = "rmse_position_m", "rmse_attitude_clean_rad", "rmse_attitude_rad"
TORQUE_RIPPLE, ROTOR_RIPPLE, S_SPREAD = "u2_rms_above_10hz", "rotor_ripple_amplitude_rad_s", "s_phi_rms_rad_s"
#: position leads (the vehicle's task), then the attitude against the noise-free command
TRACKING = (POSITION, ATTITUDE)
#: at the rotors first (model §19), then the torque
CHATTERING = (ROTOR_RIPPLE, TORQUE_RIPPLE)


def _ok(row: Mapping[str, Any]) -> bool:
    return row.get("status") == "ok"


def _finite(value: Any) -> bool:
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


# ---- the pool of paired runs ---------------------------------------------------------------------------------------
class Pool:
    """Rows keyed by (condition, controller, seed): the paired runs of a world. Every comparison it makes is kept in
    `family` (the realistic world's is Holm-corrected as one family; the ideal world's are exact)."""

    def __init__(self, rows: Iterable[Mapping[str, Any]], family: list[Comparison] | None = None) -> None:
        self.rows: dict[tuple[str, str], dict[Any, Mapping[str, Any]]] = {}
        for r in rows:
            self.rows.setdefault((str(r["condition"]), str(r["controller"])), {})[r.get("seed", 0)] = r
        self.family = family if family is not None else []
        self._made: dict[tuple, Comparison] = {}

    def has(self, condition: str, controller: str) -> bool:
        return (condition, controller) in self.rows

    def conditions(self) -> list[str]:
        return list(dict.fromkeys(c for c, _ in self.rows))

    def controllers(self, condition: str) -> list[str]:
        return [k for c, k in self.rows if c == condition]

    def values(self, condition: str, controller: str, metric: str) -> dict[Any, float]:
        """seed -> the metric of every run that finished (ok)."""
        return {s: float(r[metric]) for s, r in self.rows.get((condition, controller), {}).items()
                if _ok(r) and metric in r and _finite(r[metric])}

    def failures(self, condition: str, controller: str) -> list[Mapping[str, Any]]:
        return [r for r in self.rows.get((condition, controller), {}).values() if not _ok(r)]

    def runs(self, condition: str, controller: str) -> int:
        return len(self.rows.get((condition, controller), {}))

    def estimate(self, condition: str, controller: str, metric: str) -> Estimate | None:
        """The mean over the seeds with its 95 % CI (None with fewer than two finished runs)."""
        v = list(self.values(condition, controller, metric).values())
        return mean_ci(v, what=f"{controller}, {condition}, {metric}") if len(v) >= 2 else None

    def mean(self, condition: str, controller: str, metric: str) -> float:
        v = list(self.values(condition, controller, metric).values())
        return float(np.mean(v)) if v else math.nan

    def paired(self, a: tuple[str, str], b: tuple[str, str], metric: str, names: tuple[str, str] | None = None
               ) -> Comparison | None:
        """a against b over the seeds both finished, a and b each (condition, controller); None without a pair."""
        key = (a, b, metric, names)
        if key in self._made:
            return self._made[key]
        va, vb = self.values(*a, metric), self.values(*b, metric)
        seeds = [s for s in va if s in vb]
        if not seeds:
            return None
        na, nb = names or (a[1], b[1])
        lower = METRICS[metric].lower_is_better if metric in METRICS else True
        c = compare_paired([va[s] for s in seeds], [vb[s] for s in seeds], na, nb, lower_is_better=lower)
        self._made[key] = c
        self.family.append(c)
        return c


def pool_of(run: StudyRun, parts: Sequence[str] = POOLED_PARTS, family: list[Comparison] | None = None) -> Pool:
    return Pool((r for p in parts if p in run.results for r in run.rows(p)), family)


# ---- claims: one against others, a group against a group ---------------------------------------------------------
#: the outcomes of a Versus, the first group claimed better
OUTCOMES = ("holds", "holds in part", "equivalent", "undecided", "does not hold", "the reverse", "mixed", "missing")


@dataclass
class Versus:
    """Paired comparisons of `a` (a controller, or a group of them) with each of `b` on one metric."""

    condition: str
    metric: str
    a: tuple[str, ...]
    b: tuple[str, ...]
    pairs: list[Comparison]

    def _side(self, p: Comparison) -> str:
        """'win' (a's member better), 'loss', 'equivalent' or 'undecided' for one pair."""
        if p.winner is None:
            return "equivalent" if p.equivalent else "undecided"
        return "win" if p.winner in self.a else "loss"

    @property
    def wins(self) -> list[Comparison]:
        return [p for p in self.pairs if self._side(p) == "win"]

    @property
    def losses(self) -> list[Comparison]:
        return [p for p in self.pairs if self._side(p) == "loss"]

    @property
    def equivalents(self) -> list[Comparison]:
        return [p for p in self.pairs if self._side(p) == "equivalent"]

    @property
    def undecided(self) -> list[Comparison]:
        return [p for p in self.pairs if self._side(p) == "undecided"]

    @property
    def outcome(self) -> str:
        """holds (a better in every pair), holds in part (better in some, worse in none), equivalent (every pair
        within the margin), undecided (nothing decided beyond that), does not hold (worse in some, better in none),
        the reverse (worse in every pair), mixed (better in some, worse in others), missing (no pair)."""
        if not self.pairs:
            return "missing"
        n, w, lo = len(self.pairs), len(self.wins), len(self.losses)
        if w == n:
            return "holds"
        if lo == n:
            return "the reverse"
        if w and lo:
            return "mixed"
        if w:
            return "holds in part"
        if lo:
            return "does not hold"
        return "equivalent" if len(self.equivalents) == n else "undecided"


def versus(pool: Pool, condition: str, a: Sequence[str], b: Sequence[str], metric: str) -> Versus:
    """Every controller of `a` against every one of `b` in `condition` (the pairs that have runs)."""
    pairs = []
    for x in a:
        for y in b:
            if x != y and pool.has(condition, x) and pool.has(condition, y):
                p = pool.paired((condition, x), (condition, y), metric)
                if p is not None:
                    pairs.append(p)
    return Versus(condition, metric, tuple(a), tuple(b), pairs)


def best_set(pool: Pool, condition: str, controllers: Sequence[str], metric: str) -> list[str]:
    """The controllers that no other one beats on `metric` in `condition` (the decision of every pair)."""
    present = [c for c in controllers if pool.has(condition, c)]
    beaten = set()
    for i, x in enumerate(present):
        for y in present[i + 1:]:
            p = pool.paired((condition, x), (condition, y), metric)
            if p is not None and p.loser is not None:
                beaten.add(p.loser)
    return [c for c in present if c not in beaten]


@dataclass
class ClaimSet:
    """The paper's five claims (and the alternatives') checked in one condition of one world."""

    condition: str
    sign_tracks: dict[str, Versus]  # metric -> sign against the four approximations
    sat_quasi_track: dict[str, Versus]  # metric -> {sat, quasi} against {tanh, erf}
    sign_chatters: dict[str, Versus]  # metric -> the approximations against sign (lower chattering wins)
    sat_quasi_chatter: dict[str, Versus]
    best: dict[str, list[str]]  # metric -> the unbeaten controllers among the five
    alternatives: dict[str, dict[str, Versus]]  # STA / PID matched / sat k2=0 -> metric -> against sat


def claims(pool: Pool, condition: str, tracking: Sequence[str] = TRACKING,
           chattering: Sequence[str] = CHATTERING) -> ClaimSet:
    approximations = [f for f in SMOOTH if pool.has(condition, f)]
    return ClaimSet(
        condition,
        {m: versus(pool, condition, ["sign"], approximations, m) for m in tracking},
        {m: versus(pool, condition, ["sat", "quasi"], ["tanh", "erf"], m) for m in tracking},
        {m: versus(pool, condition, approximations, ["sign"], m) for m in chattering},
        {m: versus(pool, condition, ["sat", "quasi"], ["tanh", "erf"], m) for m in chattering},
        {m: best_set(pool, condition, list(ISMC), m) for m in (*tracking, *chattering)},
        {alt: {m: versus(pool, condition, [alt], ["sat"], m) for m in (*tracking, *chattering)}
         for alt in (STA, PID, ABLATION) if pool.has(condition, alt)})


# ---- conditions against the nominal one ---------------------------------------------------------------------------
@dataclass
class Effect:
    """What a condition does to one controller: paired (condition - nominal) over the same seeds."""

    condition: str
    controller: str
    metric: str
    difference: Comparison | None

    @property
    def relative(self) -> float:
        """The mean change over the nominal mean (NaN without a difference)."""
        d = self.difference
        return d.mean_difference / d.b_mean if d is not None and d.b_mean != 0 else math.nan


def effect(pool: Pool, condition: str, controller: str, metric: str, nominal: str = NOMINAL) -> Effect:
    return Effect(condition, controller, metric,
                  pool.paired((condition, controller), (nominal, controller), metric, (condition, nominal)))


# ---- one mismatch at a time: what the integral k2 removes ---------------------------------------------------------
AXIS_METRICS = {"roll": "rms_phi_difference_rad", "pitch": "rms_theta_difference_rad",
                "yaw": "rms_psi_difference_rad"}


@dataclass
class IntegralShare:
    """The share of a mismatch's attitude error signal e_mismatch(t) - e_nominal(t) that the integral k2 removes on
    one axis: 1 - RMS(with k2) / RMS(k2 = 0), per seed (one value in the ideal world), against the surface's
    1 - |T(jw)| at the helix's frequency on that axis."""

    world: str  # ideal | realistic
    condition: str
    axis: str
    with_k2_rad: float  # mean RMS of the difference signal
    without_k2_rad: float
    share: Estimate | float  # the removed share (an estimate over the seeds in the realistic world)
    predicted: float
    omega_rad_s: float

    @property
    def share_mean(self) -> float:
        return self.share.mean if isinstance(self.share, Estimate) else float(self.share)


def integral_shares(rows: Iterable[Mapping[str, Any]], world: str) -> list[IntegralShare]:
    """Every mismatch condition and axis of a part with difference metrics (sat and sat k2=0, the nominal left out)."""
    pool = Pool(rows)
    out = []
    for cond in pool.conditions():
        if cond == NOMINAL or not (pool.has(cond, "sat") and pool.has(cond, ABLATION)):
            continue
        for axis, metric in AXIS_METRICS.items():
            w, wo = pool.values(cond, "sat", metric), pool.values(cond, ABLATION, metric)
            seeds = [s for s in w if s in wo and wo[s] > 0.0]
            if not seeds:
                continue
            shares = [1.0 - w[s] / wo[s] for s in seeds]
            share: Estimate | float = mean_ci(shares, what=f"k2 share, {cond}, {axis}") if len(shares) >= 2 \
                else shares[0]
            omega = AXIS_FREQUENCY[axis]
            out.append(IntegralShare(world, cond, axis, float(np.mean([w[s] for s in seeds])),
                                     float(np.mean([wo[s] for s in seeds])), share,
                                     1.0 - surface_transfer(GAINS, omega), omega))
    return out


# ---- lambda1: the margin against the gain ---------------------------------------------------------------------------
@dataclass
class Lambda1Point:
    condition: str
    kind: str  # sign | sat, fixed w | sat, fixed lambda
    lambda1: float
    width: float | None
    label: str
    attitude: Estimate | None
    rotor_ripple: Estimate | None
    s_spread: float  # mean RMS of s_phi [rad/s]
    versus_one: Comparison | None  # this lambda1 against lambda1 = 1 of the same kind (sat: fixed w at 1)
    failed: int
    bound_Nm: float  # I lambda1

    @property
    def gain(self) -> float:
        """The law's gain on s at the measured spread (lambda2 + lambda1 N(sigma_s), N the random-input
        describing function) [1/s]; NaN without a spread."""
        if not (self.s_spread > 0.0):
            return math.nan
        return LAMBDA2 + self.lambda1 * random_input_gain(self.kind.split(",")[0], self.width or 0.0, self.s_spread)

    @property
    def linear_gain(self) -> float:
        """The gain inside the layer (lambda2 + lambda1 / w; NaN for sign)."""
        return LAMBDA2 + self.lambda1 / self.width if self.width else math.nan


def lambda1_points(run: StudyRun, family: list[Comparison], inertia: float = 7.5e-3) -> list[Lambda1Point]:
    points = []
    for part_name in ("lambda1", "lambda1_exact"):
        if part_name not in run.results:
            continue
        part = run.plan.part(part_name)
        pool = Pool(run.rows(part_name), family if part_name == "lambda1" else None)
        meaning = part.meaning
        reference = {kind: next((lab for lab, m in meaning.items() if m["lambda1"] == 1.0 and
                                 (m["kind"] == kind or (kind == "sat, fixed lambda" and m["kind"] == "sat, fixed w"))),
                                None) for kind in ("sign", "sat, fixed w", "sat, fixed lambda")}
        for condition in dict(part.axes)["condition"]:
            for label, m in meaning.items():
                ref = reference[m["kind"]]
                vs = None if ref is None or ref == label else pool.paired(
                    (condition, label), (condition, ref), ATTITUDE, (f"lambda1 = {m['lambda1']:g}", "lambda1 = 1"))
                att = pool.estimate(condition, label, ATTITUDE)
                if att is None and pool.values(condition, label, ATTITUDE):  # one deterministic flight
                    v = list(pool.values(condition, label, ATTITUDE).values())[0]
                    att = Estimate(v, v, v, 0.0, 1, 0.95)
                rotor = pool.estimate(condition, label, ROTOR_RIPPLE)
                if rotor is None and pool.values(condition, label, ROTOR_RIPPLE):
                    v = list(pool.values(condition, label, ROTOR_RIPPLE).values())[0]
                    rotor = Estimate(v, v, v, 0.0, 1, 0.95)
                points.append(Lambda1Point(condition, m["kind"], m["lambda1"], m["width"], label, att, rotor,
                                           pool.mean(condition, label, S_SPREAD), vs,
                                           len(pool.failures(condition, label)), inertia * m["lambda1"]))
    return points


# ---- the width under realism ----------------------------------------------------------------------------------------
@dataclass
class WidthPoint:
    width: float
    label: str
    attitude: Estimate | None
    ripple: Estimate | None
    failed: int


@dataclass
class WidthFront:
    points: list[WidthPoint]
    best: WidthPoint | None  # the lowest mean attitude RMSE
    against_best: dict[str, Comparison]  # label -> (that width - the best), attitude


def realistic_front(run: StudyRun, family: list[Comparison]) -> WidthFront:
    part = run.plan.part("pareto_realistic")
    rows = [dict(r, condition=NOMINAL) for r in run.rows("pareto_realistic")]
    pool = Pool(rows, family)
    points = [WidthPoint(m["width"], label, pool.estimate(NOMINAL, label, ATTITUDE),
                         pool.estimate(NOMINAL, label, TORQUE_RIPPLE), len(pool.failures(NOMINAL, label)))
              for label, m in sorted(part.meaning.items(), key=lambda kv: kv[1]["width"])]
    done = [p for p in points if p.attitude is not None]
    best = min(done, key=lambda p: p.attitude.mean if p.attitude is not None else math.inf) if done else None
    against = {}
    if best is not None:
        for p in done:
            if p is not best:
                d = pool.paired((NOMINAL, p.label), (NOMINAL, best.label), ATTITUDE,
                                (f"w = {p.width:g}", f"w = {best.width:g}"))
                if d is not None:
                    against[p.label] = d
    return WidthFront(points, best, against)


# ---- the iso-chattering fronts -----------------------------------------------------------------------------------
#: what the fronts read of each run: tracking, the ripple, and the spread of s (the gain on s it implies)
FRONT_METRICS = (POSITION, ATTITUDE, ROTOR_RIPPLE, S_SPREAD)
#: E|z|^1.5 of a standard Gaussian z: the STA's random-input gain alpha E|s|^1.5 / sigma^2 = alpha E|z|^1.5 / sqrt(sigma)
GAUSS_ABS_MOMENT_1_5 = 2.0 ** 0.75 * math.gamma(1.25) / math.sqrt(math.pi)


def iso_fronts(run: StudyRun) -> Fronts | None:
    """The fronts of every family the study flew (study.FRONT_FAMILIES: the ISMC's rows are pareto_realistic's),
    position and clean attitude RMSE against the rotor ripple; None with fewer than two families."""
    from .study import FRONT_FAMILIES

    levels: dict[str, list[FrontLevel]] = {}
    for family, (_, part_name) in FRONT_FAMILIES.items():
        if part_name not in run.results:
            continue
        meaning = run.plan.part(part_name).meaning
        parameters = {label: float(m.get("width", m.get("parameter", math.nan))) for label, m in meaning.items()}
        levels[family] = front_levels(run.rows(part_name), family, parameters, FRONT_METRICS)
    return fronts(levels, TRACKING, ROTOR_RIPPLE) if len(levels) >= 2 else None


def gain_on_s(level: FrontLevel) -> float:
    """The law's gain on the sliding variable s at the level's measured spread of s_phi [1/s] (the random-input
    describing function, model §18): the PID's lambda (a linear law); the ISMC's lambda2 + lambda1 N_sat(sigma); the
    STA's lambda2 + alpha E|z|^1.5 / sqrt(sigma). NaN for the LQG and INDI (no surface) or without a spread."""
    from fmus.core.sta import levant_gains

    if level.family == "PID":
        return level.parameter
    sigma = level.mean(S_SPREAD)
    if not sigma > 0.0:
        return math.nan
    if level.family == "ISMC":
        return LAMBDA2 + GAINS.lambda1 * random_input_gain("sat", level.parameter, sigma)
    if level.family == "STA":
        alpha, _ = levant_gains(level.parameter)
        return LAMBDA2 + alpha * GAUSS_ABS_MOMENT_1_5 / math.sqrt(sigma)
    return math.nan


def lqg_crossover(level: FrontLevel) -> float:
    """The roll loop's gain crossover of an LQG level's design [rad/s] (design_lqg's margins); NaN for others."""
    if level.family != "LQG":
        return math.nan
    from .study import lqg_design

    return float(lqg_design(level.parameter).margins[0].crossover_rad_s)


# ---- where the noise enters ------------------------------------------------------------------------------------------
NOISE_METRICS = (POSITION, ATTITUDE, COMMANDED, TORQUE_RIPPLE, ROTOR_RIPPLE, S_SPREAD)
#: a sensor case of the noise paths -> the model's noise sources without it (None: the model does not cover it)
MODEL_CASES: dict[str, tuple[str, ...] | None] = {
    "all sensors": (), "no position or velocity noise": ("command",), "no attitude noise": ("attitude",),
    "no gyro noise": ("gyro",), "exact sensors": ("command", "attitude", "gyro"),
    "no position noise": None, "no velocity noise": None, "no gyro bias walk": None,
    "no position or velocity delay": None,
}


@dataclass
class NoiseCase:
    label: str  # as in the part
    sensors: str  # the sensor case
    omega_f: float  # the filter's bandwidth it flew [rad/s]
    estimates: dict[str, Estimate | None]  # metric -> mean over the seeds
    against_all: dict[str, Comparison]  # metric -> (this case - all sensors at the same omega_f)
    predicted: Prediction | None  # the feed-forward model's prediction for roll


@dataclass
class NoisePaths:
    cases: list[NoiseCase]
    omega_f: float  # the realistic world's bandwidth (after the fix)
    dominant: str | None  # the change of one or two sensor groups that lowers the torque ripple most
    dominant_share: float  # the share of the torque ripple it removes

    def case(self, sensors: str, omega_f: float) -> NoiseCase | None:
        return next((c for c in self.cases if c.sensors == sensors and math.isclose(c.omega_f, omega_f)), None)


#: the changes of one or two sensor groups among which the dominant path is named (the largest drop of the ripple)
CHANGES = ("no position noise", "no velocity noise", "no position or velocity noise", "no position or velocity delay",
           "no attitude noise", "no gyro noise", "no gyro bias walk")


def noise_paths(run: StudyRun, family: list[Comparison], omega_f: float, sources: NoiseSources | None = None
                ) -> NoisePaths | None:
    if "noise_paths" not in run.results:
        return None
    part = run.plan.part("noise_paths")
    rows = [dict(r, condition=r["sensors"]) for r in run.rows("noise_paths")]
    pool = Pool(rows, family)
    sources = sources or noise_sources()
    cases = []
    for label, m in part.meaning.items():
        w = m["omega_f"] if m["omega_f"] is not None else omega_f
        base = "all sensors" if m["omega_f"] is None else f"all sensors, omega_f {m['omega_f']:g}"
        est = {k: pool.estimate(label, "sat", k) for k in NOISE_METRICS}
        vs = {}
        if label != base and pool.has(base, "sat"):
            for k in (ATTITUDE, TORQUE_RIPPLE, ROTOR_RIPPLE):
                c = pool.paired((label, "sat"), (base, "sat"), k, (label, base))
                if c is not None:
                    vs[k] = c
        off = MODEL_CASES.get(m["sensors"])
        pred = predict(FeedforwardLoop(omega_f=w), sources.without(*off), stop_time=run.plan.part("noise_paths")
                       .stop_time) if off is not None else None
        cases.append(NoiseCase(label, m["sensors"], w, est, vs, pred))
    after = [c for c in cases if math.isclose(c.omega_f, omega_f) and c.sensors in CHANGES
             and TORQUE_RIPPLE in c.against_all]
    dominant, share = None, math.nan
    if after:
        best = min(after, key=lambda c: c.against_all[TORQUE_RIPPLE].mean_difference)
        d = best.against_all[TORQUE_RIPPLE]
        if d.mean_difference < 0.0:
            dominant, share = best.sensors, -d.mean_difference / d.b_mean
    return NoisePaths(cases, omega_f, dominant, share)


# ---- the control period -------------------------------------------------------------------------------------------
@dataclass
class PeriodPoint:
    period_s: float
    controller: str
    estimates: dict[str, Estimate | None]
    phase_margin_deg: float  # the roll loop of sat at w = 0.01 with the 20 ms motor (nan for sign)
    sensitivity_peak: float
    onset_width: float  # the width below which the loop is unstable at this period


def period_points(run: StudyRun) -> list[PeriodPoint]:
    if "sample_period" not in run.results:
        return []
    part = run.plan.part("sample_period")
    pool = Pool(dict(r, condition=r["Tc"]) for r in run.rows("sample_period"))
    out = []
    for label, m in part.meaning.items():
        T = m["period_s"]
        loop = axis_loop("roll", "sat", WIDTH, T, 0.02)
        margins = loop_margins(loop)
        for c in pool.controllers(label):
            out.append(PeriodPoint(T, c, {k: pool.estimate(label, c, k) for k in (POSITION, ATTITUDE, TORQUE_RIPPLE,
                                                                                    ROTOR_RIPPLE)},
                                   margins.phase_margin_deg if margins.stable else math.nan,
                                   margins.sensitivity_peak, critical_width(loop)))
    return out


# ---- large errors and saturation ------------------------------------------------------------------------------------
LARGE_METRICS = ("saturation_share", "max_attitude_error_rad", POSITION, ATTITUDE, "rmse_z_m")


@dataclass
class LargeCase:
    condition: str
    controller: str
    estimates: dict[str, Estimate | None]
    failed: int


def large_cases(run: StudyRun) -> list[LargeCase]:
    if "large_error" not in run.results:
        return []
    pool = Pool(run.rows("large_error"))
    return [LargeCase(cond, c, {k: pool.estimate(cond, c, k) for k in LARGE_METRICS}, len(pool.failures(cond, c)))
            for cond in pool.conditions() for c in pool.controllers(cond)]


# ---- the ideal world -------------------------------------------------------------------------------------------------
#: the ideal comparison's controller labels -> (function, width)
IDEAL_CONTROLLERS = {"sign": ("sign", None), "sat": ("sat", 0.01), "quasi": ("quasi", 0.01), "tanh": ("tanh", 0.01),
                     "erf": ("erf", 0.01), "tanh w=1": ("tanh", 1.0), "erf w=1": ("erf", 1.0),
                     "erf gain-matched": ("erf", 0.01 * 2.0 / math.sqrt(math.pi))}
#: the comparisons of the ideal world: name -> controller label per function
IDEAL_SETS = {"as printed": {"sign": "sign", "sat": "sat", "quasi": "quasi", "tanh": "tanh w=1", "erf": "erf w=1"},
              "gain-matched": {"sign": "sign", "sat": "sat", "quasi": "quasi", "tanh": "tanh", "erf": "erf gain-matched"},
              "at one width": {"sign": "sign", "sat": "sat", "quasi": "quasi", "tanh": "tanh", "erf": "erf"}}
#: the ideal contexts of the claims: (setting, comparison) -> the condition's name in the ideal pool
IDEAL_CONTEXTS = {("paper-literal", "as printed"): "ideal, paper-literal", ("default", "at one width"): "ideal, default"}
#: the ideal world judges chattering by u2's TV rate (no motor, no rotor ripple)
IDEAL_CHATTERING = ("u2_tv_rate",)


def outcome_of(row: Mapping[str, Any], function: str, width: float | None, period: float = PERIOD_S) -> Outcome:
    """A study row as a `compare` outcome (so that compare's report words its tables)."""
    return Outcome.from_row(Case(function, width, period), "", {**row, "reason": row.get("message", "")})


@dataclass
class IdealComparison:
    setting: str  # paper-literal | default
    name: str  # as printed | gain-matched | at one width
    runs: dict[str, Outcome]  # function -> outcome
    gains: dict[str, float]  # function -> effective lambda


def ideal_comparisons(run: StudyRun, lambda1: float = 1.0) -> list[IdealComparison]:
    rows = {(r["setting"], r["controller"]): r for r in run.rows("ideal_comparison")}
    out = []
    for setting in ("paper-literal", "default"):
        for name, chosen in IDEAL_SETS.items():
            if setting == "paper-literal" and name == "at one width":
                continue  # the paper prints tanh(s) and erf(s): at one width is our extension
            if setting == "default" and name == "as printed":
                continue
            runs, gains = {}, {}
            for function, label in chosen.items():
                if (setting, label) in rows:
                    f, w = IDEAL_CONTROLLERS[label]
                    runs[function] = outcome_of(rows[(setting, label)], f, w)
                    gains[function] = effective_gain(f, w, lambda1, LAMBDA2)
            out.append(IdealComparison(setting, name, runs, gains))
    return out


def ideal_pool(run: StudyRun) -> Pool:
    """The ideal world's runs as a pool of one seed each, with the functions of each context under their own names
    (the comparisons are exact: no noise)."""
    rows = {(r["setting"], r["controller"]): r for r in run.rows("ideal_comparison")}
    pooled = []
    for (setting, name), condition in IDEAL_CONTEXTS.items():
        for function, label in IDEAL_SETS[name].items():
            if (setting, label) in rows:
                pooled.append(dict(rows[(setting, label)], condition=condition, controller=function, seed=0))
    return Pool(pooled)


@dataclass
class FrontPoint:
    function: str
    width: float
    lambda1: float
    gain: float  # lambda = lambda2 + lambda1 c / w
    attitude: float  # rad
    chattering: float  # TV rate of u2 [N m/s]
    regime: str  # smooth | chatters | diverged | failed


@dataclass
class IdealFronts:
    points: list[FrontPoint]
    sign: dict[float, FrontPoint]  # lambda1 -> sign's point
    onset: dict[float, float]  # lambda1 -> the onset width lambda1 Tc / (2 - (k1 + lambda2) Tc)
    best: dict[tuple[float, str], FrontPoint]  # (lambda1, function) -> the smooth point of least attitude RMSE
    spread_at_equal_gain: float  # the largest relative spread of attitude RMSE among sat, quasi, tanh at one (lambda1, w)
    off_sat_curve: float  # the largest relative distance of any smooth point from sat's curve (attitude vs lambda)

    def front(self, lambda1: float, function: str) -> list[FrontPoint]:
        pts = [p for p in self.points if p.lambda1 == lambda1 and p.function == function and p.regime == "smooth"]
        return [pts[i] for i in pareto_front([(p.chattering, p.attitude) for p in pts])]


def ideal_fronts(run: StudyRun) -> IdealFronts:
    part = run.plan.part("pareto_ideal")
    points: list[FrontPoint] = []
    sign: dict[float, FrontPoint] = {}  # lambda1 -> sign's point
    for r in run.rows("pareto_ideal"):
        l1 = float(r["lambda1"])
        label = r["controller"]
        o = outcome_of(r, "sign" if label == "sign" else part.meaning[label]["function"],
                       None if label == "sign" else part.meaning[label]["width"])
        regime = o.regime()
        p = FrontPoint(o.case.function, o.case.width or math.nan, l1, effective_gain(o.case.function, o.case.width, l1,
                       LAMBDA2), o.attitude_rmse_rad() if o.ok else math.nan, o.tv_rate() if o.ok else math.nan, regime)
        (sign.__setitem__(l1, p) if label == "sign" else points.append(p))
    lambdas = sorted({p.lambda1 for p in points})
    best = {}
    for l1 in lambdas:
        for f in SMOOTH:
            smooth = [p for p in points if p.lambda1 == l1 and p.function == f and p.regime == "smooth"]
            if smooth:
                best[(l1, f)] = min(smooth, key=lambda p: p.attitude)
    spread = 0.0
    for l1 in lambdas:
        for w in sorted({p.width for p in points}):
            same = [p.attitude for p in points if p.lambda1 == l1 and p.width == w and p.function in ("sat", "quasi", "tanh")
                    and p.regime == "smooth"]
            if len(same) >= 2:
                spread = max(spread, max(same) / min(same) - 1.0)
    off = 0.0
    for l1 in lambdas:
        sat = sorted((p.gain, p.attitude) for p in points if p.lambda1 == l1 and p.function == "sat" and p.regime == "smooth")
        if len(sat) < 2:
            continue
        g, a = np.log([s[0] for s in sat]), np.log([s[1] for s in sat])
        for p in points:
            if p.lambda1 == l1 and p.function != "sat" and p.regime == "smooth" and g[0] <= math.log(p.gain) <= g[-1]:
                off = max(off, abs(p.attitude / math.exp(float(np.interp(math.log(p.gain), g, a))) - 1.0))
    onsets = {l1: period_two_amplitude(AxisIsmcGains(lambda1=l1), PERIOD_S) for l1 in lambdas}
    return IdealFronts(points, sign, onsets, best, spread, off)


# ---- the linear analysis against the flights with the motor block -------------------------------------------------
@dataclass
class CheckPoint:
    tau_m: float
    width: float
    predicted_stable: bool
    critical_width: float
    spectral_radius: float
    ripple_over_width: float
    regime: str
    agrees: bool | None


@dataclass
class SignCycle:
    """sign's limit cycle at one tau_m, predicted and measured like with like: the describing function's amplitude
    is that of the fundamental (against the measured fundamental), the exact cycle's is a peak (against the
    measured peak)."""

    tau_m: float
    df_frequency_hz: float
    df_amplitude_rad_s: float  # of the fundamental
    family_hz: tuple[float, float]  # the exact periodic solutions' frequency range
    reached_frequency_hz: float  # the cycle a run of the sampled linear loop settles on
    reached_peak_rad_s: float  # its peak |s|
    measured_frequency_hz: float
    measured_fundamental_rad_s: float
    measured_peak_rad_s: float  # half the peak-to-peak of s_phi


@dataclass
class MotorCheck:
    points: list[CheckPoint]
    cycles: list[SignCycle] = field(default_factory=list)

    @property
    def agreeing(self) -> int:
        return sum(1 for p in self.points if p.agrees)

    @property
    def judged(self) -> int:
        return sum(1 for p in self.points if p.agrees is not None)


def motor_check(run: StudyRun) -> MotorCheck:
    part = run.plan.part("motor_check")
    points, cycles = [], []
    for r in run.rows("motor_check"):
        tau = float(r["tau_m"])
        if r["controller"] == "sign":
            loop = axis_loop("roll", "sign", 1.0, PERIOD_S, tau)
            df = describing_function_limit_cycle(loop)
            family = [c.frequency_hz for c in sampled_relay_limit_cycles(loop)]
            reached = relay_cycle_reached(loop, 0.02)

            def got(name: str, row: Mapping[str, Any] = r) -> float:
                return float(row[name]) if _ok(row) and name in row and _finite(row[name]) else math.nan

            cycles.append(SignCycle(tau, df.frequency_hz if df else math.nan, df.amplitude_rad_s if df else math.nan,
                                    (min(family), max(family)) if family else (math.nan, math.nan),
                                    reached.frequency_hz if reached else math.nan,
                                    reached.amplitude_rad_s if reached else math.nan,
                                    got("s_phi_ripple_frequency_hz"), got("s_phi_fundamental_rad_s"),
                                    got("s_phi_peak_rad_s")))
            continue
        width = part.meaning[r["controller"]]["width"]
        loop = axis_loop("roll", "sat", width, PERIOD_S, tau)
        stable = is_stable(loop)
        regime = measured_regime(r, "sat", width)
        ripple = float(r["s_phi_ripple_amplitude_rad_s"]) / width if _ok(r) else math.nan
        points.append(CheckPoint(tau, width, stable, critical_width(loop), spectral_radius(loop), ripple, regime,
                                 agrees(stable, regime)))
    points.sort(key=lambda p: (p.tau_m, p.width))
    cycles.sort(key=lambda c: c.tau_m)
    return MotorCheck(points, cycles)


# ---- everything ----------------------------------------------------------------------------------------------------
@dataclass
class Findings:
    run: StudyRun
    pool: Pool
    ideal: list[IdealComparison]
    ideal_pool: Pool
    ideal_claims: dict[str, ClaimSet]  # ideal context -> the claims there (exact)
    fronts: IdealFronts
    ideal_shares: list[IntegralShare]
    check: MotorCheck
    claims: dict[str, ClaimSet]  # condition -> the claims there (nominal, CG, wind)
    effects: list[Effect]  # each condition against nominal, per controller, on the attitude and the position
    shares: list[IntegralShare]  # the realistic world's
    lambda1: list[Lambda1Point]
    width_front: WidthFront
    noise: NoisePaths | None = None
    periods: list[PeriodPoint] = field(default_factory=list)
    large: list[LargeCase] = field(default_factory=list)
    family: list[Comparison] = field(default_factory=list)  # every realistic comparison, Holm-corrected together
    bandwidth: BandwidthChoice | None = None  # the desired-angle filter's bandwidth against the noise's spectrum
    omega_f: float = math.nan  # the bandwidth the realistic world flies
    iso: Fronts | None = None  # the iso-chattering fronts (their own Holm family)


def findings(run: StudyRun, omega_f: float | None = None) -> Findings:
    """Every number the report states, from the parts' rows; `omega_f` the realistic world's filter bandwidth
    (default: fmus.core.realistic_loop.REALISTIC_OMEGA_F)."""
    if omega_f is None:
        from fmus.core.realistic_loop import REALISTIC_OMEGA_F

        omega_f = REALISTIC_OMEGA_F
    family: list[Comparison] = []
    pool = pool_of(run, family=family)
    conditions = pool.conditions()
    compared = [c for c in conditions if c in (NOMINAL, CG, WIND)]
    effects = [effect(pool, c, k, m) for c in conditions if c not in (NOMINAL, WIND)
               for k in pool.controllers(c) if pool.has(NOMINAL, k) for m in (POSITION, ATTITUDE)]
    ipool = ideal_pool(run)
    ideal_claims = {c: claims(ipool, c, TRACKING, IDEAL_CHATTERING) for c in ipool.conditions()}
    f = Findings(run, pool, ideal_comparisons(run), ipool, ideal_claims, ideal_fronts(run),
                 integral_shares(run.rows("ideal_mismatch"), "ideal"), motor_check(run),
                 {c: claims(pool, c) for c in compared}, effects,
                 integral_shares(run.rows("mismatch"), "realistic") if "mismatch" in run.results else [],
                 lambda1_points(run, family), realistic_front(run, family),
                 noise_paths(run, family, omega_f), period_points(run), large_cases(run), family)
    f.omega_f = omega_f
    f.iso = iso_fronts(run)
    stop = run.plan.part("noise_paths").stop_time if "noise_paths" in run.results else 10.0
    f.bandwidth = choose_bandwidth(noise_sources(), candidates=QUICK_CANDIDATES_RAD_S if run.plan.quick
                                   else CANDIDATES_RAD_S, stop_time=stop)
    holm(family)
    return f
