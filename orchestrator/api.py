"""The Python API, the counterpart of `fmpy.simulate_fmu` for whole systems (re-exported by `orchestrator`).

    from orchestrator import simulate
    r = simulate("ssp/SystemStructure.ssd", stop_time=5, parameters={"AttitudeController.switching": "sign"})
    r["Plant.x"], r.metrics().rmse_x_m, r.status

Every function here applies this project's defaults (orchestrator.project): the default system when no
path is given, the flight limits, the `Tc` sample-period convention, switching functions by name.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from . import project
from .adapters import ENGINES, run_engine
from .engine.interrupt import DeferredInterrupt
from .engine.progress import Progress
from .engine.recorder import read_results
from .engine.result import SimulationResult
from .engine.simulation import Simulation as EngineSimulation
from .engine.state import SavedState
from .engine.system import System
from .engine.system import load_system as _load_system
from .engine.validate import problems_of
from .errors import InputError
from .outputs import compare_figures
from .outputs.compare_report import write_report as write_compare_report
from .outputs.compare_report import write_summary
from .outputs.sweep_report import write_report as write_sweep_report
from .studies.compare import FUNCTIONS, Case, Outcome, Plan, run_compare
from .studies.metrics import result_metrics
from .studies.sweep import SweepResult
from .studies.sweep import run_sweep as _run_sweep

if TYPE_CHECKING:  # the analysis needs the `analysis` extra (scipy, python-control): imported when used
    from .studies.analysis import Analysis, Flight

Limits = dict[str, tuple[float, float]]


def system_path(path: str | Path | None) -> Path:
    """The file of a system given by its path, by the name of one shipped with quadcosim ('PidAttitude',
    'Wind'), or None for the default system (ssp/SystemStructure.ssd of the project's home; see
    orchestrator.project). Raises: InputError for a name that is neither a file nor a shipped system."""
    return project.system_path(path) if path is not None else project.default_system()


def load_system(path: str | Path | None = None) -> System:
    """Read a system and load its FMUs: `path` an .ssd/.ssp, a shipped system's name, or None for the
    default system (ssp/SystemStructure.ssd).

    Returns: a System, a context manager that owns its one work folder (removed when it is closed).
    Raises: SspError listing every problem of the file and its FMUs (a missing FMU names the command that
    builds it); InputError for an unknown name.
    """
    return _load_system(system_path(path))


def named_parameters(parameters: dict[str, object] | None) -> dict[str, object]:
    """'Component.variable' -> value with the values our blocks let users give by name turned into codes
    (e.g. 'AttitudeController.switching': 'sign' -> 0). Raises: InputError for an unknown name."""
    out: dict[str, object] = {}
    for name, value in (parameters or {}).items():
        try:
            out[name] = project.named_value(name.rpartition(".")[2], value)
        except ValueError as error:
            raise InputError(f"{name}: {error}") from None
    return out


class Simulation(EngineSimulation):
    """A system's FMU instances, kept between runs: `run(parameters)` resets them (fmi2Reset) and runs again.

    Parameters: `system` a loaded System; the keywords are simulate()'s. For sweeps and optimisation:

        with load_system() as system, Simulation(system, stop_time=5) as sim:
            for w in (0.01, 0.1):
                print(sim.run({"AttitudeController.width": w}).metrics().rmse_phi_rad)
    """

    def __init__(self, system: System, *, stop_time: float | None = None, step: float | None = None,
                 start_time: float | None = None, parameters: dict[str, object] | None = None,
                 record: list[str] | None = None, algorithm: str = "ordered", limits: Limits | None = None,
                 output_interval: float | None = None) -> None:
        super().__init__(system, project.run_settings(
            start_time=start_time, stop_time=stop_time, step=step, algorithm=algorithm,
            overrides=named_parameters(parameters), record=record, limits=limits, output_interval=output_interval),
            metrics=result_metrics)

    def run(self, parameters: dict[str, object] | None = None, **options: Any) -> SimulationResult:
        return super().run(named_parameters(parameters) if parameters else parameters, **options)


def simulate(system_or_path: System | str | Path | None = None, *, stop_time: float | None = None,
             step: float | None = None, start_time: float | None = None, parameters: dict[str, object] | None = None,
             record: list[str] | None = None, algorithm: str = "ordered", limits: Limits | None = None,
             output: str | Path | None = None, output_interval: float | None = None, engine: str = "quadcosim",
             progress: bool | Callable[[float], None] = False, check: bool = True, keep: bool = True,
             start_from: str | Path | SavedState | None = None, save_state: str | Path | None = None
             ) -> SimulationResult:
    """Run a system once and return its result, as `fmpy.simulate_fmu` does for one FMU.

    Parameters:
        system_or_path: a loaded System, an .ssd/.ssp path, a shipped system's name ('Wind'), or None for
            the default system (Fig. 3).
        stop_time, step, start_time: seconds (None: the file's DefaultExperiment, else 10 s and 1 ms).
        parameters: 'Component.variable' -> value (start values and parameters, after the .ssv values;
            switching functions may be given by name).
        record: patterns of the outputs to keep ('Plant.*'); None: every output.
        algorithm: 'ordered' (outputs propagated in feedthrough order, no added delay) or 'jacobi'.
        limits: 'pattern' -> (min, max) that stop a diverging run; None: the project's flight limits
            (|phi|, |theta| < 90 deg, |x|, |y|, |z| < 1 km); {}: none.
        output: a results.csv to write as the run goes.
        output_interval: record only the communication points that are whole multiples of this interval [s]
            from the start (it must be a whole number of steps); None: every one.
        engine: 'quadcosim' (our master), 'libcosim' or 'fmpy-ssp' (Jacobi-type engines).
        progress: True for a progress report on stderr, or a callable taking the simulated time.
        check: raise the run's SimulationError (it carries the result as `error.result`); False: return
            the result with status 'diverged' or 'failed' and its `error`.
        start_from: a saved state (or its file, from `save_state`): the run goes on from its time, every FMU
            restored (parameters included), to `stop_time`.
        save_state: write every FMU's state at the stop time to this file (our master only).
        keep: keep the rows in the result (`values`); False for long runs written to `output` (memory stays
            flat; read the file back, e.g. with orchestrator.engine.recorder.read_results).
    Returns: a SimulationResult: `values` (structured array: 'time', then 'Component.variable', as
        fmpy.util.plot_result and write_csv take), status, error, settings, wall time, metrics().
    Raises: InputError/SspError for bad input (before anything runs); SimulationError (with check) when an
        FMU fails or the flight diverges, after every row before the fault was handed over.
    """
    if engine not in ENGINES:
        raise InputError(f"unknown engine {engine!r}: use one of {', '.join(ENGINES)}")
    if engine != "quadcosim" and (start_from is not None or save_state is not None):
        raise InputError(f"saved states are our master's: --engine {engine} runs without them")
    run = dict(stop_time=stop_time, step=step, start_time=start_time, parameters=parameters, record=record,
               algorithm=algorithm, limits=limits, output=output, output_interval=output_interval, engine=engine,
               progress=progress, check=check, keep=keep, start_from=start_from, save_state=save_state)
    if isinstance(system_or_path, System):
        return _simulate(system_or_path, **run)
    with load_system(system_or_path) as system:
        return _simulate(system, **run)


def prepared(system: System, *, stop_time: float | None = None, step: float | None = None,
             start_time: float | None = None, parameters: dict[str, object] | None = None,
             record: list[str] | None = None, algorithm: str = "ordered", limits: Limits | None = None,
             output_interval: float | None = None, start_from: str | Path | SavedState | None = None) -> Simulation:
    """The Simulation a run of simulate() would make, every input checked (nothing instantiated or written)."""
    sim = Simulation(system, stop_time=stop_time, step=step, start_time=start_time, parameters=parameters,
                     record=record, algorithm=algorithm, limits=limits, output_interval=output_interval)
    if start_from is not None:
        fixed = [f"{comp}.{var.name}" for comp, items in sim.overrides.items() for var, _ in items
                 if var.causality == "parameter"]
        if fixed:
            raise InputError(f"--set {fixed[0]}: a saved state holds every FMU's parameters (fixed after "
                             "initialization); run without --start-from to change them")
        saved = start_from if isinstance(start_from, SavedState) else SavedState.read(Path(start_from))
        sim.restore(saved)
    return sim


def _simulate(system: System, *, stop_time, step, start_time, parameters, record, algorithm, limits, output,
              output_interval, engine, progress, check, keep, start_from, save_state) -> SimulationResult:
    sim = prepared(system, stop_time=stop_time, step=step, start_time=start_time, parameters=parameters,
                   record=record, algorithm=algorithm, limits=limits, output_interval=output_interval,
                   start_from=start_from)  # every input checked
    label = f"run {system.origin.name}" if engine == "quadcosim" else f"{engine} {system.origin.name}"
    meter = Progress(sim.start_time, sim.stop_time, label) if progress is True else None
    report = meter if meter is not None else (progress if callable(progress) else None)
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
                                     check=check, keep=keep)
                    if save_state is not None and result.ok:
                        result.settings["saved_state"] = str(sim.checkpoint().write(Path(save_state)))
                    return result
            settings = dataclasses.replace(sim.settings, algorithm="jacobi")
            result = run_engine(engine, system.origin, settings, output=None if output is None else Path(output),
                                progress=on_progress, check=check, keep=keep)
            result.metrics_function = result_metrics
            return result
    finally:
        if meter is not None:
            meter.done()


def validate(path: str | Path | None = None) -> list[str]:
    """Every problem of a system file and its FMUs at once: XSD, structure, FMU validity (fmpy's), names,
    kinds, types, units, parameter values, algebraic loops.

    Parameters: `path` an .ssd, .ssp or folder, or a shipped system's name; None: the default system.
    Returns: one message per problem, each naming the file, line and element; [] when there are none.
    Never raises for a bad file: that is what the messages are for.
    """
    try:
        resolved = system_path(path)
    except InputError as error:
        return [error.describe()]
    return problems_of(resolved)


def run_sweep(spec: str | Path, out_dir: str | Path, *, executor: str = "dask", workers: int | None = None,
              resume: bool = False, scheduler: str | None = None, retry_failed: bool = False,
              stop_time: float | None = None, step: float | None = None, report: bool = True,
              progress: bool = False, command: str | None = None) -> SweepResult:
    """Run a sweep file's cases (orchestrator.studies.sweep) and write its report (report.md and figures).

    Parameters: `spec` a sweep file, or the name of one shipped with quadcosim ('quick' for
    ssp/sweeps/quick.toml); `executor` serial | processes | dask (`scheduler` an existing Dask cluster); `workers` the
    pool or local cluster size; `resume` keep the cases already in out_dir/results.csv; `report` write
    out_dir/report.md. Returns: a SweepResult whose `rows` have typed metrics.
    Raises: InputError for a bad sweep file or when no case can run.
    """
    result = _run_sweep(project.sweep_path(spec), Path(out_dir), executor=executor, scheduler=scheduler, workers=workers,
                        resume=resume, retry_failed=retry_failed, stop_time=stop_time, step=step, progress=progress,
                        command=command)
    if report:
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

    Parameters: `path` the system (a path or a shipped system's name; None: the default one); `out` the runs' folder; `report_dir` the
    report's (default: `out`); `on_start(plan, workers)` and `on_outcome(outcome, finished, total)` are called
    before the runs and as each one finishes; `options` as orchestrator.studies.compare.make_plan (preset, functions, width,
    stop_time, step, widths, steps, parameters, record, limits). Returns: a CompareResult.
    """
    path = system_path(path)
    if path.is_absolute() and path.is_relative_to(Path.cwd()):
        path = path.relative_to(Path.cwd())  # as the user would type it, in the report's command line
    if "parameters" in options:
        options["parameters"] = named_parameters(options["parameters"])
    plan, outcomes = run_compare(path, executor=executor, workers=workers, on_start=on_start, on_outcome=on_outcome,
                                 out=Path(out), **options)
    report_dir = Path(report_dir) if report_dir is not None else Path(out)
    report_dir.mkdir(parents=True, exist_ok=True)
    summary = write_summary(report_dir / "summary.csv", outcomes.values(), plan)
    figures: dict[str, Path] = {}
    if plots:
        series = {c.function: read_results(Path(outcomes[c].csv)) for c in plan.comparison if Path(outcomes[c].csv).exists()}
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
            functions: list[str] | tuple[str, ...] = FUNCTIONS, out: str | Path = "results/analyze",
            flights: bool = True, plots: bool = True, stop_time: float = 4.0, workers: int | None = None,
            on_flight: "Callable[[Flight], None] | None" = None, command: str | None = None,
            inject: bool = False) -> AnalyzeResult:
    """SPEC §18's linear analysis of a system's ISMC attitude loop, with the sign limit cycle measured.

    Parameters: `path` the system (a path or a shipped name; None: the default one); `parameters`
    'Component.variable' -> value applied to the loop and to the flights; `widths` [rad/s] and
    `motor_time_constants` [s] the grid (default: SPEC's, plus the system's own); `functions` the switching
    functions; `flights` fly sign at every tau_m the system can (a motor block is needed for tau_m > 0) and
    put the measured limit cycle next to the describing function's; `stop_time` of each flight; `out` the
    folder of margins.csv, report.md and the figures (bode.png, nyquist.png, margins.png, limit_cycle.png);
    `inject` measure the roll loop gain at crossover by sinusoid injection into injection.csv.
    Returns: an AnalyzeResult (`rows` are margins.csv's, numbers as numbers).
    Raises: InputError for bad options or parameters, or a system without the ISMC.
    """
    from .outputs.analysis_report import analysis_figures, write_analysis_report, write_injection, write_margins
    from .studies.analysis import analyze as _analyze

    resolved = system_path(path)
    out = Path(out)
    analysis = _analyze(resolved, parameters=named_parameters(parameters), widths=widths,
                        motor_time_constants=motor_time_constants, functions=functions, flights=flights,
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
          on_part: Callable[[Any, SweepResult], None] | None = None) -> StudyResult:
    """The paper's claims examined (issue 16, SPEC §18-§20): every part of the study run through the sweep machinery,
    the linear analysis of the loop with the motor block, and the report with its figures and tables.

    Parameters: `out` the study's folder (docs/study for the committed one); `quick` the CI version (3 seeds,
    short flights, fewer levels); `scheduler` a Dask cluster's address (else `executor`: processes on `workers`,
    default the cores; serial for one worker); `resume` keep the cases already in each part's results.csv;
    `report_only` write the report from the results already in `out` (nothing runs); `progress` a bar per
    part; `command` the command line the report shows; `on_part(part, sweep_result)` after each part.
    Returns: a StudyResult (`findings` holds every number the report states; study.json gets the summary's data,
    which `study_summary` words).
    Raises: InputError for bad options, or (`report_only`) missing results.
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
                        progress=progress, command=command, on_part=on_part)
    grid = {"widths": [5e-4, 1e-3, 1e-2], "motor_time_constants": [0.0, 0.02]} if run.plan.quick else {}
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
