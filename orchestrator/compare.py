"""`quadcosim compare`: the ISMC's switching functions side by side (the study of the paper's Sect. 6).

A case is one closed-loop run with one switching function, boundary-layer width and control period.
Cases run in parallel worker processes; each worker loads the system once and runs its cases on it.
Every run writes its own `<out>/<case>/results.csv` and `metrics.json`; the report (`report.md`,
`summary.csv` and the figures) is computed from those files, and its conclusion from those numbers.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import csv
import json
import math
import multiprocessing
import os
import signal
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

from fmus.core.switching import NAMES, code_of

from .errors import InputError, SimulationError

#: the five functions in the paper's order of discussion; the last four are the smooth approximations
FUNCTIONS: tuple[str, ...] = tuple(NAMES.values())
SIGN = FUNCTIONS[0]
SMOOTH: tuple[str, ...] = FUNCTIONS[1:]
DEFAULT_WIDTH = 0.01  # rad/s, SPEC §13
#: the torque whose chattering the conclusion and the sensitivity figure use (all three are in the tables)
CHATTERING_SIGNAL = "u2"
TORQUES = ("u2", "u3", "u4")
#: relative differences below this are called ties in the conclusion
TIE = 0.05
#: a run chatters when some torque's increments reverse sign more often than this share of the sample rate
CHATTER_REVERSALS = 0.25
#: parameters that the cases set; --set may not change them behind the table's back
CASE_PARAMETERS = {"switching": "--functions", "width": "--width/--widths", "Tc": "--step/--steps"}


@dataclass(frozen=True)
class Preset:
    description: str
    shortcuts: dict[str, object]  # parameter name -> value, for every component that has the parameter
    widths: dict[str, float]  # function -> width that replaces --width in the comparison (not in the grid)


PRESETS: dict[str, Preset] = {
    "default": Preset("the corrected loop of SPEC (derivative filter, yaw and acceleration feed-forward)", {}, {}),
    "paper-literal": Preset(
        "SPEC §13 paper-literal: zero desired-angle derivatives, no yaw or acceleration feed-forward, "
        "tanh and erf with w = 1 (as printed)",
        {"derivative_mode": 0, "yaw_ff": False, "c_ff": 0.0}, {"tanh": 1.0, "erf": 1.0}),
}


@dataclass(frozen=True)
class Case:
    function: str
    width: float | None  # rad/s; None for sign, which has no width
    period: float  # s: the controllers' sample period Tc, also the communication step

    def key(self) -> tuple:
        return (FUNCTIONS.index(self.function), self.period, self.width or 0.0)

    def label(self) -> str:
        width = "" if self.width is None else f" w {self.width:g}"
        return f"{self.function}{width} Tc {_ms(self.period)}"

    def folder(self) -> str:
        width = "" if self.width is None else f"_w{self.width:g}"
        return f"{self.function}{width}_Tc{self.period:g}"


@dataclass
class Job:
    case: Case
    overrides: dict[str, object]
    stop_time: float
    csv: str
    record: list[str] | None
    limits: dict[str, tuple[float, float]] | None  # None: the master's flight limits


@dataclass
class Outcome:
    case: Case
    csv: str
    status: str  # ok | diverged | failed
    message: str = ""
    failed_at_s: float | None = None
    rows: int = 0
    wall_s: float = 0.0
    metrics: dict[str, float] = field(default_factory=dict)  # LoopMetrics.as_row() of an ok run
    max_abs_s_phi: float = math.nan  # rad/s, the roll sliding variable's peak

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def position_rmse_m(self) -> float:
        m = self.metrics
        return math.sqrt(m["rmse_x_m"] ** 2 + m["rmse_y_m"] ** 2 + m["rmse_z_m"] ** 2) if m else math.nan

    def tv_rate(self, torque: str = CHATTERING_SIGNAL) -> float:
        return self.metrics.get(f"{torque}_tv_rate", math.nan)

    def regime(self) -> str:
        """smooth | chatters (ok runs), else the status."""
        if not self.ok:
            return self.status
        reversals = [self.metrics.get(f"{u}_sign_changes_per_s", 0.0) for u in TORQUES]
        return "chatters" if max(reversals) > CHATTER_REVERSALS / self.case.period else "smooth"

    def describe(self) -> str:
        if not self.ok:
            at = f" at t = {self.failed_at_s:g} s" if self.failed_at_s is not None else ""
            return f"{self.status}{at} ({self.message})"
        return (f"{self.regime()}, position RMSE {1e3 * self.position_rmse_m():.4g} mm, "
                f"TV({CHATTERING_SIGNAL}) {self.tv_rate():.4g} N m/s")


def onset_width(period: float, lambda1: float, lambda2: float) -> float:
    """SPEC §7/§13: below w = lambda1 Tc / (2 - lambda2 Tc) the sampled loop oscillates inside the layer."""
    denominator = 2.0 - lambda2 * period
    if math.isnan(denominator) or math.isnan(lambda1):
        return math.nan  # gains unknown
    return lambda1 * period / denominator if denominator > 0 else math.inf  # inf: unstable at any width


# ---- the worker ------------------------------------------------------------------------------------
_BOUND = None  # the system, loaded once per worker process


def _load_system(path: str, work_root: str) -> None:
    from .system import load

    global _BOUND
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the main process's to handle: it stops the workers
    _BOUND = load(Path(path), work_dir=Path(work_root) / f"worker-{os.getpid()}")


def run_case(job: Job) -> Outcome:
    """One closed-loop run on this process's system; a diverging flight is an outcome, not an error."""
    from .master import CoSimulation, RunSettings
    from .metrics import column, loop_metrics
    from .recorder import read_results

    case, csv_path = job.case, Path(job.csv)
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    sim = CoSimulation(_BOUND, RunSettings(stop_time=job.stop_time, step=case.period, overrides=job.overrides,
                                           record=job.record, limits=job.limits))
    outcome = Outcome(case, job.csv, "ok")
    wall0 = time.perf_counter()
    try:
        sim.instantiate()
        sim.run(csv_path)
    except SimulationError as error:
        diverged = "left its limits" in error.reason or "not finite" in error.reason
        outcome.status = "diverged" if diverged else "failed"
        outcome.message = f"{'.'.join(p for p in (error.component, error.variable) if p)} {error.reason}".strip()
        outcome.failed_at_s = error.time
    finally:
        sim.close()
    outcome.wall_s = time.perf_counter() - wall0
    if not csv_path.exists():  # it failed before its first row
        return outcome
    results = read_results(csv_path)
    outcome.rows = len(results["time"])
    if outcome.ok:
        outcome.metrics = loop_metrics(results).as_row()
        s_phi = column(results, "s_phi")
        if s_phi is not None and len(s_phi):
            outcome.max_abs_s_phi = float(abs(s_phi).max())
    (csv_path.parent / "metrics.json").write_text(json.dumps(
        {"case": case.label(), "status": outcome.status, "message": outcome.message,
         "failed_at_s": outcome.failed_at_s, **outcome.metrics}, indent=2) + "\n")
    return outcome


# ---- planning --------------------------------------------------------------------------------------
@dataclass
class Plan:
    path: Path
    preset_name: str
    stop_time: float
    period: float
    width: float
    functions: list[str]
    grid_widths: list[float]
    grid_periods: list[float]
    comparison: list[Case]
    grid: list[Case]
    jobs: dict[Case, Job]
    lambda1: float
    lambda2: float

    @property
    def preset(self) -> Preset:
        return PRESETS[self.preset_name]

    def command(self) -> str:
        """The command that repeats this study (every value spelled out)."""
        words = ["quadcosim", "compare", str(self.path), "--stop-time", f"{self.stop_time:g}",
                 "--step", f"{self.period:g}", "--width", f"{self.width:g}"]
        if self.functions != list(FUNCTIONS):
            words += ["--functions", *self.functions]
        if self.preset_name != "default":
            words += ["--preset", self.preset_name]
        if self.grid:
            words += ["--widths", *(f"{w:g}" for w in self.grid_widths), "--steps", *(f"{p:g}" for p in self.grid_periods)]
        return " ".join(words)


def _functions(items: Sequence[str]) -> list[str]:
    chosen: list[str] = []
    for item in items:
        for name in filter(None, (part.strip() for part in item.split(","))):
            try:
                function = NAMES[code_of(name)]
            except ValueError as error:
                raise InputError(f"--functions: {error}") from None
            if function not in chosen:
                chosen.append(function)
    if not chosen:
        raise InputError("--functions: name at least one switching function")
    return sorted(chosen, key=FUNCTIONS.index)


def _numbers(items: Iterable[str], option: str) -> list[float]:
    """'1e-4,1e-3 1e-2' -> [1e-4, 1e-3, 1e-2]: commas and spaces both separate values."""
    values = []
    for item in items:
        for text in str(item).split(","):
            if text.strip():
                try:
                    values.append(float(text))
                except ValueError:
                    raise InputError(f"{option}: {text.strip()!r} is not a number") from None
    return values


def _positive(values: Iterable[float], option: str) -> list[float]:
    values = list(values)
    for v in values:
        if not (math.isfinite(v) and v > 0.0):
            raise InputError(f"{option}: {v:g} is not a positive number")
    return sorted(set(values))


def _parameter(bound, overrides: dict[str, object], component: str, name: str) -> float:
    """A parameter's value in a run: the override, else the parameter set's, else the FMU's start value
    (NaN when the FMU has no such parameter)."""
    if f"{component}.{name}" in overrides:
        return float(overrides[f"{component}.{name}"])  # type: ignore[arg-type]
    for p in reversed(bound.components[component].parameters):
        if p.name == name:
            return float(p.value)
    variable = bound.models[component].variables.get(name)
    return float(variable.start) if variable is not None and variable.start is not None else math.nan


def make_plan(bound, path: Path, args: argparse.Namespace) -> Plan:
    """The cases of the comparison and of the grid, each checked against the system before anything runs."""
    from .cli import _key_value, _limits
    from .master import DEFAULT_STEP, DEFAULT_STOP_TIME, CoSimulation, RunSettings, expand_shortcuts

    structure = bound.structure
    preset = PRESETS[args.preset]
    functions = _functions(args.functions)
    stop_time = args.stop_time if args.stop_time is not None else (structure.stop_time or DEFAULT_STOP_TIME)
    period = args.step if args.step is not None else (structure.step_size or DEFAULT_STEP)
    (width,) = _positive([args.width], "--width")
    _positive([period], "--step")
    user: dict[str, object] = {}
    for item in args.set or ():
        name, value = _key_value(item, "--set")
        variable = name.partition(".")[2]
        if variable in CASE_PARAMETERS:
            raise InputError(f"--set {name}: compare sets {variable!r} in every case; use {CASE_PARAMETERS[variable]}")
        user[name] = value

    comparison = [Case(f, None if f == SIGN else preset.widths.get(f, width), period) for f in functions]
    grid: list[Case] = []
    grid_widths = _positive(_numbers(args.widths or [], "--widths"), "--widths")
    grid_periods = _positive(_numbers(args.steps or [], "--steps"), "--steps")
    if grid_widths or grid_periods:
        grid_widths = grid_widths or [width]
        grid_periods = grid_periods or [period]
        for p in grid_periods:
            for f in functions:
                grid += [Case(f, None, p)] if f == SIGN else [Case(f, w, p) for w in grid_widths]
        if not any(f != SIGN for f in functions):
            raise InputError("--widths/--steps: the sensitivity grid needs a smooth function in --functions")

    out = Path(args.out)
    limits = _limits(args.limit or (), args.no_limits)
    jobs: dict[Case, Job] = {}
    for case, folder in [(c, c.function) for c in comparison] + [(c, f"grid/{c.folder()}") for c in grid]:
        if case in jobs:
            continue  # a grid point that the comparison already runs
        shortcuts = {**preset.shortcuts, "switching": code_of(case.function), "Tc": case.period}
        if case.width is not None:
            shortcuts["width"] = case.width
        overrides = {**expand_shortcuts(bound, shortcuts), **user}
        settings = RunSettings(stop_time=stop_time, step=case.period, overrides=overrides, record=args.record or None,
                               limits=limits)
        CoSimulation(bound, settings)  # checks every name, value and pattern before any worker starts
        jobs[case] = Job(case, overrides, stop_time, str(out / folder / "results.csv"), args.record or None, limits)

    # the roll axis's reaching-law gains, for the onset estimate (u2 is the measured torque)
    ismc = next(c for c in bound.components if "switching" in bound.models[c].variables)
    overrides = next(iter(jobs.values())).overrides
    lambda1, lambda2 = (_parameter(bound, overrides, ismc, name) for name in ("lambda1_phi", "lambda2_phi"))
    return Plan(path, args.preset, stop_time, period, width, functions, grid_widths, grid_periods, comparison, grid,
                jobs, lambda1, lambda2)


# ---- running ---------------------------------------------------------------------------------------
def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def run_all(plan: Plan, bound, workers: int, report=print) -> dict[Case, Outcome]:
    """Every job, `workers` at a time; one line per finished run."""
    jobs = sorted(plan.jobs.values(), key=lambda j: j.case.key())
    outcomes: dict[Case, Outcome] = {}

    def finished(outcome: Outcome) -> None:
        outcomes[outcome.case] = outcome
        report(f"[{len(outcomes):{len(str(len(jobs)))}d}/{len(jobs)}] {outcome.case.label()}: {outcome.describe()} "
               f"({outcome.wall_s:.1f} s)")

    if workers <= 1:  # in this process, on the system already loaded
        global _BOUND
        _BOUND = bound
        try:
            for job in jobs:
                finished(run_case(job))
        finally:
            _BOUND = None
        return outcomes
    with tempfile.TemporaryDirectory(prefix="quadcosim-compare-") as work_root:
        # spawn: a fresh interpreter per worker (no fork of a process that has FMUs loaded)
        pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
            initializer=_load_system, initargs=(str(plan.path), work_root))
        try:
            futures = [pool.submit(run_case, job) for job in jobs]
            for future in concurrent.futures.as_completed(futures):
                finished(future.result())
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            _stop_workers(pool)
            raise
        pool.shutdown(wait=True)
    return outcomes


def _stop_workers(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """End the runs in progress now (an interrupt should not wait for them)."""
    if hasattr(pool, "terminate_workers"):  # Python 3.14
        pool.terminate_workers()
        return
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        process.terminate()


# ---- report ----------------------------------------------------------------------------------------
def _ms(period: float) -> str:
    return f"{1e3 * period:g} ms"


def _g(value: float, digits: int = 4) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def _names(names: Sequence[str]) -> str:
    names = list(names)
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def best_group(values: dict[str, float]) -> list[str]:
    """The names whose value is within TIE of the smallest."""
    low = min(values.values())
    return [n for n, v in values.items() if v <= low * (1.0 + TIE)]


def order_of(a: Sequence[float], b: Sequence[float]) -> str:
    """'lower' if every a is below every b by more than TIE, 'higher' for the reverse, else 'tie'."""
    if max(a) * (1.0 + TIE) < min(b):
        return "lower"
    if min(a) > max(b) * (1.0 + TIE):
        return "higher"
    return "tie"


def _span(values: Sequence[float], scale: float = 1.0, unit: str = "") -> str:
    lo, hi = min(values) * scale, max(values) * scale
    return (f"{lo:.4g}" if f"{lo:.4g}" == f"{hi:.4g}" else f"{lo:.4g}-{hi:.4g}") + (f" {unit}" if unit else "")


def conclusion(plan: Plan, outcomes: dict[Case, Outcome]) -> list[str]:
    """Bullet points computed from the comparison's numbers, one per finding and per claim of Sect. 6."""
    runs = {c.function: outcomes[c] for c in plan.comparison}
    ok = {f: o for f, o in runs.items() if o.ok}
    lines: list[str] = []
    for f, o in runs.items():
        if not o.ok:
            lines.append(f"**{f}** did not finish: {o.describe()}.")
    if not ok:
        return lines + ["No run finished: nothing to compare."]
    track = {f: o.position_rmse_m() for f, o in ok.items()}
    chatter = {f: o.tv_rate() for f, o in ok.items()}

    def ranked(values: dict[str, float], scale: float, unit: str, what: str) -> str:
        best = best_group(values)
        rest = sorted((f for f in values if f not in best), key=values.get)
        text = (f"{_names(best)} {'is' if len(best) == 1 else 'are'} best "
                f"({_span([values[f] for f in best], scale, unit)}{', equal within 5 %' if len(best) > 1 else ''})")
        if rest:
            low = min(values[f] for f in best)
            text += "; then " + ", ".join(f"{f} {values[f] * scale:.4g} {unit} ({values[f] / low:.3g}x)" for f in rest)
        return f"**{what}**: {text}."

    lines.append(ranked(track, 1e3, "mm", "Tracking (3-D position RMSE)"))
    lines.append(ranked(chatter, 1.0, "N m/s", f"Chattering (TV rate of {CHATTERING_SIGNAL})"))
    smooth = [f for f in SMOOTH if f in ok]
    if any(f not in best_group(chatter) for f in smooth):
        lines[-1] = lines[-1][:-1] + _not_chattering(ok, smooth) + "."
    inside = [f for f in smooth if math.isfinite(ok[f].max_abs_s_phi) and ok[f].case.width
              and ok[f].max_abs_s_phi < ok[f].case.width]
    if len(smooth) > 1 and inside == smooth and len({ok[f].case.width for f in smooth}) == 1:
        ratios = [ok[f].max_abs_s_phi / ok[f].case.width for f in smooth]
        lines.append(f"Why the approximations are alike here: the roll sliding variable never left the boundary "
                     f"layer (max |s_phi|/w = {_span(ratios)}), where each of them is close to its linear part "
                     f"(slope 1/w, erf 1.128/w), so they act as nearly the same linear law.")
    if plan.preset_name == "paper-literal":
        xs = [ok[f].metrics["rmse_x_m"] for f in ok]
        ys = [ok[f].metrics["rmse_y_m"] for f in ok]
        zs = [ok[f].metrics["rmse_z_m"] for f in ok]
        lines.append(f"**Paper-literal PD lag** (SPEC §13 expects about 0.18 m RMSE): per-axis RMSE x {_span(xs, 1, 'm')}, "
                     f"y {_span(ys, 1, 'm')}, z {_span(zs, 1, 'm')}; 3-D {_span(list(track.values()), 1, 'm')}. "
                     "Without acceleration feed-forward the PD alone follows the circle with a lag.")
    lines.append("**The claims of the paper's Sect. 6**, checked on these runs:")
    lines += [f"{i}. {text}" for i, text in enumerate(_claims(ok, track, chatter), start=1)]
    return lines


def _not_chattering(ok: dict[str, Outcome], names: Sequence[str]) -> str:
    """A note for TV differences between runs of which none chatters ('' if one does or one is missing)."""
    runs = [ok[n] for n in names if n in ok]
    if len(runs) < len(names) or any(o.regime() != "smooth" for o in runs):
        return ""
    reversals = [o.metrics[f"{CHATTERING_SIGNAL}_sign_changes_per_s"] for o in runs]
    high = [100 * o.metrics[f"{CHATTERING_SIGNAL}_power_above_10hz"] for o in runs]
    return (f"; but none of {_names(names)} chatters ({CHATTERING_SIGNAL}'s increments reverse sign "
            f"{_span(reversals)} times per second, {_span(high)} % of its power is above 10 Hz): the difference is the "
            "size of the slow torque swings, not chattering")


def _claims(ok: dict[str, Outcome], track: dict[str, float], chatter: dict[str, float]) -> list[str]:
    def need(*names: str) -> str | None:
        missing = [n for n in names if n not in ok]
        return f"not checked: needs {_names(missing)}, which did not run or did not finish" if missing else None

    claims = []
    quote = '"the sign function presented better trajectory tracking and small error signal"'
    others = [f for f in SMOOTH if f in ok]
    if SIGN not in ok or not others:
        claims.append(f"{quote}: {need(SIGN, *SMOOTH) or 'not checked'}.")
    else:
        verdict = order_of([track[SIGN]], [track[f] for f in others])
        word = {"lower": "holds", "tie": "not distinguishable (within 5 %)", "higher": "does not hold"}[verdict]
        claims.append(f"{quote}: **{word}**: sign {1e3 * track[SIGN]:.4g} mm, the approximations "
                      f"{_span([track[f] for f in others], 1e3, 'mm')}.")

    def pairs(quote: str, values: dict[str, float], scale: float, unit: str, better: str, chattering: bool) -> str:
        missing = need("sat", "quasi", "tanh", "erf")
        if missing:
            return f"{quote}: {missing}."
        a, b = [values["sat"], values["quasi"]], [values["tanh"], values["erf"]]
        verdict = order_of(a, b)
        word = {"lower": "holds", "tie": "not distinguishable (within 5 %)", "higher": "does not hold (the reverse)"}[verdict]
        note = _not_chattering(ok, SMOOTH) if chattering and verdict != "tie" else ""
        return (f"{quote}: **{word}**: sat and quasi {_span(a, scale, unit)}, tanh and erf {_span(b, scale, unit)} "
                f"({better}){note}.")

    claims.append(pairs('"saturation and quasi-SMC functions showed better trajectory tracking", tanh and erf only '
                        '"satisfactory"', track, 1e3, "mm", "position RMSE", False))
    quote = '"the sign function showed the worst case in terms of chattering"'
    if SIGN not in ok or not others:
        claims.append(f"{quote}: {need(SIGN, *SMOOTH) or 'not checked'}.")
    else:
        verdict = order_of([chatter[SIGN]], [chatter[f] for f in others])
        word = {"higher": "holds", "tie": "not distinguishable (within 5 %)", "lower": "does not hold"}[verdict]
        ratio = chatter[SIGN] / max(chatter[f] for f in others) if max(chatter[f] for f in others) > 0 else math.inf
        claims.append(f"{quote}: **{word}**: TV({CHATTERING_SIGNAL}) of sign {chatter[SIGN]:.4g} N m/s, "
                      f"{ratio:.3g}x the largest of the approximations ({_span([chatter[f] for f in others], 1, 'N m/s')}).")
    claims.append(pairs('"the saturation and quasi-SMC functions showed significant chattering reduction, while tanh '
                        'and error functions showed satisfactory chattering reduction"', chatter, 1.0, "N m/s",
                        f"TV rate of {CHATTERING_SIGNAL}", True))
    quote = '"the saturation and quasi-sliding control functions are the best, considering both"'
    missing = need(*FUNCTIONS)
    if missing:
        claims.append(f"{quote}: {missing}.")
    else:
        both = [f for f in FUNCTIONS if f in best_group(track) and f in best_group(chatter)]
        if "sat" in both and "quasi" in both:
            word = "holds" if set(both) == {"sat", "quasi"} else f"not distinguishable: {_names(both)} are all best in both"
        else:
            word = f"does not hold: best in both is {_names(both) if both else 'no single function'}"
        split = any(f not in best_group(chatter) for f in SMOOTH)
        claims.append(f"{quote}: **{word}** (best tracking: {_names(best_group(track))}; "
                      f"least chattering: {_names(best_group(chatter))}){_not_chattering(ok, SMOOTH) if split else ''}.")
    return claims


def grid_findings(plan: Plan, outcomes: dict[Case, Outcome]) -> list[str]:
    """Per smooth function and period: where chattering starts, against the onset estimate."""
    lines = []
    for f in (f for f in plan.functions if f != SIGN):
        for p in plan.grid_periods:
            cells = sorted((outcomes[c] for c in plan.grid if c.function == f and c.period == p),
                           key=lambda o: o.case.width)
            estimate = onset_width(p, plan.lambda1, plan.lambda2)
            chat = [o.case.width for o in cells if o.regime() == "chatters"]
            smooth = [o.case.width for o in cells if o.regime() == "smooth"]
            bad = [o for o in cells if not o.ok]
            text = f"**{f}, Tc = {_ms(p)}** (onset estimate {estimate:.3g} rad/s): "
            if chat and smooth:
                above = [w for w in smooth if w > max(chat)]
                if above:
                    lo, hi = max(chat), min(above)
                    fits = ("consistent with the estimate" if lo < estimate <= hi else
                            "not consistent with the estimate" if math.isfinite(estimate) else "no estimate to compare")
                    text += f"chatters up to w = {lo:g}, smooth from w = {hi:g}: {fits}"
                    if any(w < lo for w in smooth):
                        text += " (but smooth at some smaller widths, too)"
                else:
                    text += f"smooth at w = {_names([f'{w:g}' for w in smooth])} but chatters at the larger w = {max(chat):g}"
            elif smooth:
                text += f"smooth at every width tried (w >= {min(smooth):g})"
                text += "; the estimate lies below the grid" if estimate < min(smooth) else "; the estimate is inside the smooth range, so it is not confirmed here"
            elif chat:
                text += f"chatters at every width tried (w <= {max(chat):g})"
                text += "; the estimate lies above the grid" if estimate > max(chat) else "; the estimate is inside the chattering range, so it is not confirmed here"
            else:
                text += "no run finished"
            calm = [o for o in cells if o.regime() == "smooth"]
            if len(calm) > 1:
                best = min(calm, key=Outcome.position_rmse_m)
                widest = max(calm, key=lambda o: o.case.width)
                if widest is not best:
                    text += (f"; among the smooth runs tracking is best at w = {best.case.width:g} "
                             f"({1e3 * best.position_rmse_m():.4g} mm) and {widest.position_rmse_m() / best.position_rmse_m():.3g}x "
                             f"worse at w = {widest.case.width:g}")
            for o in bad:
                text += f"; w = {o.case.width:g} {o.describe()}"
            lines.append(text + ".")
    for p in plan.grid_periods:
        case = Case(SIGN, None, p)
        if case in outcomes:
            lines.append(f"**sign, Tc = {_ms(p)}**: {outcomes[case].describe()}.")
    return lines


def _comparison_table(plan: Plan, outcomes: dict[Case, Outcome]) -> list[str]:
    head = ["function", "w [rad/s]", "position RMSE [mm]", "max \\|e_p\\| [mm]", "roll RMSE [deg]",
            *(f"TV {u} [N m/s]" for u in TORQUES), f"{CHATTERING_SIGNAL} power > 10 Hz [%]",
            f"Δ{CHATTERING_SIGNAL} sign changes [1/s]", "max \\|s_phi\\|/w", "regime"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for case in plan.comparison:
        o = outcomes[case]
        w = "-" if case.width is None else f"{case.width:g}"
        if not o.ok:
            lines.append(f"| {case.function} | {w} | " + " | ".join(["-"] * (len(head) - 3)) + f" | {o.describe()} |")
            continue
        m = o.metrics
        lines.append("| " + " | ".join([
            case.function, w, _g(1e3 * o.position_rmse_m()), _g(1e3 * m["max_position_error_m"]),
            _g(math.degrees(m["rmse_phi_rad"])), *(_g(o.tv_rate(u)) for u in TORQUES),
            _g(100 * m.get(f"{CHATTERING_SIGNAL}_power_above_10hz", math.nan), 3),
            _g(m.get(f"{CHATTERING_SIGNAL}_sign_changes_per_s", math.nan)),
            "-" if case.width is None else _g(o.max_abs_s_phi / case.width, 3), o.regime()]) + " |")
    return lines


def _grid_table(plan: Plan, outcomes: dict[Case, Outcome]) -> list[str]:
    head = ["function", "w [rad/s]", "Tc [ms]", "onset estimate [rad/s]", "position RMSE [mm]",
            f"TV {CHATTERING_SIGNAL} [N m/s]", f"Δ{CHATTERING_SIGNAL} sign changes [1/s]", "regime"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for case in sorted(plan.grid, key=Case.key):
        o = outcomes[case]
        lines.append("| " + " | ".join([
            case.function, "-" if case.width is None else f"{case.width:g}", f"{1e3 * case.period:g}",
            _g(onset_width(case.period, plan.lambda1, plan.lambda2), 3), _g(1e3 * o.position_rmse_m()),
            _g(o.tv_rate()), _g(o.metrics.get(f"{CHATTERING_SIGNAL}_sign_changes_per_s", math.nan)),
            o.regime() if o.ok else o.describe()]) + " |")
    return lines


def write_summary(path: Path, outcomes: Iterable[Outcome], plan: Plan) -> Path:
    """Every run's case, status and metrics, one row per run (the numbers behind the report)."""
    outcomes = sorted(outcomes, key=lambda o: o.case.key())
    metric_names: list[str] = []
    for o in outcomes:
        metric_names += [k for k in o.metrics if k not in metric_names]
    head = ["function", "width", "period_s", "status", "regime", "failed_at_s", "message", "position_rmse_m",
            "max_abs_s_phi", "onset_width", "rows", "wall_s", "results", *metric_names]
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(head)
        for o in outcomes:
            c = o.case
            writer.writerow([c.function, "" if c.width is None else repr(c.width), repr(c.period), o.status, o.regime(),
                             "" if o.failed_at_s is None else repr(o.failed_at_s), o.message,
                             repr(o.position_rmse_m()), repr(o.max_abs_s_phi),
                             repr(onset_width(c.period, plan.lambda1, plan.lambda2)), o.rows, f"{o.wall_s:.3f}", o.csv,
                             *(repr(o.metrics.get(k, math.nan)) for k in metric_names)])
    return path


def write_report(plan: Plan, outcomes: dict[Case, Outcome], report_dir: Path, figures: dict[str, Path]) -> Path:
    p = plan
    lines = [
        "# The ISMC's switching functions compared",
        "",
        "Written by `quadcosim compare`; every number below is computed from the runs' own results files.",
        "",
        "```text",
        p.command(),
        "```",
        "",
        f"System `{p.path}`, {p.stop_time:g} s of the SPEC §10 helix per run, control period {_ms(p.period)} "
        f"(both controllers' `Tc` and the communication step), boundary-layer width {p.width:g} rad/s"
        + (f" ({', '.join(f'{f} {w:g}' for f, w in p.preset.widths.items())} by the preset)" if p.preset.widths else "")
        + f"; preset `{p.preset_name}`: {p.preset.description}. Chattering is measured on the realised torques "
        f"(SPEC §12): TV rate = sum \\|Δu\\| / T; a run *chatters* when a torque's increments reverse sign more than "
        f"{CHATTER_REVERSALS:g} times per sample. Results of each run: `{Path(plan.jobs[p.comparison[0]].csv).parent.parent}/<function>/results.csv`.",
        "",
        "## Comparison",
        "",
        *_comparison_table(p, outcomes),
        "",
    ]
    captions = [("summary", "Position RMSE and chattering per function"),
                ("tracking_3d", "3-D trajectory tracking (cf. the paper's Fig. 5)"),
                ("tracking", "X-Y trajectory and position error (cf. Fig. 6)"),
                ("attitude", "Attitude against the desired angles, with a 0.1 s zoom (cf. Fig. 7)"),
                ("attitude_errors", "Attitude errors (cf. Fig. 8)"),
                ("sliding_surfaces", "Sliding surfaces (cf. Fig. 9)"),
                ("controls", f"Roll torque {CHATTERING_SIGNAL} of each function (whole run and a 0.1 s zoom)")]
    captions += [(f"controls_{f}", f"Control signals u1-u4 with {f} (cf. Figs 10-14)") for f in p.functions]
    for key, caption in captions:
        if key in figures:
            lines += [f"![{caption}]({os.path.relpath(figures[key], report_dir)})", ""]
    lines += ["## Conclusion", "", *(f"   {line}" if line[0].isdigit() else f"* {line}" for line in conclusion(p, outcomes)),
              ""]
    if p.grid:
        lines += [
            "## Sensitivity to the width and the control period",
            "",
            f"Every smooth function of the comparison at w = {', '.join(f'{w:g}' for w in p.grid_widths)} rad/s and "
            f"Tc = {', '.join(_ms(q) for q in p.grid_periods)}; sign once per period. Onset estimate (SPEC §13): "
            f"w = lambda1 Tc / (2 - lambda2 Tc) with lambda1 = {p.lambda1:g}, lambda2 = {p.lambda2:g}. "
            f"Results of each run: `{Path(plan.jobs[p.comparison[0]].csv).parent.parent}/grid/<case>/results.csv` "
            "(the points shared with the comparison are its runs).",
            "",
            *_grid_table(p, outcomes),
            "",
        ]
        if "sensitivity" in figures:
            lines += [f"![Chattering against width]({os.path.relpath(figures['sensitivity'], report_dir)})", ""]
        lines += [*(f"* {line}" for line in grid_findings(p, outcomes)), ""]
    path = report_dir / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


# ---- the verb --------------------------------------------------------------------------------------
def cmd_compare(args: argparse.Namespace) -> int:
    from .cli import default_system
    from .recorder import read_results
    from .system import load

    path = Path(args.path) if args.path else default_system()
    if path.is_absolute() and path.is_relative_to(Path.cwd()):
        path = path.relative_to(Path.cwd())  # as the user would type it, in the report's command line
    out = Path(args.out)
    report_dir = Path(args.report_dir) if args.report_dir else out
    with load(path) as bound:
        plan = make_plan(bound, path, args)
        runs = len(plan.jobs)
        if args.workers is not None and args.workers < 1:
            raise InputError(f"--workers: {args.workers} is not a positive number")
        workers = min(args.workers or _cores(), runs)
        print(f"compare: {runs} run{'s' if runs > 1 else ''} of {plan.stop_time:g} s on {workers} worker"
              f"{'s' if workers > 1 else ''} ({', '.join(plan.functions)}"
              f"{f'; grid {len(plan.grid_widths)} widths x {len(plan.grid_periods)} periods' if plan.grid else ''})",
              flush=True)
        try:
            outcomes = run_all(plan, bound, workers, report=lambda line: print(line, flush=True))
        except KeyboardInterrupt:
            print(f"quadcosim: interrupted; the finished runs' results are in {out}/", file=sys.stderr)
            return 130
    report_dir.mkdir(parents=True, exist_ok=True)
    summary = write_summary(report_dir / "summary.csv", outcomes.values(), plan)
    figures: dict[str, Path] = {}
    if not args.no_plots:
        from . import compare_plots

        series = {c.function: read_results(Path(outcomes[c].csv)) for c in plan.comparison}
        figures = compare_plots.comparison_figures(plan, outcomes, series, report_dir)
    report = write_report(plan, outcomes, report_dir, figures)
    print()
    print("\n".join(_comparison_table(plan, outcomes)))
    print()
    print("\n".join(conclusion(plan, outcomes)))
    if plan.grid:
        print()
        print("\n".join(grid_findings(plan, outcomes)))
    print(f"\nwrote {report}, {summary} and {len(figures)} figure{'s' if len(figures) != 1 else ''} in {report_dir}/; "
          f"each run's results.csv is in {out}/")
    return 0


EXAMPLES = """examples:
  quadcosim compare                                    the five functions, 30 s each, w = 0.01, Tc = 1 ms
  quadcosim compare --stop-time 5 --out results/compare-short
  quadcosim compare --preset paper-literal --out results/compare-paper
  quadcosim compare --functions sign sat tanh --widths 1e-4 3e-4 1e-3 1e-2 0.1 --steps 1e-3 1e-2

outputs in --out (default results/compare):
  <function>/results.csv, <function>/metrics.json   every run's recorded outputs and metrics
  grid/<function>_w<W>_Tc<S>/...                    the same for each point of the grid
outputs in --report-dir (default: --out):
  report.md      the table, the figures and a conclusion computed from the numbers
  summary.csv    every run's case, status and metrics
  tracking.png, controls.png, summary.png; sensitivity.png with a grid
"""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "compare", help="compare the ISMC's switching functions (sign, sat, quasi, tanh, erf): table, figures, conclusion",
        description="Fly the helix once per switching function of the ISMC, in parallel, and compare tracking "
                    "(position and attitude RMSE) and chattering of the torques (SPEC §12). The conclusion "
                    "checks the claims of the paper's Sect. 6 against the numbers. With --widths/--steps it also "
                    "runs a sensitivity grid: every smooth function at each width and control period.",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("path", nargs="?", help="an .ssd file or .ssp archive (default ssp/SystemStructure.ssd)")
    p.add_argument("--functions", nargs="+", default=list(FUNCTIONS), metavar="NAME",
                   help="switching functions to compare (default: all five, sign sat quasi tanh erf)")
    p.add_argument("--width", type=float, default=DEFAULT_WIDTH, metavar="W",
                   help="boundary-layer width of sat, quasi, tanh and erf [rad/s] (default 0.01, SPEC §13)")
    p.add_argument("--stop-time", type=float, metavar="S", help="simulated time of each run [s] (default: the file's, 30 s)")
    p.add_argument("--step", type=float, metavar="S",
                   help="control period [s]: both controllers' Tc and the communication step (default: the file's, 1 ms)")
    p.add_argument("--preset", default="default", choices=tuple(PRESETS),
                   help="default: the corrected loop; paper-literal: SPEC §13's reproduction setting (zero desired-"
                        "angle derivatives, no yaw and acceleration feed-forward, tanh and erf with w = 1)")
    p.add_argument("--widths", nargs="+", metavar="W",
                   help="sensitivity grid: run every smooth function of --functions at each of these widths [rad/s] "
                        "(space- or comma-separated: --widths 1e-4,1e-3,1e-2,1e-1)")
    p.add_argument("--steps", nargs="+", metavar="S",
                   help="sensitivity grid: the control periods [s] (default: --step; e.g. --steps 1e-4,1e-3,1e-2); "
                        "sign runs once per period")
    p.add_argument("--set", action="append", metavar="COMPONENT.VAR=VALUE",
                   help="a parameter or start value for every run, e.g. --set Plant.m=0.78 (repeatable)")
    p.add_argument("--record", action="append", metavar="PATTERN",
                   help="outputs to record in each results.csv (default: every output; the metrics need the plant's, "
                        "the reference's and the controllers' outputs)")
    p.add_argument("--limit", action="append", metavar="PATTERN=MIN:MAX",
                   help="flight limits that end a diverging run, which the table then lists as diverged "
                        "(default: |phi|, |theta| < 90 deg, |x|,|y|,|z| < 1 km)")
    p.add_argument("--no-limits", action="store_true", help="do not check flight limits")
    p.add_argument("--workers", type=int, metavar="N", help="parallel worker processes (default: min(cores, runs))")
    p.add_argument("--out", default="results/compare", metavar="DIR",
                   help="folder for each run's results (DIR/<case>/results.csv) and the report (default: results/compare)")
    p.add_argument("--report-dir", metavar="DIR", help="folder for report.md, summary.csv and the figures (default: --out)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.set_defaults(func=cmd_compare)
