"""`quadcosim evaluate`: anyone's attitude-controller FMU flown through the study's scenarios beside ours.

The candidate takes the AttitudeController's place in the realistic loop in the wind (ssp/RealisticWind.ssd, the
wind calm where a scenario has no gusts): a copy of that system whose AttitudeController runs the candidate's FMU,
its connectors named as the candidate names them (a map file says how, where the names differ from our
interface of docs/blocks.md). The scenario suite is one sweep per controller (orchestrator.studies.spec: resumable,
a process pool or Dask), the same levels and seeds for the candidate and the five built-in controllers (the ISMC
with sat, the super-twisting, the matched PID, the LQG and INDI) on their own wind systems, so that every
comparison is paired by seed and judged by the study's decision rule (orchestrator.studies.statistics). A run that
diverges or trips a limit is a row of its sweep with its status, scenario, seed and time; the others carry on.

The scorecard (orchestrator.outputs.evaluate_report) is written from the EvaluationRun this module returns.
"""

from __future__ import annotations

import logging
import math
import re
import time
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from lxml import etree

from .. import project
from ..engine.system import load_system
from ..errors import InputError, QuadcosimError, did_you_mean
from ..ssp.model import NS
from ..ssp.safety import parse_xml
from .margins import CosimMargins, cosim_margins
from .metrics import check_metrics
from .statistics import Comparison, compare_paired, holm
from .study import (CALM, CG, CG_OFFSET_M, CLIMB, LARGE_ROLL_RAD, NO_NOISE, SAMPLE_PERIODS, STRONG_TORQUE_GUST_NM,
                    Part, ismc_level, mismatch_conditions, sample_period_level, seeds_axis)
from .sweep import SweepResult, run_sweep

log = logging.getLogger(__name__)

#: the component the candidate replaces, and the system it is flown in
COMPONENT = "AttitudeController"
BASE_SYSTEM = "RealisticWind"
#: our attitude-controller interface (docs/blocks.md): the inputs the realistic loop gives, the outputs it reads
#: (u2..u4 needed; the sliding variables only recorded, where a controller has them)
INTERFACE_INPUTS = ("phi_d", "theta_d", "psi_d", "psi_d_dot", "psi_d_ddot", "phi", "theta", "psi", "phi_dot",
                    "theta_dot", "psi_dot", "Omega_d")
NEEDED_OUTPUTS = ("u2", "u3", "u4")
OPTIONAL_OUTPUTS = ("s_phi", "s_theta", "s_psi")
#: the interface's parameter that is a block's sample period [s]
SAMPLE_PERIOD = project.SAMPLE_PERIOD_PARAMETER

#: the built-in controllers flown beside the candidate: label -> (their wind system, the levels that make them)
BASELINES: dict[str, tuple[str, dict[str, object]]] = {
    "ISMC (sat)": ("RealisticWind", ismc_level("sat")),
    "STA": ("RealisticWindSta", {}),
    "PID (matched)": ("RealisticWindPidMatched", {}),
    "LQG": ("RealisticWindLqg", {}),
    "INDI": ("RealisticWindIndi", {}),
}
#: what a built-in controller needs besides at a sample period T [s]: the INDI's rotor-speed delay and its
#: synchronisation delay (1 ms) must be whole periods, so they become one period where it is longer
PERIOD_EXTRAS: dict[str, Callable[[float], dict[str, object]]] = {
    "INDI": lambda period: {"AttitudeController.sync": max(period, 1e-3), "Sensors.delay_rotor": max(period, 1e-3)}}
#: the built-in controllers by the short name a user gives as CONTROLLER (`quadcosim evaluate lqg`)
BUILTIN_NAMES: dict[str, str] = {"ismc-sat": "ISMC (sat)", "sta": "STA", "pid-matched": "PID (matched)",
                                 "lqg": "LQG", "indi": "INDI"}
#: what the scorecard shows, in its order (lower is better for each): tracking, then the actuators' ripple
SCORE_METRICS = ("rmse_position_m", "rmse_attitude_clean_rad", "max_attitude_error_rad",
                 "rotor_ripple_amplitude_rad_s", "u2_rms_above_10hz", "saturation_share")
#: the metrics the paired differences (and the decision rule) are computed for
DECIDED_METRICS = ("rmse_position_m", "rmse_attitude_clean_rad", "rotor_ripple_amplitude_rad_s")
TORQUE_GUSTS = {**CALM, "Wind.tau_x_gust": STRONG_TORQUE_GUST_NM, "Wind.tau_y_gust": STRONG_TORQUE_GUST_NM}
#: the black-box margins (model §18): the loop with the motor block and the LoopInjection block, exact
#: measurements, flown about hover; the same injected roll torque for every controller, small enough to keep
#: the ISMC's |s| within a tenth of its layer at the crossover
MARGIN_SYSTEM = "RealisticInjection"
MARGIN_AMPLITUDE_NM = 2e-4
DEFAULT_SEEDS = 10
STOP_TIME_S, QUICK_STOP_TIME_S = 10.0, 2.0
QUICK_SEEDS = 2


# ---- the map of the candidate's names --------------------------------------------------------------------------
@dataclass(frozen=True)
class ControllerMap:
    """How a candidate names our interface: our name -> its name, for its inputs and outputs, the name of its
    sample-period parameter (None: it has none the master should check), and start values of its parameters."""

    inputs: dict[str, str] = field(default_factory=dict)
    outputs: dict[str, str] = field(default_factory=dict)
    sample_period: str | None = None
    parameters: dict[str, object] = field(default_factory=dict)
    origin: Path | None = None  # the map file, for messages


def read_map(path: str | Path) -> ControllerMap:
    """Read a map file (TOML: `sample_period = "Ts"`, tables [inputs], [outputs] and [parameters]; see
    `map_template`).

    Raises: InputError naming the file and the entry for anything else."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("no such map file", file=path) from None
    except tomllib.TOMLDecodeError as error:
        raise InputError(f"not valid TOML: {error}", file=path) from None
    unknown = sorted(set(doc) - {"sample_period", "inputs", "outputs", "parameters"})
    if unknown:
        raise InputError(f"unknown entry {unknown[0]!r} (a map has sample_period, [inputs], [outputs], "
                         "[parameters])", file=path)
    tables: dict[str, dict[str, Any]] = {}
    for key, ours in (("inputs", INTERFACE_INPUTS), ("outputs", NEEDED_OUTPUTS + OPTIONAL_OUTPUTS)):
        table = doc.get(key, {})
        if not isinstance(table, dict):
            raise InputError(f"[{key}] must be a table of our name = the FMU's name", file=path)
        for name, theirs in table.items():
            if name not in ours:
                raise InputError(f"[{key}] {name}: not an {key[:-1]} of our attitude-controller interface"
                                 f"{did_you_mean(name, ours)} (it has {', '.join(ours)})", file=path)
            if not isinstance(theirs, str):
                raise InputError(f"[{key}] {name}: the FMU's name must be a string, got {theirs!r}", file=path)
        tables[key] = {k: v for k, v in table.items() if v != ""}  # "": the FMU has no such variable
    period = doc.get("sample_period")
    if period is not None and not isinstance(period, str):
        raise InputError(f"sample_period must be the name of the FMU's parameter, got {period!r}", file=path)
    parameters = doc.get("parameters", {})
    if not isinstance(parameters, dict):
        raise InputError("[parameters] must be a table of the FMU's parameter = value", file=path)
    return ControllerMap(tables["inputs"], tables["outputs"], period or None, dict(parameters), path)


@dataclass(frozen=True)
class _Variable:
    name: str
    causality: str
    type: str
    unit: str | None


def fmu_variables(fmu: Path) -> dict[str, _Variable]:
    """The variables of an FMU's modelDescription.xml by name (FMI 2.0 or 3.0; the archive is not extracted).

    Raises: InputError when the file is not an FMU."""
    import fmpy

    try:
        md = fmpy.read_model_description(str(fmu), validate=False)
    except FileNotFoundError:
        raise InputError("no such FMU", file=fmu) from None
    except Exception as error:  # fmpy raises plain Exceptions (a bad zip, bad XML)
        raise InputError(f"not a readable FMU: {error}", file=fmu) from None
    out = {}
    for v in md.modelVariables:
        kind = {"Float64": "Real", "Float32": "Real"}.get(v.type, v.type)
        out[v.name] = _Variable(v.name, v.causality, kind, getattr(v, "unit", None) or
                                (v.declaredType.unit if getattr(v, "declaredType", None) is not None else None))
    return out


def map_template(fmu: str | Path) -> str:
    """A map file for the candidate `fmu`, pre-filled where its names are ours, the rest "" with the FMU's
    inputs, outputs and parameters listed to choose from.

    Raises: InputError when `fmu` is not a readable FMU."""
    fmu = Path(fmu)
    variables = fmu_variables(fmu)
    by = {c: [v.name for v in variables.values() if v.causality == c] for c in ("input", "output", "parameter")}
    period = SAMPLE_PERIOD if SAMPLE_PERIOD in by["parameter"] else ""
    lines = [f"# quadcosim evaluate: how {fmu.name} names our attitude-controller interface (docs/blocks.md).",
             "# Each entry is our name = the FMU's name; \"\" where the FMU has no such variable.",
             f"# the FMU's inputs: {', '.join(by['input']) or 'none'}",
             f"# the FMU's outputs: {', '.join(by['output']) or 'none'}",
             f"# the FMU's parameters: {', '.join(by['parameter']) or 'none'}",
             "",
             "# the FMU's Real parameter [s] that holds its sample period (\"\": it has none)",
             f"sample_period = \"{period}\"",
             "", "[inputs]"]
    lines += [f"{n} = \"{n if n in by['input'] else ''}\"" for n in INTERFACE_INPUTS]
    lines += ["", "[outputs]"]
    lines += [f"{n} = \"{n if n in by['output'] else ''}\"" for n in NEEDED_OUTPUTS + OPTIONAL_OUTPUTS]
    lines += ["", "# start values of the FMU's parameters for every run, e.g. kp_roll = 120.0", "[parameters]", ""]
    return "\n".join(lines)


@dataclass(frozen=True)
class Wiring:
    """The candidate's names resolved against its FMU: our name -> its name for what is connected."""

    inputs: dict[str, str]
    outputs: dict[str, str]
    sample_period: str | None


def resolve_wiring(fmu: Path, mapping: ControllerMap | None) -> Wiring:
    """Our interface's names matched to the candidate's variables: the map's names, else the same name.

    Raises: InputError naming the map file or the FMU when an input the FMU has is left unconnected, a needed
    output (u2, u3, u4) is missing, a mapped name is not a variable of the right causality, or the sample period
    is not a Real parameter."""
    mapping = mapping or ControllerMap()
    variables = fmu_variables(fmu)
    where = mapping.origin or fmu

    def resolve(ours: Sequence[str], given: Mapping[str, str], causality: str, key: str) -> dict[str, str]:
        out = {}
        for name in ours:
            theirs = given.get(name, name if name not in given else "")
            var = variables.get(theirs)
            if name in given and (var is None or var.causality != causality):
                what = "no such variable" if var is None else f"its causality is {var.causality}"
                raise InputError(f"[{key}] {name} = {theirs!r}: {fmu.name} has no {causality} of that name ({what})"
                                 f"{did_you_mean(theirs, [v for v, x in variables.items() if x.causality == causality])}",
                                 file=where)
            if var is not None and var.causality == causality:
                out[name] = theirs
        return out

    inputs = resolve(INTERFACE_INPUTS, mapping.inputs, "input", "inputs")
    outputs = resolve(NEEDED_OUTPUTS + OPTIONAL_OUTPUTS, mapping.outputs, "output", "outputs")
    missing = [n for n in NEEDED_OUTPUTS if n not in outputs]
    if missing:
        raise InputError(f"{fmu.name} has no output for {', '.join(missing)} (the roll, pitch and yaw torques [N m] "
                         "the allocator reads): map them in [outputs] (quadcosim evaluate --print-map-template)",
                         file=where)
    loose = [v.name for v in variables.values() if v.causality == "input" and v.name not in inputs.values()]
    if loose:
        raise InputError(f"{fmu.name}'s input{'s' if len(loose) > 1 else ''} {', '.join(loose)} would stay "
                         "unconnected: map each to one of our signals in [inputs] "
                         f"({', '.join(INTERFACE_INPUTS)})", file=where)
    period = mapping.sample_period
    if period is None and SAMPLE_PERIOD in variables and variables[SAMPLE_PERIOD].causality == "parameter":
        period = SAMPLE_PERIOD
    if period is not None:
        var = variables.get(period)
        if var is None or var.causality != "parameter" or var.type != "Real":
            raise InputError(f"sample_period = {period!r}: {fmu.name} has no Real parameter of that name"
                             f"{did_you_mean(period, variables)}", file=where)
    return Wiring(inputs, outputs, period)


def candidate_system(fmu: Path, wiring: Wiring, target: Path, base: str = BASE_SYSTEM) -> Path:
    """Write `target` (.ssd): the system `base` with the candidate in the AttitudeController's place, its
    connectors and connections named as the candidate names them, every other source an absolute path.

    Returns: `target`. Raises: InputError when the base system has no AttitudeController."""
    source = project.system_path(base)
    tree = parse_xml(source)
    root = tree.getroot()
    ssd, ssc = f"{{{NS['ssd']}}}", f"{{{NS['ssc']}}}"
    found = False
    for comp in root.iter(f"{ssd}Component"):
        src = comp.get("source", "")
        if comp.get("name") == COMPONENT:
            found = True
            comp.set("source", str(Path(fmu).resolve()))
            for child in list(comp):
                if child.tag in (f"{ssd}ParameterBindings", f"{ssd}Connectors"):
                    comp.remove(child)
            connectors = etree.Element(f"{ssd}Connectors")
            for kind, names in (("input", wiring.inputs), ("output", wiring.outputs)):
                for theirs in names.values():
                    c = etree.SubElement(connectors, f"{ssd}Connector", name=theirs, kind=kind)
                    etree.SubElement(c, f"{ssc}Real")
            comp.insert(0, connectors)
        elif src and not Path(src).is_absolute() and ":" not in src:
            comp.set("source", str((source.parent / src).resolve()))
        for binding in comp.iter(f"{ssd}ParameterBinding"):
            ref = binding.get("source", "")
            if ref and not Path(ref).is_absolute() and ":" not in ref:
                binding.set("source", str((source.parent / ref).resolve()))
    if not found:
        raise InputError(f"has no component {COMPONENT!r} to replace", file=source)
    for conn in list(root.iter(f"{ssd}Connection")):
        for side, names in (("end", wiring.inputs), ("start", wiring.outputs)):
            if conn.get(f"{side}Element") == COMPONENT:
                ours = conn.get(f"{side}Connector")
                if ours in names:
                    conn.set(f"{side}Connector", names[ours])
                else:  # a signal the candidate does not take (Omega_d), or an output it does not have
                    parent = conn.getparent()
                    assert parent is not None  # a Connection lives in its system's Connections
                    parent.remove(conn)
    target.parent.mkdir(parents=True, exist_ok=True)
    tree.write(str(target), xml_declaration=True, encoding="UTF-8", pretty_print=True)
    return target


def builtin_label(controller: str | Path) -> str | None:
    """The label of the built-in controller that `controller` names (a short name of BUILTIN_NAMES or a label,
    not a file), or None for anything else (an FMU's path)."""
    text = str(controller)
    if text in BUILTIN_NAMES:
        return BUILTIN_NAMES[text]
    return text if text in BASELINES else None


def builtin_controller(label: str) -> tuple[Path, dict[str, object]]:
    """A built-in controller's FMU and the parameter values its wind system gives it (its parameter sets, then
    the levels that make it): what puts the same controller into another system, e.g. the injection loop.

    Raises: SspError when its wind system cannot be read; InputError when it has no AttitudeController."""
    from ..ssp.reader import read_system

    system_name, levels = BASELINES[label]
    source = project.system_path(system_name)
    comp = read_system(source).components.get(COMPONENT)
    if comp is None:
        raise InputError(f"has no component {COMPONENT!r}", file=source)
    values: dict[str, object] = {p.name: p.value for p in comp.parameters}
    prefix = f"{COMPONENT}."
    values.update({k[len(prefix):]: v for k, v in levels.items() if k.startswith(prefix)})
    return comp.fmu_path, values


# ---- the scenarios ------------------------------------------------------------------------------------------
def scenarios(quick: bool, period_parameter: str | None = SAMPLE_PERIOD) -> dict[str, dict[str, object]]:
    """The scenario suite by label, as the values that make each on a wind system (the wind calm but for the torque
    gusts): nominal (exact sensors), sensor noise, torque gusts, the CG offset, the inertias and the mass off one
    factor at a time, a large initial roll, a climb that saturates the allocator, and the sample periods of every
    block (`period_parameter` the controller's own; None: it keeps its own). Every one but nominal has the
    realistic sensors' noise. `quick`: fewer of them (CI)."""
    mismatch = {k: v for k, v in mismatch_conditions(quick).items() if k.startswith(("inertia", "mass"))}
    out: dict[str, dict[str, object]] = {
        "nominal": {**CALM, **NO_NOISE}, "sensor noise": dict(CALM), "torque gusts": dict(TORQUE_GUSTS),
        CG: {**CALM, "Plant.cg_y": CG_OFFSET_M}}
    out.update({k: {**CALM, **v} for k, v in mismatch.items()})
    out[f"roll {LARGE_ROLL_RAD:g} rad"] = {**CALM, "Plant.phi0": LARGE_ROLL_RAD}
    out["aggressive climb"] = {**CALM, **CLIMB}
    for period in (2e-3, 1e-2) if quick else SAMPLE_PERIODS:
        level = sample_period_level(period)
        level.pop(f"{COMPONENT}.{SAMPLE_PERIOD}")
        if period_parameter is not None:
            level[f"{COMPONENT}.{period_parameter}"] = period
        out[period_label(period)] = {**CALM, **level}
    return out


def period_label(period: float) -> str:
    return f"period {1e3 * period:g} ms"


@dataclass(frozen=True)
class Entry:
    """One controller of the evaluation: its label, its system file and the values that make it."""

    label: str
    system: Path
    values: dict[str, object]
    wiring: Wiring | None = None  # the candidate's names (None: a built-in controller, our names)


def _slug(label: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in label.lower()).strip("_")


def entry_part(entry: Entry, quick: bool, seeds: int, stop_time: float) -> Part:
    """The sweep of one controller: the scenario suite over `seeds` paired seeds."""
    period = entry.wiring.sample_period if entry.wiring is not None else SAMPLE_PERIOD
    levels = {label: {**entry.values, **values} for label, values in scenarios(quick, period).items()}  # a scenario sets what it varies
    if entry.label in PERIOD_EXTRAS:
        for T in SAMPLE_PERIODS:
            if period_label(T) in levels:
                levels[period_label(T)].update(PERIOD_EXTRAS[entry.label](T))
    output_map = {}
    if entry.wiring is not None:
        output_map = {f"{COMPONENT}.{theirs}": ours for ours, theirs in entry.wiring.outputs.items() if theirs != ours}
    sample_periods = {COMPONENT: period} if entry.wiring is not None and period not in (None, SAMPLE_PERIOD) else {}
    return Part(_slug(entry.label), f"quadcosim evaluate: {entry.label}", str(entry.system), stop_time,
                (("scenario", levels), seeds_axis(seeds, wind=True)), metrics=SCORE_METRICS,
                description=f"The scenario suite of quadcosim evaluate, flown by {entry.label}.",
                output_map=output_map, sample_periods=sample_periods, verb="evaluate")


# ---- running it -------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Failure:
    """A run that did not finish: its controller, scenario, seed, status and time."""

    controller: str
    scenario: str
    seed: str
    status: str
    time_s: float | None
    message: str


def failure_time(message: str) -> float | None:
    """The time a failed run stopped at, from its message ('... at t = 1.234 s ...'), or None."""
    found = re.search(r"t = (-?[0-9.]+(?:e[-+]?[0-9]+)?) s", message)
    return float(found.group(1)) if found else None


@dataclass
class EvaluationRun:
    """What `run_evaluation` flew: every controller's sweep, the paired comparisons, the failures, the cost."""

    candidate: str
    out: Path
    quick: bool
    seeds: int
    stop_time: float
    entries: list[Entry]
    results: dict[str, SweepResult]
    comparisons: list[Comparison]
    failures: list[Failure]
    wall_s: float
    scenarios: list[str]
    sample_period: str | None
    #: the roll loop's margins through the co-simulation, by controller (the candidate's and the ISMC's), or why
    #: they could not be found
    margins: dict[str, CosimMargins | str] = field(default_factory=dict)
    #: the candidate is one of the built-in controllers, scored from its own runs against the other four
    builtin: bool = False

    def rows(self, controller: str) -> list[dict[str, Any]]:
        """One controller's rows in the order of its cases (scenario by scenario, seed by seed)."""
        return sorted(self.results[controller].rows, key=lambda r: int(r["case"]))


def compare_entries(candidate: str, results: Mapping[str, SweepResult], scenario_labels: Sequence[str],
                    metrics: Sequence[str] = DECIDED_METRICS) -> list[Comparison]:
    """The candidate against each other controller, per scenario and metric, paired by seed over the seeds where both
    runs finished, judged by the study's rule with Holm's correction across the whole scorecard."""
    def by_seed(label: str, scenario: str, metric: str) -> dict[str, float]:
        return {str(r["seed"]): float(r[metric]) for r in results[label].rows
                if r["scenario"] == scenario and r["status"] == "ok" and math.isfinite(float(r[metric]))}

    out = []
    for scenario in scenario_labels:
        for metric in metrics:
            mine = by_seed(candidate, scenario, metric)
            for other in results:
                if other == candidate:
                    continue
                theirs = by_seed(other, scenario, metric)
                seeds = sorted(set(mine) & set(theirs), key=lambda s: int(s) if s.isdigit() else s)
                if not seeds:
                    continue
                c = compare_paired([mine[s] for s in seeds], [theirs[s] for s in seeds], candidate, other)
                out.append(_Scored(**vars(c), scenario=scenario, metric=metric))
    return holm(out)


@dataclass
class _Scored(Comparison):
    """A Comparison with the scenario and metric it is about."""

    scenario: str = ""
    metric: str = ""


def run_evaluation(controller: str | Path, out: str | Path, *, mapping: ControllerMap | None = None,
                   seeds: int = DEFAULT_SEEDS, quick: bool = False, executor: str | None = None,
                   scheduler: str | None = None, workers: int | None = None, resume: bool = False,
                   isolate: bool | list[str] | tuple[str, ...] | None = None, progress: bool = False,
                   baselines: str | Path | None = None,
                   on_part: Callable[[str, SweepResult], None] | None = None) -> EvaluationRun:
    """Fly the candidate FMU `controller` and the five built-in controllers through the scenario suite.

    Parameters: `controller` the candidate's .fmu, or a built-in controller's name (BUILTIN_NAMES: `lqg`, ...),
    which is then scored against the other four from its own runs; `out` the evaluation's folder (a subfolder per
    controller with its sweep.toml and results.csv, system/ with the candidate's system); `mapping` its names;
    `seeds` paired seeds per scenario (quick: 2); `executor`, `scheduler`, `workers` as for a sweep; `resume` keep
    finished cases; `isolate` the FMUs in a process of their own (None: the components quadcosim did not build,
    project.third_party_components); `baselines` a folder that holds (or receives) the built-in controllers'
    sweeps instead of `out`, their finished cases always kept, so that several candidates share one set of
    built-in runs; `on_part(label, result)` after each controller.
    Returns: the EvaluationRun. Raises: InputError for a bad FMU, map or option (before anything runs)."""
    builtin = builtin_label(controller)
    fmu = Path(controller)
    if builtin is None and fmu.suffix.lower() != ".fmu":
        raise InputError("the controller must be an FMU (.fmu) or a built-in controller's name "
                         f"({', '.join(BUILTIN_NAMES)}){did_you_mean(str(controller), BUILTIN_NAMES)}", file=fmu)
    if builtin is not None and mapping is not None:
        raise InputError(f"--map: {controller} is a built-in controller with our names; a map is for an FMU")
    if seeds < 2:
        raise InputError(f"--seeds: {seeds} seeds give no confidence interval: use 2 or more")
    if workers is not None and workers < 1:
        raise InputError(f"--workers: {workers} is not a positive number")
    if executor is None:
        executor = "dask" if scheduler else ("serial" if workers == 1 else "processes")
    out = Path(out)
    stop_time = QUICK_STOP_TIME_S if quick else STOP_TIME_S
    wiring = resolve_wiring(fmu, mapping) if builtin is None else None  # refused before anything is written
    out.mkdir(parents=True, exist_ok=True)
    builtins = [Entry(name, project.system_path(sys_name), values) for name, (sys_name, values) in BASELINES.items()]
    parameters: dict[str, object] = {}
    own_isolation: bool | list[str] | tuple[str, ...] = False
    if wiring is not None:
        system = candidate_system(fmu, wiring, out / "system" / "Candidate.ssd")
        label = fmu.stem
        with load_system(system) as loaded:  # the candidate's system checked, names and units, before anything runs
            outputs = loaded.output_names()
            check_metrics(SCORE_METRICS, outputs + [f"{COMPONENT}.{o}" for o in wiring.outputs], str(fmu.name),
                          file=fmu)
            own_isolation = list(project.third_party_components(loaded)) if isolate is None else isolate
        parameters = {f"{COMPONENT}.{k}": v for k, v in (mapping.parameters if mapping else {}).items()}
        if label in BASELINES:
            raise InputError(f"the candidate's name {label!r} is a built-in controller's: rename the FMU", file=fmu)
        entries = [Entry(label, system, parameters, wiring)] + builtins
        period_name: str | None = wiring.sample_period
    else:
        assert builtin is not None  # no wiring: the candidate is a built-in controller
        label, entries, period_name = builtin, builtins, SAMPLE_PERIOD
    shared = Path(baselines) if baselines is not None else out
    n = QUICK_SEEDS if quick else seeds
    t0 = time.perf_counter()
    results: dict[str, SweepResult] = {}
    for entry in entries:
        part = entry_part(entry, quick, n, stop_time)
        folder = (out if entry.wiring is not None else shared) / part.name
        folder.mkdir(parents=True, exist_ok=True)
        spec = folder / "sweep.toml"
        iso = own_isolation if entry.wiring is not None else (isolate if isolate is not None else False)
        iso_value = list(iso) if isinstance(iso, tuple) else (iso or None)  # a sweep file holds a list
        spec.write_text(part.toml(entry.system, folder, iso_value), encoding="utf-8")
        log.info("evaluate: %s (%d cases)", entry.label, part.cases)
        keep = resume or (baselines is not None and entry.wiring is None)
        results[entry.label] = run_sweep(spec, folder, executor=executor, scheduler=scheduler, workers=workers,
                                         resume=keep, progress=progress)
        if on_part is not None:
            on_part(entry.label, results[entry.label])
    margins: dict[str, CosimMargins | str] = {}
    if wiring is not None:
        margins[label] = black_box_margins(
            candidate_system(fmu, wiring, out / "system" / "CandidateInjection.ssd", base=MARGIN_SYSTEM), parameters,
            tuple(own_isolation) if isinstance(own_isolation, list) else bool(own_isolation))
    elif label != "ISMC (sat)":
        margins[label] = builtin_margins(label, out / "system" / "CandidateInjection.ssd")
    margins["ISMC (sat)"] = black_box_margins(project.system_path(MARGIN_SYSTEM), {}, False)
    labels = list(scenarios(quick, period_name))
    failures = [Failure(name, str(r["scenario"]), str(r["seed"]), str(r["status"]), failure_time(str(r["message"])),
                        str(r["message"]))
                for name, res in results.items() for r in res.rows if r["status"] != "ok"]
    comparisons = compare_entries(label, results, labels)
    return EvaluationRun(label, out, quick, n, stop_time, entries, results, comparisons, failures,
                         time.perf_counter() - t0, labels, period_name, margins, builtin=builtin is not None)


def builtin_margins(label: str, target: Path) -> CosimMargins | str:
    """A built-in controller's black-box margins: its FMU and parameter values (builtin_controller) in the
    AttitudeController's place of the injection loop (`target`, written), or why they are not measured there (a
    controller that reads a signal the injection loop does not give it, e.g. INDI's measured rotor speeds)."""
    fmu, values = builtin_controller(label)
    loose = [v.name for v in fmu_variables(fmu).values() if v.causality == "input" and v.name not in INTERFACE_INPUTS]
    if loose:
        return (f"not measured: {label} reads {', '.join(loose)}, which the injection loop ({MARGIN_SYSTEM}.ssd) does "
                "not give its attitude controller")
    wiring = resolve_wiring(fmu, ControllerMap(parameters=values))
    system = candidate_system(fmu, wiring, target, base=MARGIN_SYSTEM)
    return black_box_margins(system, {f"{COMPONENT}.{k}": v for k, v in values.items()}, False)


def black_box_margins(system: Path, parameters: Mapping[str, object],
                      isolate: bool | tuple[str, ...]) -> CosimMargins | str:
    """The roll loop's gain and phase margins of `system` (with its LoopInjection block) from co-simulated
    injections alone (orchestrator.studies.margins), or the reason they were not found (a run that failed, a
    search that did not converge: the scorecard says so and the evaluation goes on)."""
    try:
        return cosim_margins(system, lambda _w: MARGIN_AMPLITUDE_NM, parameters=parameters, isolate=isolate)
    except (QuadcosimError, RuntimeError) as error:
        log.warning("evaluate: no margins for %s: %s", system.name, error)
        return str(error.describe() if isinstance(error, QuadcosimError) else error)


__all__ = ["BUILTIN_NAMES", "builtin_label", "builtin_controller", "ControllerMap", "EvaluationRun", "Failure", "read_map", "map_template", "resolve_wiring",
           "candidate_system", "scenarios", "run_evaluation", "compare_entries"]
