"""The numbers behind the study's report: the parts' rows pooled by (condition, controller, seed), means with
95 % confidence intervals, paired differences and what each allows one to claim (SPEC §19), the ideal world's
comparisons as `compare` outcomes, the Pareto fronts, and the linear analysis against the flights.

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

from .analysis import agrees, measured_regime
from .compare import Case, Outcome, effective_gain, onset_width, pareto_front
from .linear import axis_loop, critical_width, describing_function_limit_cycle, is_stable, sampled_relay_limit_cycles, \
    spectral_radius
from .statistics import Estimate, PairedDifference, mean_ci, paired_difference
from .study import ABLATION, CG, ISMC, NOMINAL, PID, SMOOTH, STA, StudyRun

DEG = 180.0 / math.pi
PERIOD_S = 1e-3
LAMBDA2 = 5.0
#: the parts whose rows are pooled by (condition, controller, seed)
POOLED_PARTS = ("realistic", "mismatch", "sta", "pid", "wind", "wind_sta", "wind_pid")


@dataclass(frozen=True)
class Metric:
    name: str
    label: str
    unit: str
    scale: float  # from the metric's SI unit to `unit`


METRICS: dict[str, Metric] = {m.name: m for m in (
    Metric("rmse_attitude_rad", "attitude RMSE", "deg", DEG),
    Metric("rmse_phi_rad", "roll RMSE", "deg", DEG),
    Metric("rmse_position_m", "position RMSE", "mm", 1e3),
    Metric("u2_rms_above_10hz", "roll-torque ripple (RMS > 10 Hz)", "mN m", 1e3),
    Metric("rotor_ripple_amplitude_rad_s", "rotor-speed ripple", "rad/s", 1.0),
    Metric("rotor_ripple_frequency_hz", "its frequency", "Hz", 1.0),
    Metric("rotor_tv_rate_rad_s2", "rotor TV rate", "rad/s^2", 1.0),
    Metric("u2_command_tv_rate", "TV rate of the commanded u2", "N m/s", 1.0),
    Metric("u2_tv_rate", "TV rate of u2 at the rotors", "N m/s", 1.0),
    Metric("saturation_share", "allocator saturated", "%", 100.0),
    Metric("s_phi_ripple_amplitude_rad_s", "ripple of s_phi", "rad/s", 1.0),
)}
ATTITUDE, POSITION, TORQUE_RIPPLE, ROTOR_RIPPLE = ("rmse_attitude_rad", "rmse_position_m", "u2_rms_above_10hz",
                                                   "rotor_ripple_amplitude_rad_s")


def _ok(row: Mapping[str, Any]) -> bool:
    return row.get("status") == "ok"


# ---- the pool of realistic runs --------------------------------------------------------------------------------
class Pool:
    """Rows keyed by (condition, controller, seed): the paired runs of the realistic parts."""

    def __init__(self, rows: Iterable[Mapping[str, Any]]) -> None:
        self.rows: dict[tuple[str, str], dict[Any, Mapping[str, Any]]] = {}
        for r in rows:
            self.rows.setdefault((str(r["condition"]), str(r["controller"])), {})[r["seed"]] = r

    def has(self, condition: str, controller: str) -> bool:
        return (condition, controller) in self.rows

    def conditions(self) -> list[str]:
        return list(dict.fromkeys(c for c, _ in self.rows))

    def controllers(self, condition: str) -> list[str]:
        return [k for c, k in self.rows if c == condition]

    def values(self, condition: str, controller: str, metric: str) -> dict[Any, float]:
        """seed -> the metric of every run that finished (ok)."""
        return {s: float(r[metric]) for s, r in self.rows.get((condition, controller), {}).items()
                if _ok(r) and math.isfinite(float(r[metric]))}

    def failures(self, condition: str, controller: str) -> list[Mapping[str, Any]]:
        return [r for r in self.rows.get((condition, controller), {}).values() if not _ok(r)]

    def runs(self, condition: str, controller: str) -> int:
        return len(self.rows.get((condition, controller), {}))

    def estimate(self, condition: str, controller: str, metric: str) -> Estimate | None:
        """The mean over the seeds with its 95 % CI (None with fewer than two finished runs)."""
        v = list(self.values(condition, controller, metric).values())
        return mean_ci(v, what=f"{controller}, {condition}, {metric}") if len(v) >= 2 else None

    def paired(self, a: tuple[str, str], b: tuple[str, str], metric: str, names: tuple[str, str] | None = None,
               lower_is_better: bool = True) -> PairedDifference | None:
        """a - b over the seeds both finished, a and b each (condition, controller); None below two pairs."""
        va, vb = self.values(*a, metric), self.values(*b, metric)
        seeds = [s for s in va if s in vb]
        if len(seeds) < 2:
            return None
        na, nb = names or (a[1], b[1])
        return paired_difference([va[s] for s in seeds], [vb[s] for s in seeds], na, nb,
                                 lower_is_better=lower_is_better)


def pool_of(run: StudyRun, parts: Sequence[str] = POOLED_PARTS) -> Pool:
    return Pool(r for p in parts if p in run.results for r in run.rows(p))


# ---- claims: one against others, a group against a group ---------------------------------------------------------
@dataclass
class Versus:
    """Paired comparisons of `a` (a controller, or a group of them) with each of `others` on one metric."""

    condition: str
    metric: str
    a: tuple[str, ...]
    b: tuple[str, ...]
    pairs: list[PairedDifference]

    @property
    def wins(self) -> list[PairedDifference]:
        return [p for p in self.pairs if p.winner in self.a]

    @property
    def losses(self) -> list[PairedDifference]:
        return [p for p in self.pairs if p.winner is not None and p.winner not in self.a]

    @property
    def ties(self) -> list[PairedDifference]:
        return [p for p in self.pairs if p.winner is None]

    @property
    def outcome(self) -> str:
        """'holds' (a wins every pair), 'partly' (some, none lost), 'reverse' (a loses every pair), 'mixed' (wins and
        losses), 'tie' (no pair distinguishable), 'missing' (no pair could be formed)."""
        if not self.pairs:
            return "missing"
        w, lo = len(self.wins), len(self.losses)
        if w == len(self.pairs):
            return "holds"
        if lo == len(self.pairs):
            return "reverse"
        if w and lo:
            return "mixed"
        if w:
            return "partly"
        if lo:
            return "partly reverse"
        return "tie"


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
    """The controllers that no other one beats (paired, CI excluding 0) on `metric` in `condition`."""
    present = [c for c in controllers if pool.has(condition, c)]
    beaten = set()
    for x in present:
        for y in present:
            if x < y:
                p = pool.paired((condition, x), (condition, y), metric)
                if p is not None and p.winner is not None:
                    beaten.add(y if p.winner == x else x)
    return [c for c in present if c not in beaten]


@dataclass
class ClaimSet:
    """The paper's five claims (and the alternatives') checked in one realistic condition."""

    condition: str
    sign_tracks: dict[str, Versus]  # metric -> sign against the four approximations
    sat_quasi_track: dict[str, Versus]  # metric -> {sat, quasi} against {tanh, erf}
    sign_chatters: dict[str, Versus]  # metric -> the approximations against sign (lower chattering wins)
    sat_quasi_chatter: dict[str, Versus]
    best: dict[str, list[str]]  # metric -> the unbeaten controllers among the five
    alternatives: dict[str, dict[str, Versus]]  # STA / PID matched / sat k2=0 -> metric -> against sat


TRACKING = (ATTITUDE, POSITION)
CHATTERING = (TORQUE_RIPPLE, ROTOR_RIPPLE)


def claims(pool: Pool, condition: str) -> ClaimSet:
    approximations = [f for f in SMOOTH if pool.has(condition, f)]
    return ClaimSet(
        condition,
        {m: versus(pool, condition, ["sign"], approximations, m) for m in TRACKING},
        {m: versus(pool, condition, ["sat", "quasi"], ["tanh", "erf"], m) for m in TRACKING},
        {m: versus(pool, condition, approximations, ["sign"], m) for m in CHATTERING},
        {m: versus(pool, condition, ["sat", "quasi"], ["tanh", "erf"], m) for m in CHATTERING},
        {m: best_set(pool, condition, list(ISMC), m) for m in (*TRACKING, *CHATTERING)},
        {alt: {m: versus(pool, condition, [alt], ["sat"], m) for m in (*TRACKING, *CHATTERING)}
         for alt in (STA, PID, ABLATION) if pool.has(condition, alt)})


# ---- conditions against the nominal one; the k2 ablation -----------------------------------------------------------
@dataclass
class Effect:
    """What a condition does to one controller: paired (condition - nominal) over the same seeds."""

    condition: str
    controller: str
    metric: str
    difference: PairedDifference | None

    @property
    def relative(self) -> float:
        """The mean change over the nominal mean (NaN without a difference)."""
        d = self.difference
        return d.difference.mean / d.b_mean.mean if d is not None and d.b_mean.mean != 0 else math.nan

    @property
    def significant(self) -> bool:
        return self.difference is not None and self.difference.difference.excludes(0.0)


def effect(pool: Pool, condition: str, controller: str, metric: str, nominal: str = NOMINAL) -> Effect:
    return Effect(condition, controller, metric,
                  pool.paired((condition, controller), (nominal, controller), metric, (condition, nominal)))


@dataclass
class Ablation:
    """The mismatch's effect on attitude with the integral (sat) and without it (sat k2=0): `contrast` is, per seed,
    (sat's change) - (k2=0's change), so the integral absorbs the mismatch when |sat's| < |k2=0's| significantly."""

    condition: str
    with_k2: Effect
    without_k2: Effect
    contrast: Estimate | None

    #: the integral "absorbs" a mismatch when it removes at least this share of the change k2 = 0 sees
    MOST = 0.5

    @property
    def removed_share(self) -> float:
        """1 - |sat's mean change| / |k2=0's|: the share of the mismatch's effect that the integral removes
        (negative: it adds to it); NaN without both changes."""
        w, wo = self.with_k2.difference, self.without_k2.difference
        if w is None or wo is None or wo.difference.mean == 0.0:
            return math.nan
        return 1.0 - abs(w.difference.mean) / abs(wo.difference.mean)

    @property
    def outcome(self) -> str:
        """'none' (neither changes), 'absorbs' (k2 removes at least half of the change), 'reduces' (less than half),
        'worsens' (k2 makes it larger), 'same' (no significant difference)."""
        if not (self.with_k2.significant or self.without_k2.significant):
            return "none"
        c = self.contrast
        if c is None or not c.excludes(0.0) or not math.isfinite(self.removed_share):
            return "same"
        if self.removed_share < 0.0:
            return "worsens"
        return "absorbs" if self.removed_share >= self.MOST else "reduces"


def ablation(pool: Pool, condition: str, metric: str = ATTITUDE, nominal: str = NOMINAL) -> Ablation:
    with_k2, without = effect(pool, condition, "sat", metric, nominal), effect(pool, condition, ABLATION, metric, nominal)
    sat_c, sat_n = pool.values(condition, "sat", metric), pool.values(nominal, "sat", metric)
    k2_c, k2_n = pool.values(condition, ABLATION, metric), pool.values(nominal, ABLATION, metric)
    seeds = [s for s in sat_c if s in sat_n and s in k2_c and s in k2_n]
    contrast = mean_ci([(sat_c[s] - sat_n[s]) - (k2_c[s] - k2_n[s]) for s in seeds],
                       what=f"k2 ablation, {condition}") if len(seeds) >= 2 else None
    return Ablation(condition, with_k2, without, contrast)


# ---- lambda1 -------------------------------------------------------------------------------------------------------
@dataclass
class Lambda1Point:
    kind: str  # sign | sat, fixed w | sat, fixed lambda
    lambda1: float
    width: float | None
    label: str
    estimate: Estimate | None
    versus_one: PairedDifference | None  # this lambda1 against lambda1 = 1 of the same kind (sat: fixed w at 1)
    failed: int
    bound_Nm: float  # I lambda1


def lambda1_points(run: StudyRun, metric: str = ATTITUDE, inertia: float = 7.5e-3) -> list[Lambda1Point]:
    part = run.plan.part("lambda1")
    pool = Pool(run.rows("lambda1"))
    condition = next(iter(dict(part.axes)["condition"]))
    meaning = part.meaning
    reference = {kind: next((lab for lab, m in meaning.items() if m["lambda1"] == 1.0 and
                             (m["kind"] == kind or (kind == "sat, fixed lambda" and m["kind"] == "sat, fixed w"))), None)
                 for kind in ("sign", "sat, fixed w", "sat, fixed lambda")}
    points = []
    for label, m in meaning.items():
        ref = reference[m["kind"]]
        vs = None if ref is None or ref == label else pool.paired((condition, label), (condition, ref), metric,
                                                                   (f"lambda1 = {m['lambda1']:g}", "lambda1 = 1"))
        points.append(Lambda1Point(m["kind"], m["lambda1"], m["width"], label, pool.estimate(condition, label, metric),
                                   vs, len(pool.failures(condition, label)), inertia * m["lambda1"]))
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
    against_best: dict[str, PairedDifference]  # label -> (that width - the best), attitude


def realistic_front(run: StudyRun) -> WidthFront:
    part = run.plan.part("pareto_realistic")
    rows = [dict(r, condition=NOMINAL) for r in run.rows("pareto_realistic")]
    pool = Pool(rows)
    points = [WidthPoint(m["width"], label, pool.estimate(NOMINAL, label, ATTITUDE),
                         pool.estimate(NOMINAL, label, TORQUE_RIPPLE), len(pool.failures(NOMINAL, label)))
              for label, m in sorted(part.meaning.items(), key=lambda kv: kv[1]["width"])]
    done = [p for p in points if p.attitude is not None]
    best = min(done, key=lambda p: p.attitude.mean) if done else None
    against = {}
    if best is not None:
        for p in done:
            if p is not best:
                d = pool.paired((NOMINAL, p.label), (NOMINAL, best.label), ATTITUDE, (f"w = {p.width:g}", f"w = {best.width:g}"))
                if d is not None:
                    against[p.label] = d
    return WidthFront(points, best, against)


# ---- the ideal world -------------------------------------------------------------------------------------------------
#: the ideal comparison's controller labels -> (function, width)
IDEAL_CONTROLLERS = {"sign": ("sign", None), "sat": ("sat", 0.01), "quasi": ("quasi", 0.01), "tanh": ("tanh", 0.01),
                     "erf": ("erf", 0.01), "tanh w=1": ("tanh", 1.0), "erf w=1": ("erf", 1.0),
                     "erf gain-matched": ("erf", 0.01 * 2.0 / math.sqrt(math.pi))}
#: the comparisons of the ideal world: name -> controller label per function
IDEAL_SETS = {"as printed": {"sign": "sign", "sat": "sat", "quasi": "quasi", "tanh": "tanh w=1", "erf": "erf w=1"},
              "gain-matched": {"sign": "sign", "sat": "sat", "quasi": "quasi", "tanh": "tanh", "erf": "erf gain-matched"},
              "at one width": {"sign": "sign", "sat": "sat", "quasi": "quasi", "tanh": "tanh", "erf": "erf"}}


def outcome_of(row: Mapping[str, Any], function: str, width: float | None, period: float = PERIOD_S) -> Outcome:
    """A study row as a `compare` outcome (so that compare's report words its claims)."""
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
    onset: dict[float, float]  # lambda1 -> the onset width lambda1 Tc / (2 - lambda2 Tc)
    best: dict[tuple[float, str], FrontPoint]  # (lambda1, function) -> the smooth point of least attitude RMSE
    spread_at_equal_gain: float  # the largest relative spread of attitude RMSE among sat, quasi, tanh at one (lambda1, w)
    off_sat_curve: float  # the largest relative distance of any smooth point from sat's curve (attitude vs lambda)

    def front(self, lambda1: float, function: str) -> list[FrontPoint]:
        pts = [p for p in self.points if p.lambda1 == lambda1 and p.function == function and p.regime == "smooth"]
        return [pts[i] for i in pareto_front([(p.chattering, p.attitude) for p in pts])]


def ideal_fronts(run: StudyRun) -> IdealFronts:
    part = run.plan.part("pareto_ideal")
    points, sign = [], {}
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
    return IdealFronts(points, sign, {l1: onset_width(PERIOD_S, l1, LAMBDA2) for l1 in lambdas}, best, spread, off)


@dataclass
class IdealAblation:
    """The ideal world's mismatches (deterministic): relative change of the attitude RMSE against nominal."""

    changes: dict[str, dict[str, float]]  # controller -> condition -> (RMSE / nominal RMSE - 1)
    failed: list[str]


def ideal_ablation(run: StudyRun, metric: str = ATTITUDE) -> IdealAblation:
    rows = {(r["condition"], r["controller"]): r for r in run.rows("ideal_mismatch")}
    changes: dict[str, dict[str, float]] = {}
    failed = [f"{c} {k}" for (c, k), r in rows.items() if not _ok(r)]
    for (cond, ctrl), r in rows.items():
        nominal = rows.get((NOMINAL, ctrl))
        if cond == NOMINAL or nominal is None or not (_ok(r) and _ok(nominal)):
            continue
        changes.setdefault(ctrl, {})[cond] = float(r[metric]) / float(nominal[metric]) - 1.0
    return IdealAblation(changes, failed)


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
    tau_m: float
    df_frequency_hz: float
    df_amplitude_rad_s: float
    family_hz: tuple[float, float]  # the exact periodic solutions' frequency range
    measured_frequency_hz: float
    measured_amplitude_rad_s: float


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
            cycles.append(SignCycle(tau, df.frequency_hz if df else math.nan, df.amplitude_rad_s if df else math.nan,
                                    (min(family), max(family)) if family else (math.nan, math.nan),
                                    float(r["s_phi_ripple_frequency_hz"]) if _ok(r) else math.nan,
                                    float(r["s_phi_ripple_amplitude_rad_s"]) if _ok(r) else math.nan))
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
    fronts: IdealFronts
    ideal_ablation: IdealAblation
    check: MotorCheck
    claims: dict[str, ClaimSet]  # condition -> the claims there (nominal, CG, wind)
    effects: list[Effect]  # each condition against nominal, per controller, attitude
    ablations: list[Ablation]
    lambda1: list[Lambda1Point]
    width_front: WidthFront


def findings(run: StudyRun) -> Findings:
    """Every number the report states, from the parts' rows."""
    pool = pool_of(run)
    conditions = pool.conditions()
    compared = [c for c in conditions if c in (NOMINAL, CG) or c == "wind"]
    effects = [effect(pool, c, k, ATTITUDE) for c in conditions if c not in (NOMINAL, "wind")
               for k in pool.controllers(c) if pool.has(NOMINAL, k)]
    ablations = [ablation(pool, c) for c in conditions if c not in (NOMINAL, "wind")
                 and pool.has(c, "sat") and pool.has(c, ABLATION)]
    return Findings(run, pool, ideal_comparisons(run), ideal_fronts(run), ideal_ablation(run), motor_check(run),
                    {c: claims(pool, c) for c in compared}, effects, ablations, lambda1_points(run),
                    realistic_front(run))
