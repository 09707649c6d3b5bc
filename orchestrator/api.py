"""The Python API, the counterpart of `fmpy.simulate_fmu` for whole systems (re-exported by `orchestrator`).

    from orchestrator import simulate
    r = simulate("ssp/SystemStructure.ssd", stop_time=5, parameters={"AttitudeController.switching": "sign"})
    r["Plant.x"], r.metrics().rmse_x_m, r.status

Every function here applies this project's defaults (orchestrator.project): the default system when no
path is given, the flight limits, the `Tc` sample-period convention. Enumerations (the ISMC's switching
function) take their items' names.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

from . import project
from .adapters import ENGINES, run_engine
from .engine.interrupt import DeferredInterrupt
from .engine.progress import Progress
from .engine.recorder import read_results
from .engine.result import SimulationResult
from .engine.simulation import Simulation as EngineSimulation
from .engine.state import SavedState
from .engine.system import System
from .engine.validate import problems_of
from .engine.settings import RunSettings
from .errors import InputError, did_you_mean
from .studies.metrics import result_metrics

if TYPE_CHECKING:  # imported where used: the analysis needs the `analysis` extra (scipy, python-control)
    from .studies.analysis import Analysis, Flight
    from .studies.baselines import LqgDesignResult
    from .studies.compare import Case, Outcome, Plan
    from .studies.sweep import SweepResult

Limits = dict[str, tuple[float, float]]
#: which components run isolated: True every one, or their names
Isolate = bool | list[str] | tuple[str, ...]


def system_path(path: str | Path | None) -> Path:
    """The file of a system given by its path, by the name of one shipped with quadcosim ('PidAttitude',
    'Wind'), or None for the default system (ssp/SystemStructure.ssd of the project's home; see
    orchestrator.project). Raises: InputError for a name that is neither a file nor a shipped system."""
    return project.system_path(path) if path is not None else project.default_system()


def load_system(path: str | Path | None = None) -> System:
    """Read a system and load its FMUs.

    Parameters:
        path: an .ssd/.ssp, a shipped system's name, or None for the default system (ssp/SystemStructure.ssd).

    Returns:
        A System, a context manager that owns its one work folder (removed when it is closed).

    Raises:
        SspError: listing every problem of the file and its FMUs (a missing FMU names the command that builds it).
        InputError: for an unknown name.
    """
    return project.load_system(system_path(path))


@dataclasses.dataclass(frozen=True)
class RunOptions:
    """How one run goes: the options of `simulate()`, `Simulation` and `quadcosim run`, defined once.

    None means the system file's value (its DefaultExperiment), else the default. The CLI's options are these
    names in kebab case (`--stop-time`, `--output-interval`, `--save-state`, ...).

    Attributes:
        stop_time: simulated time to stop at [s] (None: the file's, else 10 s).
        step: the communication step [s] (None: the file's, else 1 ms); it must divide every controller's `Tc`.
        start_time: [s] (None: the file's, else 0).
        parameters: 'Component.variable' -> value: start values and parameters, applied after the .ssv values
            (an Enumeration may be given by its item's name).
        record: patterns of the outputs to keep ('Plant.*'); None: every output.
        algorithm: 'ordered' (outputs propagated in feedthrough order, no added delay) or 'jacobi'.
        limits: 'pattern' -> (min, max) that stop a diverging run; None: the project's flight limits
            (|phi|, |theta| < 90 deg, |x|, |y|, |z| < 1 km); {}: none.
        output_interval: record only the communication points that are whole multiples of this interval [s]
            from the start (a whole number of steps); None: every one.
        output: a results.csv (or .parquet) to write as the run goes.
        engine: 'quadcosim' (our master), 'libcosim' or 'fmpy-ssp' (Jacobi-type engines).
        progress: True for a progress report on stderr, or a callable taking the simulated time.
        check: raise the run's SimulationError (it carries the result as `error.result`); False: return the
            result with status 'diverged' or 'failed' and its `error`.
        keep: keep the rows in the result (`values`); False for long runs written to `output`; a sequence of
            recorded names keeps only those columns and the time (our engine; another keeps every column).
        start_from: a saved state (or its file, from `save_state`): the run goes on from its time, every FMU
            restored (parameters included), to `stop_time`.
        save_state: write every FMU's state at the stop time to this file.
        isolate: run FMUs each in a process of its own (engine/isolation.py), so that a crash or a hang of one
            stops the run with an FmuCrashError or FmuTimeoutError instead of ending this process: True every
            component's, names those components' (the file's isolation annotations apply in any case).
        step_timeout: the longest one call into an isolated FMU may take [s] (None: the file's, else 60 s;
            0: no limit); then the run stops and the FMU's process is killed.
        sample_periods: 'Component' -> the name of its Real parameter [s] that is its sample period, for a block
            whose parameter is not named `Tc` (an FMU of another tool: {'AttitudeController': 'Ts'}); the step
            must divide it, checked before anything runs.
    """

    stop_time: float | None = None
    step: float | None = None
    start_time: float | None = None
    parameters: Mapping[str, object] | None = None
    record: Sequence[str] | None = None
    algorithm: str = "ordered"
    limits: Limits | None = None
    output_interval: float | None = None
    output: str | Path | None = None
    engine: str = "quadcosim"
    progress: bool | Callable[[float], None] = False
    check: bool = True
    keep: bool | Sequence[str] = True
    start_from: str | Path | SavedState | None = None
    save_state: str | Path | None = None
    isolate: Isolate = False
    step_timeout: float | None = None
    sample_periods: Mapping[str, str] | None = None

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise InputError(f"unknown engine {self.engine!r}: use one of {', '.join(ENGINES)}")
        if self.engine != "quadcosim" and (self.start_from is not None or self.save_state is not None):
            raise InputError(f"saved states are our master's (start_from, save_state; --start-from, --save-state): "
                             f"engine {self.engine} runs without them")
        if self.engine != "quadcosim" and (self.isolate or self.step_timeout is not None):
            raise InputError(f"--isolate and --step-timeout are our master's (isolate, step_timeout): "
                             f"engine {self.engine} runs the FMUs its own way")

    @classmethod
    def of(cls, options: "RunOptions | None" = None, **changes: Any) -> "RunOptions":
        """`options` (default: all defaults) with some fields changed.

        Raises:
            InputError: naming a keyword that is not an option.
        """
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            names = [f.name for f in dataclasses.fields(cls)]
            raise InputError(f"{unknown[0]!r} is not a run option{did_you_mean(unknown[0], names)}")
        return dataclasses.replace(options or cls(), **changes)

    def settings(self) -> RunSettings:
        """The engine's RunSettings of these options, with this project's defaults (limits, the `Tc` rule)."""
        return project.run_settings(start_time=self.start_time, stop_time=self.stop_time, step=self.step,
                                    algorithm=self.algorithm, overrides=dict(self.parameters or {}),
                                    record=None if self.record is None else list(self.record), limits=self.limits,
                                    output_interval=self.output_interval,
                                    isolate=self.isolate if isinstance(self.isolate, bool) else tuple(self.isolate),
                                    step_timeout=self.step_timeout,
                                    sample_periods=dict(self.sample_periods or {}))


class Simulation(EngineSimulation):
    """A system's FMU instances, kept between runs: `run(parameters)` resets them (fmi2Reset) and runs again.

    For sweeps and optimisation:

        with load_system() as system, Simulation(system, stop_time=5) as sim:
            for w in (0.01, 0.1):
                print(sim.run({"AttitudeController.width": w}).metrics().rmse_phi_rad)

    Parameters:
        system: a loaded System (load_system()).
        options: a RunOptions (its fields are documented there).
        **changes: RunOptions fields as keywords, on top of `options` (simulate()'s: stop_time, step,
            parameters, ...).

    Raises:
        InputError: for a bad option or value (nothing is instantiated then).
    """

    def __init__(self, system: System, options: RunOptions | None = None, **changes: Any) -> None:
        super().__init__(system, RunOptions.of(options, **changes).settings(), metrics=result_metrics)

    def run(self, parameters: dict[str, object] | None = None, **options: Any) -> SimulationResult:
        return super().run(parameters, **options)


def simulate(system_or_path: System | str | Path | None = None, options: RunOptions | None = None,
             **changes: Any) -> SimulationResult:
    """Run a system once and return its result, as `fmpy.simulate_fmu` does for one FMU.

        simulate("ssp/Wind.ssd", stop_time=5, parameters={"AttitudeController.switching": "sign"})

    Parameters:
        system_or_path: a loaded System, an .ssd/.ssp path, a shipped system's name ('Wind'), or None for
            the default system (Fig. 3).
        options: a RunOptions (its fields are documented there).
        **changes: RunOptions fields as keywords, on top of `options`: stop_time, step, start_time,
            parameters, record, algorithm, limits, output, output_interval, engine, progress, check, keep,
            start_from, save_state, sample_periods.

    Returns:
        A SimulationResult: `values` (structured array: 'time', then 'Component.variable', as
        fmpy.util.plot_result and write_csv take), status, error, settings, wall time, metrics().

    Raises:
        InputError: for bad input (before anything runs); SspError for a broken system file.
        SimulationError: (with check) when an FMU fails or the flight diverges, after every row before the
            fault was handed over.
    """
    options = RunOptions.of(options, **changes)
    if isinstance(system_or_path, System):
        return execute(prepare(system_or_path, options), options)
    with load_system(system_or_path) as system:
        return execute(prepare(system, options), options)


def prepare(system: System, options: RunOptions) -> Simulation:
    """The Simulation of one run of `options` on `system`, every input checked: nothing is instantiated or
    written, so a caller can check first and then create its output folder.

    Parameters:
        system: a loaded System.
        options: the run's options.

    Returns:
        The Simulation, to hand to `execute` (for another engine it only checked the inputs).

    Raises:
        InputError: for a bad option, value or saved state, or `save_state` with an FMU that cannot save its
            state (refused here, not at the stop time).
    """
    sim = Simulation(system, options)
    if options.save_state is not None:
        unable = [name for name, model in system.models.items() if not model.can_save_state]
        if unable:
            model = system.models[unable[0]]
            raise InputError(f"--save-state: {unable[0]} ({model.path.name}) cannot save its state: its "
                             "modelDescription.xml does not declare canGetAndSetFMUstate and canSerializeFMUstate"
                             + (f" (nor do {', '.join(unable[1:])})" if len(unable) > 1 else "")
                             + "; run without --save-state")
    if options.start_from is not None:
        # a saved state holds every FMU's parameters, fixed after initialization: the one rule of saved states
        fixed = [f"{comp}.{var.name}" for comp, items in sim.overrides.items() for var, _ in items
                 if var.causality == "parameter"]
        if fixed:
            raise InputError(f"--set {fixed[0]}: a saved state holds every FMU's parameters (fixed after "
                             "initialization); run without --start-from to change them")
        start = options.start_from
        sim.restore(start if isinstance(start, SavedState) else SavedState.read(Path(start)))
    return sim


def execute(sim: Simulation, options: RunOptions) -> SimulationResult:
    """Run a prepared Simulation once with `options` (the same that prepared it); see simulate().

    Parameters:
        sim: the Simulation prepare() returned.
        options: the options that prepared it.

    Returns:
        The SimulationResult.

    Raises:
        SimulationError: (with `options.check`) when an FMU fails or the flight diverges.
        KeyboardInterrupt: after the rows computed so far are handed over.
    """
    system, engine, output = sim.system, options.engine, options.output
    label = f"run {system.origin.name}" if engine == "quadcosim" else f"{engine} {system.origin.name}"
    meter = Progress(sim.start_time, sim.stop_time, label) if options.progress is True else None
    report = meter if meter is not None else (options.progress if callable(options.progress) else None)
    interrupt = DeferredInterrupt()

    def on_progress(t: float) -> None:  # between steps: a deferred Ctrl-C stops the run here
        interrupt.check(t)
        if report is not None:
            report(t)

    try:
        with interrupt:
            if engine == "quadcosim":
                with sim:
                    result = sim.run(output=None if output is None else Path(output), progress=on_progress,
                                     check=options.check, keep=options.keep)
                    if options.save_state is not None and result.ok:
                        result.settings["saved_state"] = str(sim.checkpoint().write(Path(options.save_state)))
                    return result
            settings = dataclasses.replace(sim.settings, algorithm="jacobi")
            result = run_engine(engine, system.origin, settings, output=None if output is None else Path(output),
                                progress=on_progress, check=options.check,
                                keep=options.keep if isinstance(options.keep, bool) else True)
            result.metrics_function = result_metrics
            return result
    finally:
        if meter is not None:
            meter.done()


def validate(path: str | Path | None = None) -> list[str]:
    """Every problem of a system file and its FMUs at once: XSD, structure, FMU validity (fmpy's), names,
    kinds, types, units, parameter values, algebraic loops.

    Never raises for a bad file: that is what the messages are for.

    Parameters:
        path: an .ssd, .ssp or folder, or a shipped system's name; None: the default system.

    Returns:
        One message per problem, each naming the file, line and element; [] when there are none.
    """
    try:
        resolved = system_path(path)
    except InputError as error:
        return [error.describe()]
    return problems_of(resolved, project.RENAMED_VARIABLES)


def run_sweep(spec: str | Path, out_dir: str | Path, *, executor: str = "dask", workers: int | None = None,
              resume: bool = False, scheduler: str | None = None, retry_failed: bool = False,
              stop_time: float | None = None, step: float | None = None, report: bool = True,
              progress: bool = False, command: str | None = None, isolate: Isolate | None = None,
              step_timeout: float | None = None) -> SweepResult:
    """Run a sweep file's cases (orchestrator.studies.sweep) and write its report (report.md and figures).

    Parameters:
        spec: a sweep file, or the name of one shipped with quadcosim ('quick' for ssp/sweeps/quick.toml).
        out_dir: the folder of results.csv, report.md and the figures.
        executor: 'serial', 'processes' or 'dask'.
        workers: the size of the process pool or of the local Dask cluster (default: the cores).
        resume: keep the cases already in out_dir/results.csv and run the rest.
        scheduler: the address of an existing Dask cluster to run on ('tcp://HOST:PORT').
        retry_failed: with resume, run the failed cases again too.
        stop_time: overrides the sweep file's stop time [s].
        step: overrides the sweep file's communication step [s].
        report: write out_dir/report.md and its figures.
        progress: a progress bar over the cases on stderr.
        command: the command line recorded in sweep.json.
        isolate: FMUs each in a process of its own, as simulate's (None: the sweep file's), so that a case
            whose FMU crashes or hangs is recorded as crashed or timed out.
        step_timeout: the longest an isolated FMU's call may take [s], as simulate's (None: the sweep file's).

    Returns:
        A SweepResult whose `rows` have typed metrics.

    Raises:
        InputError: for a bad sweep file or when no case can run.
    """
    from .studies.sweep import run_sweep as _run_sweep

    result = _run_sweep(project.sweep_path(spec), Path(out_dir), executor=executor, scheduler=scheduler, workers=workers,
                        resume=resume, retry_failed=retry_failed, stop_time=stop_time, step=step, progress=progress,
                        command=command, isolate=None if isolate is None else
                        (isolate if isinstance(isolate, bool) else list(isolate)), step_timeout=step_timeout)
    if report:
        from .outputs.sweep_report import write_report as write_sweep_report

        result.report = write_sweep_report(result.spec, result.text_rows, Path(out_dir), result.meta)
    return result


@dataclasses.dataclass
class CompareResult:
    """A comparison: its plan, every case's outcome, and the files written."""

    plan: Plan
    outcomes: dict[Case, Outcome]
    report: Path | None = None
    summary: Path | None = None
    figures: dict[str, Path] = dataclasses.field(default_factory=dict)


def compare(path: str | Path | None = None, *, out: str | Path = "results/compare", report_dir: str | Path | None = None,
            plots: bool = True, executor: str = "processes", workers: int | None = None,
            on_start: Callable[[Plan, int], None] | None = None,
            on_outcome: Callable[[Outcome, int, int], None] | None = None, **options: Any) -> CompareResult:
    """Compare the ISMC's switching functions and write the report (report.md, summary.csv, figures).

    Parameters:
        path: the system (a path or a shipped system's name; None: the default one).
        out: the runs' folder (each run's results.csv and metrics.json).
        report_dir: the folder of report.md, summary.csv and the figures (default: `out`).
        plots: draw the figures.
        executor: 'serial', 'processes' or 'dask'.
        workers: the number of parallel workers (default: min(cores, runs)).
        on_start: called as on_start(plan, workers) before the runs.
        on_outcome: called as on_outcome(outcome, finished, total) as each run finishes.
        **options: as orchestrator.studies.compare.make_plan (preset, functions, width, match_gain, stop_time,
            step, widths, steps, parameters, record, limits).

    Returns:
        A CompareResult: the plan, every case's outcome and the files written.

    Raises:
        InputError: for bad options or parameters (before anything runs).
    """
    from .outputs import compare_figures
    from .outputs.compare_report import write_report as write_compare_report
    from .outputs.compare_report import write_summary
    from .studies.compare import run_compare

    path = system_path(path)
    if path.is_absolute() and path.is_relative_to(Path.cwd()):
        path = path.relative_to(Path.cwd())  # as the user would type it, in the report's command line
    plan, outcomes = run_compare(path, executor=executor, workers=workers, on_start=on_start, on_outcome=on_outcome,
                                 out=Path(out), **options)
    report_dir = Path(report_dir) if report_dir is not None else Path(out)
    report_dir.mkdir(parents=True, exist_ok=True)
    summary = write_summary(report_dir / "summary.csv", outcomes.values(), plan)
    figures: dict[str, Path] = {}
    if plots:
        series: dict[str, compare_figures.Series] = {c.function: read_results(Path(outcomes[c].csv)) for c in plan.comparison
                                                     if Path(outcomes[c].csv).exists()}
        figures = compare_figures.comparison_figures(plan, outcomes, series, report_dir)
    report = write_compare_report(plan, outcomes, report_dir, figures)
    return CompareResult(plan, outcomes, report, summary, figures)


@dataclasses.dataclass
class AnalyzeResult:
    """A linear analysis: what was computed (the loop, margins.csv's rows, the flights) and the files written."""

    analysis: "Analysis"
    margins: Path
    report: Path | None = None
    figures: dict[str, Path] = dataclasses.field(default_factory=dict)
    injection: Path | None = None  # injection.csv, with inject=True

    @property
    def rows(self) -> list[dict[str, Any]]:
        return self.analysis.rows


def analyze(path: str | Path | None = None, *, parameters: dict[str, object] | None = None,
            widths: list[float] | None = None, motor_time_constants: list[float] | None = None,
            functions: Sequence[str] | None = None, out: str | Path = "results/analyze",
            flights: bool = True, plots: bool = True, stop_time: float = 4.0, workers: int | None = None,
            on_flight: "Callable[[Flight], None] | None" = None, command: str | None = None,
            inject: bool = False) -> AnalyzeResult:
    """model §18's linear analysis of a system's ISMC attitude loop, with the sign limit cycle measured.

    Parameters:
        path: the system (a path or a shipped name; None: the default one).
        parameters: 'Component.variable' -> value applied to the loop and to the flights.
        widths: the boundary-layer widths of the grid [rad/s] (default: the model's, plus the system's own).
        motor_time_constants: the motor time constants of the grid [s] (default: the model's, plus the system's own).
        functions: the switching functions (None: all five).
        out: the folder of margins.csv, report.md and the figures (bode.png, nyquist.png, margins.png,
            limit_cycle.png).
        flights: fly sign at every tau_m the system can (a motor block is needed for tau_m > 0) and put the
            measured limit cycle next to the describing function's.
        plots: draw the figures.
        stop_time: the simulated time of each flight [s].
        workers: processes for the flights (1 or None: serial).
        on_flight: called with each flight as it ends.
        command: the command line the report shows.
        inject: measure the roll loop gain at crossover by sinusoid injection into injection.csv.

    Returns:
        An AnalyzeResult (`rows` are margins.csv's, numbers as numbers).

    Raises:
        InputError: for bad options or parameters, or a system without the ISMC.
    """
    from .outputs.analysis_report import analysis_figures, write_analysis_report, write_injection, write_margins
    from .studies.analysis import analyze as _analyze
    from .studies.compare import FUNCTIONS

    resolved = system_path(path)
    out = Path(out)
    analysis = _analyze(resolved, parameters=dict(parameters or {}), widths=widths,
                        motor_time_constants=motor_time_constants,
                        functions=FUNCTIONS if functions is None else tuple(functions), flights=flights,
                        stop_time=stop_time, executor="processes" if (workers or 1) > 1 else "serial",
                        workers=workers, on_flight=on_flight, inject=inject)
    out.mkdir(parents=True, exist_ok=True)
    margins = write_margins(analysis.rows, out / "margins.csv")
    injection = write_injection(analysis.injections, out / "injection.csv") if inject else None
    figures = analysis_figures(analysis, out) if plots else {}
    command = command or f"quadcosim analyze {resolved}"
    report = write_analysis_report(analysis, out, figures, command)
    return AnalyzeResult(analysis, margins, report, figures, injection)


@dataclasses.dataclass
class StudyResult:
    """The study (`quadcosim study`): the runs, the numbers behind the report, and the files written."""

    run: Any  # orchestrator.studies.study.StudyRun
    findings: Any  # orchestrator.studies.findings.Findings
    report: Path
    margins: Path
    figures: dict[str, Path] = dataclasses.field(default_factory=dict)
    tables: dict[str, Path] = dataclasses.field(default_factory=dict)
    conclusion: dict[str, list[str]] = dataclasses.field(default_factory=dict)  # category -> the report's sentences


def _json_number(value: Any) -> Any:
    """study.json holds plain numbers: numpy's scalars as Python's (NaN is not JSON: refused by allow_nan=False
    before this is asked; the summary stores None for a missing number)."""
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not a JSON number")


def study_summary(out: str | Path) -> str:
    """The summary of the study in `out` (the README's block): study_report.summary_markdown of its study.json.

    Raises: InputError when `out` holds no study with a summary (run `quadcosim study` or `--report-only` first).
    """
    import json

    from .outputs.study_report import summary_markdown

    path = Path(out) / "study.json"
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("no study.json: run `quadcosim study` there first", file=path) from None
    except ValueError as error:
        raise InputError(f"not valid JSON: {error}", file=path) from None
    if "summary" not in meta:
        raise InputError("has no summary: write it with `quadcosim study --report-only`", file=path)
    return summary_markdown(meta["summary"])


def study(out: str | Path = "results/study", *, quick: bool = False, scheduler: str | None = None,
          workers: int | None = None, executor: str | None = None, resume: bool = False, report_only: bool = False,
          progress: bool = False, command: str | None = None,
          on_part: Callable[[Any, SweepResult], None] | None = None, isolate: Isolate | None = None,
          step_timeout: float | None = None) -> StudyResult:
    """The paper's claims examined (model §18-§20): every part of the study run through the sweep machinery,
    the linear analysis of the loop with the motor block, and the report with its figures and tables.

    Parameters:
        out: the study's folder (docs/results/study for the committed one).
        quick: the CI version (3 seeds, short flights, fewer levels).
        scheduler: a Dask cluster's address to run the parts on.
        workers: the size of the process pool (default: the cores).
        executor: 'serial', 'processes' or 'dask' (default: dask with a scheduler, else serial for one
            worker and processes otherwise).
        resume: keep the cases already in each part's results.csv.
        report_only: write the report from the results already in `out` (nothing runs).
        progress: a progress bar per part.
        command: the command line the report shows.
        on_part: called as on_part(part, sweep_result) after each part.
        isolate: FMUs each in a process of its own (written into every part's sweep.toml).
        step_timeout: the longest an isolated FMU's call may take [s] (written into every part's sweep.toml).

    Returns:
        A StudyResult (`findings` holds every number the report states; study.json gets the summary's
        data, which `study_summary` words).

    Raises:
        InputError: for bad options, or (`report_only`) missing results.
    """
    import json

    from .outputs.analysis_report import analysis_figures, loops_shown, write_margins
    from .outputs.study_figures import study_figures
    from .outputs.study_report import conclusion as study_conclusion
    from .outputs.study_report import summary_data
    from .outputs.study_report import write_report as write_study_report
    from .outputs.study_report import write_tables
    from .studies.analysis import Flight, analyze as analyze_loop, attach_measurements
    from .studies.findings import findings as study_findings
    from .studies.injection import measure_loop_gain
    from .studies.linear import loop_margins
    from .studies.study import load_study, run_study

    out = Path(out)
    if report_only:
        run = load_study(out, quick if quick else None)
    else:
        run = run_study(out, quick=quick, executor=executor, scheduler=scheduler, workers=workers, resume=resume,
                        progress=progress, command=command, on_part=on_part,
                        isolate=None if isolate is None else (isolate if isinstance(isolate, bool) else list(isolate)),
                        step_timeout=step_timeout)
    grid: dict[str, Any] = {"widths": [5e-4, 1e-3, 1e-2], "motor_time_constants": [0.0, 0.02]} if run.plan.quick else {}
    analysis = analyze_loop(project.system_path("RealisticMotors"), flights=False, **grid)
    measured = [Flight("sign", None, float(r["tau_m"]), metrics=r) for r in run.rows("motor_check")
                if r["controller"] == "sign"]
    attach_measurements(analysis.rows, measured)
    margins = write_margins(analysis.rows, out / "margins.csv")
    injected = []  # the loop gain measured by injection at half, once and twice the crossover, on the Bode diagram
    shown = [lp for lp in loops_shown(analysis) if lp.width == analysis.setting.width and lp.switching != "sign"]
    for loop in [lp for lp in shown if lp.tau_m > 0.0][:1] if run.plan.quick else shown:
        crossover = loop_margins(loop).crossover_rad_s
        if math.isfinite(crossover):
            injected += [(loop, measure_loop_gain(loop, k * crossover, parameters=analysis.setting.nominal))
                         for k in (0.5, 1.0, 2.0)]
    figures = analysis_figures(analysis, out, injected)
    numbers = study_findings(run)
    figures.update(study_figures(numbers, out))
    tables = write_tables(numbers, out)
    ran = [s.get("command") for s in run.sessions if s.get("command")]
    command_shown = (ran[0] if report_only and ran else command) or \
        ("quadcosim study" + (" --quick" if run.plan.quick else "") + f" --out {out}")
    summary = summary_data(numbers, analysis.rows)
    meta_path = out / "study.json"
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    meta["summary"] = summary
    meta_path.write_text(json.dumps(meta, indent=2, allow_nan=False, default=_json_number) + "\n")
    report = write_study_report(numbers, analysis.rows, out, figures, tables, command_shown, summary)
    return StudyResult(run, numbers, report, margins, figures, tables, study_conclusion(numbers, analysis.rows))


def design_lqg(path: str | Path | None = "Realistic", *, parameters: Mapping[str, object] | None = None,
               angle_tolerance: float | None = None, rate_tolerance: float | None = None,
               integral_tolerance: float | None = None, command_tolerance: float | None = None,
               disturbance: float | None = None, torque_error: float | None = None,
               out: str | Path | None = None) -> "LqgDesignResult":
    """Design the LQG attitude controller (model §21) for a system: its gains from the system's plant inertias,
    motor time constant and sensor noise and delays, and stated weights, by the discrete Riccati equations.

    Parameters: `path` the system (a path or a shipped name; default 'Realistic'; None: the blocks' defaults);
    `parameters` 'Component.variable' -> value applied first (e.g. {'Motors.tau_m': 0.05}); Bryson's tolerances
    (None: model §21's defaults): `angle_tolerance` [rad], `rate_tolerance` [rad/s] (math.inf: not weighted),
    `integral_tolerance` [rad s], `command_tolerance` [rad/s^2]; the Kalman filter's own weights: `disturbance`
    [rad/s^2 per sample] (unmodelled angular acceleration) and `torque_error` [rad/s^2 per sample]; `out` where
    to write the design as a parameter set (.ssv) of the LqgAttitudeController (None: not written).
    Returns: an LqgDesignResult (the gains, the poles, the margins per axis; `.file` the .ssv written or None).
    Raises: InputError for a system without a plant or sensors, a bad weight, or sensors the filter cannot
    take (delays that differ, sampling slower than Tc).
    """
    from fmus.core.lqg import LqgNoise, LqgWeights

    from .studies.baselines import design_lqg as _design, lqg_parameter_set

    given = {"angle_tolerance": angle_tolerance, "rate_tolerance": rate_tolerance,
             "integral_tolerance": integral_tolerance, "command_tolerance": command_tolerance}
    weights = LqgWeights()._replace(**{k: float(v) for k, v in given.items() if v is not None})
    noise = LqgNoise()._replace(**{k: float(v) for k, v in (("disturbance", disturbance), ("torque", torque_error))
                                   if v is not None})
    result = _design(system_path(path) if path is not None else None, dict(parameters or {}), weights, noise)
    if out is not None:
        target = Path(out)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(lqg_parameter_set(result))
        result = dataclasses.replace(result, file=target)
    return result


@dataclasses.dataclass
class EvaluateResult:
    """A candidate attitude controller scored (`quadcosim evaluate`): the runs and the scorecard's files."""

    run: Any  # orchestrator.studies.evaluate.EvaluationRun: every controller's sweep, comparisons, failures
    scorecard: Path  # scorecard.md
    table: Path  # scorecard.csv
    figures: list[Path] = dataclasses.field(default_factory=list)

    @property
    def comparisons(self) -> list[Any]:
        """The candidate against each built-in controller, per scenario and metric (statistics.Comparison)."""
        return self.run.comparisons

    @property
    def failures(self) -> list[Any]:
        """The runs that did not finish, with their controller, scenario, seed, status and time."""
        return self.run.failures


def evaluate(controller: str | Path, *, map: str | Path | None = None, seeds: int = 10, quick: bool = False,
             scheduler: str | None = None, workers: int | None = None, out: str | Path = "results/evaluate",
             executor: str | None = None, resume: bool = False, isolate: Isolate | None = None,
             progress: bool = False, command: str | None = None, baselines: str | Path | None = None,
             on_part: Callable[[str, SweepResult], None] | None = None) -> EvaluateResult:
    """Score an attitude-controller FMU of any tool: fly it in the AttitudeController's place in the realistic
    loop through the scenario suite (nominal, sensor noise, torque gusts, a CG offset, the inertias and the mass
    off one at a time, a large initial roll, a climb that saturates the allocator, the sample periods), beside
    the ISMC (sat), the STA, the matched PID, the LQG and INDI on the same seeds, and write the scorecard.

    Parameters:
        controller: the candidate's .fmu (FMI 2.0 or 3.0), or a built-in controller's name (`ismc-sat`, `sta`,
            `pid-matched`, `lqg`, `indi`): its scorecard against the other four, from its own runs.
        map: a map file of its names (`quadcosim evaluate --print-map-template`; None: our names).
        seeds: paired seeds per scenario (>= 2; quick uses 2).
        quick: fewer scenarios and 2 s flights (CI).
        scheduler: a Dask cluster's address to run the cases on.
        workers: the size of the process pool (default: the cores).
        out: the folder of the scorecard and of every controller's sweep (resumable with `resume`).
        executor: 'serial', 'processes' or 'dask' (default: dask with a scheduler, else processes).
        resume: keep the cases already in each controller's results.csv.
        isolate: run FMUs each in a process of their own: None isolates the components quadcosim did not
            build (the candidate, from another tool); True every one; False none.
        progress: a progress bar per controller.
        command: the command line the scorecard shows.
        baselines: a folder for the built-in controllers' sweeps instead of `out`, their finished cases kept:
            several candidates scored against one set of built-in runs.
        on_part: called as on_part(controller_label, sweep_result) after each controller.

    Returns:
        An EvaluateResult (`run.results` every controller's SweepResult; `comparisons`, `failures`).

    Raises:
        InputError: for a file that is not an FMU, a bad map, an input of the FMU left unconnected, a missing
            torque output, or a bad option, before anything runs.
    """
    from .outputs.evaluate_report import write_scorecard
    from .studies.evaluate import read_map, run_evaluation

    mapping = read_map(map) if map is not None else None
    run = run_evaluation(controller, out, mapping=mapping, seeds=seeds, quick=quick, executor=executor,
                         scheduler=scheduler, workers=workers, resume=resume, isolate=isolate, progress=progress,
                         baselines=baselines, on_part=on_part)
    md, table, figures = write_scorecard(run, command)
    return EvaluateResult(run, md, table, figures)


def evaluate_map_template(controller: str | Path) -> str:
    """A map file for the candidate FMU `controller`, pre-filled where its names are ours (TOML text).

    Raises: InputError when `controller` is not a readable FMU."""
    from .studies.evaluate import map_template

    return map_template(controller)
