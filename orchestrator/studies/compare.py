"""The comparison of the ISMC's switching functions (the study of the paper's Sect. 6), as a preset of the
sweep machinery.

A case is one closed-loop run with one switching function, boundary-layer width and control period. The
cases run through the study executors (orchestrator.studies.executors: serial or parallel worker
processes), each worker loading the system once and keeping its instances between cases. Every run
writes its own `<out>/<case>/results.csv` and `metrics.json`; the outcomes carry the metrics the report
(orchestrator.outputs.compare_report) and its conclusion are computed from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from fmus.core.pid_attitude import linear_layer_slope
from fmus.core.switching import NAMES

from ..engine.fmu import FmuVariable
from ..engine.overrides import expand_shortcuts, parameter_value
from ..engine.settings import DEFAULT_STEP, DEFAULT_STOP_TIME
from ..engine.simulation import Simulation
from ..engine.system import System
from ..errors import InputError
from ..project import load_system, run_settings
from .executors import cores, execute
from .metrics import metric_names
from .session import pack_system

#: the five functions in the paper's order of discussion; the last four are the smooth approximations
FUNCTIONS: tuple[str, ...] = tuple(NAMES.values())
SIGN = FUNCTIONS[0]
SMOOTH: tuple[str, ...] = FUNCTIONS[1:]
DEFAULT_WIDTH = 0.01  # rad/s, model §13
#: the torque whose chattering the conclusion and the sensitivity figure use (all three are in the tables)
CHATTERING_SIGNAL = "u2"
TORQUES = ("u2", "u3", "u4")
#: relative differences below this are called ties in the conclusion
TIE = 0.05
#: a run chatters when some torque's increments reverse sign more often than this share of the sample rate
CHATTER_REVERSALS = 0.25
#: parameters that the cases set; --set may not change them behind the table's back (and the option that does)
CASE_PARAMETERS = {"switching": "--functions", "width": "--width/--widths", "Tc": "--step/--steps"}


@dataclass(frozen=True)
class Preset:
    description: str
    shortcuts: dict[str, object]  # parameter name -> value, for every component that has the parameter
    widths: dict[str, float]  # function -> width that replaces --width in the comparison (not in the grid)


PRESETS: dict[str, Preset] = {
    "default": Preset("the corrected loop of the model (derivative filter, yaw and acceleration feed-forward)", {}, {}),
    "paper-literal": Preset(
        "model §13 paper-literal: zero desired-angle derivatives, no yaw or acceleration feed-forward, "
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

    @property
    def smooth_width(self) -> float:
        """The width of a smooth function's case (every case of the grid) [rad/s].

        Raises: ValueError for sign's, which has none."""
        if self.width is None:
            raise ValueError(f"{self.label()}: {self.function} has no width")
        return self.width

    def label(self) -> str:
        width = "" if self.width is None else f" w {self.width:g}"
        return f"{self.function}{width} Tc {ms(self.period)}"

    def folder(self) -> str:
        width = "" if self.width is None else f"_w{self.width:g}"
        return f"{self.function}{width}_Tc{self.period:g}"


@dataclass
class Outcome:
    case: Case
    csv: str
    status: str  # ok | diverged | failed
    message: str = ""
    failed_at_s: float | None = None
    rows: int = 0
    wall_s: float = 0.0
    metrics: dict[str, float] = field(default_factory=dict)  # metrics_row() of an ok run

    @classmethod
    def from_row(cls, case: "Case", csv: str, row: dict[str, Any]) -> "Outcome":
        """The outcome of a case from its row (orchestrator.studies.session.run_case)."""
        ok = row["status"] == "ok"
        names = metric_names()
        return cls(case, csv, row["status"], "" if ok else row.get("reason", row.get("message", "")),
                   row.get("failed_at_s"), int(row.get("rows", 0) or 0), float(row.get("wall_s", 0.0)),
                   {m: row[m] for m in names if m in row} if ok else {})

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def max_abs_s_phi(self) -> float:
        """rad/s, the roll sliding variable's peak (NaN when not recorded or not ok)."""
        return self.metrics.get("max_abs_s_phi", math.nan)

    def position_rmse_m(self) -> float:
        return self.metrics.get("rmse_position_m", math.nan)

    def attitude_rmse_rad(self) -> float:
        """RMS of the attitude error vector (phi, theta, psi) over the run [rad]: what the paper's Figs 7-8 show."""
        return self.metrics.get("rmse_attitude_rad", math.nan)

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


def ms(period: float) -> str:
    """A period in seconds as milliseconds for labels: 0.001 -> '1 ms'."""
    return f"{1e3 * period:g} ms"


def slope_factor(function: str) -> float:
    """c of sw(s) ~ c s / w near 0: 1 for sat, quasi and tanh, 2/sqrt(pi) for erf (NaN for sign)."""
    return math.nan if function == SIGN else linear_layer_slope(function, 1.0)


def effective_gain(function: str, width: float | None, lambda1: float, lambda2: float) -> float:
    """lambda = lambda2 + lambda1 c / w [1/s], the linear gain on s inside the layer (model §18); NaN for sign."""
    if function == SIGN or width is None:
        return math.nan
    return lambda2 + lambda1 * slope_factor(function) / width


def matched_width(function: str, width: float) -> float:
    """The width at which `function` has sat's effective gain at `width`: c w (erf: 1.128 w)."""
    return width * slope_factor(function)


def onset_width(period: float, lambda1: float, lambda2: float) -> float:
    """model §7/§13: below w = lambda1 Tc / (2 - lambda2 Tc) the sampled loop oscillates inside the layer."""
    denominator = 2.0 - lambda2 * period
    if math.isnan(denominator) or math.isnan(lambda1):
        return math.nan  # gains unknown
    return lambda1 * period / denominator if denominator > 0 else math.inf  # inf: unstable at any width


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
    cases: dict[Case, dict[str, Any]]  # case -> its assignments, output and label (a study case)
    lambda1: float
    lambda2: float
    record: list[str] | None = None
    limits: dict[str, tuple[float, float]] | None = None
    out: Path = Path("results/compare")
    match_gain: bool = False

    def gain(self, case: Case) -> float:
        """The case's effective gain lambda = lambda2 + lambda1 c / w on the roll axis [1/s] (NaN for sign)."""
        return effective_gain(case.function, case.width, self.lambda1, self.lambda2)

    def csv(self, case: Case) -> str:
        return self.cases[case]["output"]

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
        if self.match_gain:
            words.append("--match-gain")
        if self.grid:
            words += ["--widths", *(f"{w:g}" for w in self.grid_widths), "--steps", *(f"{p:g}" for p in self.grid_periods)]
        return " ".join(words)


def _functions(items: Sequence[str], switching: FmuVariable) -> list[str]:
    """The functions named (or numbered) in `items`, as the items of the ISMC FMU's Enumeration `switching`."""
    chosen: list[str] = []
    for item in items:
        for name in filter(None, (part.strip() for part in str(item).split(","))):
            try:
                function = switching.enumeration_name(name)
            except ValueError as error:
                raise InputError(f"--functions: {error}") from None
            if function not in FUNCTIONS:
                raise InputError(f"--functions: {function!r} is not one of the functions compared ({', '.join(FUNCTIONS)})")
            if function not in chosen:
                chosen.append(function)
    if not chosen:
        raise InputError("--functions: name at least one switching function")
    return sorted(chosen, key=FUNCTIONS.index)


def _numbers(items: Iterable[str | float], option: str) -> list[float]:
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


def _parameter(system: System, overrides: dict[str, object], component: str, name: str) -> float:
    """A parameter's value as a number in a run (NaN when the FMU has no such parameter)."""
    value = parameter_value(system, overrides, component, name)
    return math.nan if value is None else float(value)  # type: ignore[arg-type]


def make_plan(system: System, path: Path, *, preset: str = "default", functions: Sequence[str] = FUNCTIONS,
              width: float = DEFAULT_WIDTH, stop_time: float | None = None, step: float | None = None,
              widths: Sequence[str | float] = (), steps: Sequence[str | float] = (),
              parameters: dict[str, object] | None = None, record: list[str] | None = None,
              limits: dict[str, tuple[float, float]] | None = None, out: Path = Path("results/compare"),
              match_gain: bool = False) -> Plan:
    """The cases of the comparison and of the grid, each checked against the system before anything runs.

    Parameters mirror `quadcosim compare`'s options: `functions` names or codes (commas allowed), `widths`
    and `steps` the sensitivity grid (numbers or comma-separated texts), `parameters` 'Component.variable'
    -> value for every run (not the ones the cases set), `limits` None for the project's flight limits,
    `match_gain` every smooth function at the width that gives it sat's effective gain at `width` (erf at
    1.128 w; the preset's widths are then not used): the shapes compared at one linear gain.
    Raises: InputError naming the option of a bad value.
    """
    structure = system.structure
    ismc = next((c for c in system.components if system.models[c].variables.get("switching") is not None
                 and system.models[c].variables["switching"].items), None)
    if ismc is None:
        raise InputError(f"{path}: no component has an Enumeration parameter 'switching' (an ISMC) to compare")
    chosen = _functions(functions, system.models[ismc].variables["switching"])
    stop_time = stop_time if stop_time is not None else (structure.stop_time or DEFAULT_STOP_TIME)
    period = step if step is not None else (structure.step_size or DEFAULT_STEP)
    (width,) = _positive([width], "--width")
    _positive([period], "--step")
    user: dict[str, object] = {}
    for name, value in (parameters or {}).items():
        variable = name.partition(".")[2]
        if variable in CASE_PARAMETERS:
            raise InputError(f"--set {name}: compare sets {variable!r} in every case; use {CASE_PARAMETERS[variable]}")
        user[name] = value
    the_preset = PRESETS[preset]
    if match_gain:
        comparison = [Case(f, None if f == SIGN else matched_width(f, width), period) for f in chosen]
    else:
        comparison = [Case(f, None if f == SIGN else the_preset.widths.get(f, width), period) for f in chosen]
    grid: list[Case] = []
    grid_widths = _positive(_numbers(widths, "--widths"), "--widths")
    grid_periods = _positive(_numbers(steps, "--steps"), "--steps")
    if grid_widths or grid_periods:
        grid_widths = grid_widths or [width]
        grid_periods = grid_periods or [period]
        for p in grid_periods:
            for f in chosen:
                grid += [Case(f, None, p)] if f == SIGN else [
                    Case(f, matched_width(f, w) if match_gain else w, p) for w in grid_widths]
        if not any(f != SIGN for f in chosen):
            raise InputError("--widths/--steps: the sensitivity grid needs a smooth function in --functions")

    out = Path(out)
    cases: dict[Case, dict[str, Any]] = {}
    for case, folder in [(c, c.function) for c in comparison] + [(c, f"grid/{c.folder()}") for c in grid]:
        if case in cases:
            continue  # a grid point that the comparison already runs
        shortcuts = {**the_preset.shortcuts, "switching": case.function, "Tc": case.period}
        if case.width is not None:
            shortcuts["width"] = case.width
        overrides = {**expand_shortcuts(system, shortcuts), **user}
        # checks every name, value and pattern before any worker starts
        Simulation(system, run_settings(stop_time=stop_time, step=case.period, overrides=overrides, record=record,
                                        limits=limits))
        cases[case] = {"index": len(cases), "id": case.folder(), "label": case.label(), "assignments": overrides,
                       "output": str(out / folder / "results.csv")}

    # the roll axis's reaching-law gains, for the onset estimate (u2 is the measured torque)
    overrides = next(iter(cases.values()))["assignments"]
    lambda1, lambda2 = (_parameter(system, overrides, ismc, name) for name in ("lambda1_phi", "lambda2_phi"))
    return Plan(path, preset, stop_time, period, width, chosen, grid_widths, grid_periods, comparison, grid,
                cases, lambda1, lambda2, record, limits, out, match_gain)


def run_compare(path: Path, *, executor: str = "processes", workers: int | None = None,
                on_start: Callable[[Plan, int], None] | None = None,
                on_outcome: Callable[["Outcome", int, int], None] | None = None, **plan_options) -> tuple[Plan, dict]:
    """Plan and run a comparison: (plan, {case: Outcome}).

    Parameters: `path` the system; `executor` serial | processes | dask; `workers` parallel workers (default
    min(cores, runs)); `on_start(plan, workers)` called before the runs, `on_outcome(outcome, finished, total)`
    as each run finishes; the other keywords
    are make_plan's.
    Raises: InputError for bad options (nothing runs); KeyboardInterrupt (the finished runs' files stay).
    """
    if workers is not None and workers < 1:
        raise InputError(f"--workers: {workers} is not a positive number")
    with load_system(path) as system:
        plan = make_plan(system, Path(path), **plan_options)
    workers = min(workers or cores(), len(plan.cases))
    if workers <= 1 and executor == "processes":
        executor = "serial"
    if on_start is not None:
        on_start(plan, workers)
    by_id = {spec["id"]: case for case, spec in plan.cases.items()}
    outcomes: dict[Case, Outcome] = {}
    settings = {"stop_time": plan.stop_time, "step": plan.period, "algorithm": "ordered", "metrics": metric_names(),
                "record": plan.record, "limits": plan.limits, "origin": "compare"}
    jobs = sorted(plan.cases.items(), key=lambda item: item[0].key())

    def finished(row: dict[str, Any]) -> None:
        case = by_id[row["case_id"]]
        outcomes[case] = Outcome.from_row(case, plan.cases[case]["output"], row)
        if on_outcome is not None:
            on_outcome(outcomes[case], len(outcomes), len(jobs))

    # every case's step is its control period
    execute(pack_system(path), [dict(spec, settings={"step": case.period}) for case, spec in jobs], settings,
            finished, executor=executor, workers=workers)
    return plan, outcomes


def pareto_front(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the points (cost a, cost b), both lower-is-better, that no other point beats in both: the
    Pareto front of, e.g., attitude RMSE against chattering, sorted by the first cost. NaN points are left out."""
    keep = [i for i, (a, b) in enumerate(points) if math.isfinite(a) and math.isfinite(b)]
    front = [i for i in keep if not any(points[j][0] <= points[i][0] and points[j][1] <= points[i][1]
                                        and points[j] != points[i] for j in keep)]
    return sorted(front, key=lambda i: points[i])
