"""Our .ssp and FMUs in tools that no one here wrote: libcosim, fmpy's SSP runner, and the whole loop as
one container FMU.

* ``run_engine("libcosim", ...)``: the Open Simulation Platform's co-simulation library (libcosimpy)
  loads the .ssd/.ssp with its own SSP parser (component-level .ssv bindings, the OSP step-size
  annotation) and steps it with its fixed-step algorithm. That algorithm is Jacobi-type: every FMU
  steps on the values of the previous communication point. Its initialization propagates the
  initial outputs (N passes in initialization mode), as ours does.
* ``run_engine("fmpy-ssp", ...)``: fmpy's `simulate_ssp`. It is also Jacobi-type, but (read from
  fmpy 0.3's source) it sets every connector to 0.0 before the first step, so in the first step the
  plant flies with u1 = 0 and the controllers see a zero state; it applies no .ssd parameter binding
  unless given a parameter set (we pass the .ssv values and --set overrides); it reads neither the
  DefaultExperiment nor the step annotation (we pass start, stop and step); it ignores
  LinearTransformations and unit conversions (we refuse such systems); it advances time by repeated
  addition while `time < stop_time` (we pass stop - step/2, so it takes exactly n steps); and it labels
  each row with the step's start time while the values are those at its end (we write them at the
  end time, so results.csv has no row at the start time).
* ``build_container``: fmu-manipulation-toolbox's FMU container around the system's FMUs, wired as the
  .ssd says, with the .ssv values as start values, every output and parameter (and every unconnected
  input) exposed as ``Component.variable``. The container steps its FMUs Jacobi-type ("parallel"
  mode, one thread) on the .ssd's step. Its inner FMUs are pythonfmu FMUs: the importing process
  must provide Python (see docs/interop.md).

Every engine writes results.csv as our master does (orchestrator.recorder.CsvRecorder: "time", then
the recorded "Component.variable" outputs in the same order), checks the same flight limits and
non-finite values, and keeps the rows computed before a failure.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import math
import re
import shutil
import sys
import tempfile
import time as _time
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

from .errors import InputError, SimulationError, SspError
from .recorder import CsvRecorder

ENGINES = ("quadcosim", "libcosim", "fmpy-ssp")
#: other engines are Jacobi-type: compare them with `quadcosim run --algorithm jacobi`
JACOBI_ENGINES = ("libcosim", "fmpy-ssp")
CONTAINER_NAME = "QuadrotorClosedLoop"

_LIBCOSIM_CHUNK = 500  # steps per libcosim call; rows are read and written after each chunk


@dataclass
class EngineResult:
    engine: str
    csv: Path
    columns: list[str]
    rows: int
    final_time: float
    step: float
    stop_time: float
    wall_seconds: float
    #: what this engine does differently from `quadcosim run` (shown by the CLI)
    notes: list[str] = field(default_factory=list)


@dataclass
class _Plan:
    """Everything a run needs, resolved and checked by our own reader against the FMUs."""

    path: Path
    start: float
    stop: float
    step: float
    steps: int
    step_from_file: bool  # the step is the .ssd's (libcosim reads it itself)
    columns: list[str]  # recorded outputs, in our master's order
    observed: list[str]  # columns + outputs only needed for the limit checks
    limits: list[tuple[int, float, float, str]]  # (index in observed, min, max, name)
    parameters: dict[str, list[tuple[str, str, object]]]  # component -> (name, type, value) from .ssv files
    overrides: dict[str, list[tuple[str, int, str, object]]]  # component -> (name, vr, type, value) from --set
    scaled: list[str]  # connections with a LinearTransformation or a unit conversion
    unit_scaled: list[str]  # ... of which the unit conversion part (SSP §5.3.3)
    component_names: list[str]


def _plan(path: Path, stop_time: float | None, step: float | None, overrides: dict[str, object] | None,
          record: list[str] | None, limits: dict[str, tuple[float, float]] | None) -> _Plan:
    from .master import CoSimulation, RunSettings
    from .system import load

    with load(path) as bound:
        sim = CoSimulation(bound, RunSettings(stop_time=stop_time, step=step, algorithm="jacobi",
                                              overrides=dict(overrides or {}), record=record, limits=limits))
        n = int(round((sim.stop_time - sim.start_time) / sim.step))
        if n < 1 or abs(n * sim.step - (sim.stop_time - sim.start_time)) > 1e-9 * sim.step:
            raise InputError(f"the run from {sim.start_time:g} s to {sim.stop_time:g} s is not a whole number of "
                             f"{sim.step:g} s steps: other engines step on a fixed grid (change --stop-time)")
        columns = list(sim.recorded)
        observed = columns + [name for name, _, _ in sim.limits if name not in columns]
        checks = [(observed.index(name), lo, hi, name) for name, lo, hi in sim.limits]
        parameters = {c: [(p.name, p.type, p.value) for p in comp.parameters]
                      for c, comp in bound.components.items()}
        resolved = {c: [(var.name, var.vr, var.type, value) for var, value in items]
                    for c, items in sim.overrides.items()}
        scaled, unit_scaled = [], []
        for c in bound.structure.connections:
            conv = bound.conversions[c]
            if not conv.identity:
                scaled.append(f"{c.start} -> {c.end}")
                if (conv.factor, conv.offset) != (c.factor, c.offset):
                    unit_scaled.append(f"{c.start} -> {c.end}")
        return _Plan(Path(path), sim.start_time, sim.stop_time, sim.step, n,
                     step is None and bound.structure.step_size is not None, columns, observed, checks,
                     parameters, resolved, scaled, unit_scaled, list(bound.components))


class _Rows:
    """results.csv as the run goes, with our master's limit and finiteness checks on every row."""

    def __init__(self, plan: _Plan, csv: Path, progress: Callable[[float], None] | None) -> None:
        self.plan = plan
        self.recorder = CsvRecorder(csv, plan.columns)
        self.width = len(plan.columns)
        self.progress = progress

    def write(self, t: float, values: list[float]) -> None:
        for i, lo, hi, name in self.plan.limits:
            v = values[i]
            if not lo <= v <= hi:
                comp, var = name.split(".", 1)
                if math.isfinite(v):
                    raise SimulationError(f"left its limits [{lo:g}, {hi:g}] with {v:.6g} (diverging flight; "
                                          "see --limit)", component=comp, variable=var, time=t)
                raise SimulationError(f"is {v} (not finite)", component=comp, variable=var, time=t)
        row = values[: self.width]
        if not math.isfinite(sum(row)):
            for name, v in zip(self.plan.columns, row):
                if not math.isfinite(v):
                    comp, var = name.split(".", 1)
                    raise SimulationError(f"is {v} (not finite)", component=comp, variable=var, time=t)
        self.recorder.write(t, row)

    def close(self) -> None:
        self.recorder.close()


def run_engine(engine: str, path: Path, csv: Path, *, stop_time: float | None = None, step: float | None = None,
               overrides: dict[str, object] | None = None, record: list[str] | None = None,
               limits: dict[str, tuple[float, float]] | None = None,
               progress_label: str | None = None) -> EngineResult:
    """Run an .ssd/.ssp on another engine and write results.csv in our layout.

    Keyword arguments mean what `quadcosim run`'s options and RunSettings mean (None: the file's value);
    `overrides` are 'Component.variable' -> value, applied after the .ssv values.
    """
    if engine not in JACOBI_ENGINES:
        raise InputError(f"unknown engine {engine!r}: use one of {', '.join(ENGINES)}")
    path = Path(path)
    plan = _plan(path, stop_time, step, overrides, record, limits)
    meter = None
    if progress_label:
        from .master import Progress

        meter = Progress(plan.start, plan.stop, progress_label)
    wall0 = _time.perf_counter()
    rows = _Rows(plan, Path(csv), meter)
    try:
        if engine == "libcosim":
            final, notes = _run_libcosim(plan, rows)
        else:
            final, notes = _run_fmpy_ssp(plan, rows)
    finally:
        rows.close()
        if meter is not None:
            meter.done()
    return EngineResult(engine, Path(csv), plan.columns, rows.recorder.rows, final, plan.step, plan.stop,
                        _time.perf_counter() - wall0, notes)


# ---- libcosim ----------------------------------------------------------------------------------------
class _ObserverGap(Exception):
    """libcosim's observer does not hold the samples asked for."""


def _run_libcosim(plan: _Plan, rows: _Rows) -> tuple[float, list[str]]:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy._internal import get_last_error_message, libcosimc

    if plan.unit_scaled:
        raise InputError(f"{plan.path}: libcosim applies LinearTransformations but no unit conversion; connection "
                         f"{plan.unit_scaled[0]} needs one (use --engine quadcosim, or make the units equal)")
    step_ns = round(plan.step * 1e9)
    if step_ns <= 0 or abs(step_ns * 1e-9 - plan.step) > 1e-12 * plan.step:
        raise InputError(f"libcosim counts time in whole nanoseconds: a step of {plan.step!r} s is not one")
    log_output_level(CosimLogLevel.WARNING)  # libcosim logs every FMU load at INFO level on stdout
    try:  # without --step, libcosim takes the step from the file's osp:FixedStepAlgorithm annotation
        execution = CosimExecution.from_ssp_file(str(plan.path.resolve()),
                                                 step_size=None if plan.step_from_file else step_ns)
    except AssertionError:  # libcosimpy asserts on a NULL execution
        raise SspError(f"libcosim cannot load it: {get_last_error_message()}", file=plan.path) from None

    slaves = {info.name.decode(): info.index for info in execution.slave_infos()}
    missing = [c for c in plan.component_names if c not in slaves]
    if missing:
        raise SspError(f"libcosim did not instantiate component(s) {', '.join(missing)}", file=plan.path)
    references: dict[tuple[int, str], int] = {}
    for index in slaves.values():
        for v in execution.slave_variables(index):
            references[(index, v.name.decode())] = v.reference

    for comp, items in plan.overrides.items():
        for name, _vr, type_, value in items:
            index = slaves[comp]
            vr = references[(index, name)]
            setter = {"Real": execution.real_initial_value, "Integer": execution.integer_initial_value,
                      "Enumeration": execution.integer_initial_value,
                      "Boolean": execution.boolean_initial_value}.get(type_)
            if setter is None or not setter(index, vr, value):
                raise InputError(f"--set {comp}.{name}: libcosim refused the value {value!r} "
                                 f"({get_last_error_message()})")

    observer = CosimObserver.create_time_series(buffer_size=2 * _LIBCOSIM_CHUNK + 2)
    execution.add_observer(observer)
    observed = []
    for name in plan.observed:
        comp, var = name.split(".", 1)
        index = slaves[comp]
        vr = references[(index, var)]
        observer.start_time_series(index, vr, CosimVariableType.REAL)
        observed.append((index, vr))

    # libcosimpy's own sample reader drops the sample of step 0 (it counts step numbers equal to 0 as
    # empty slots), so the C function is called directly.
    read = libcosimc()["cosim_observer_slave_get_real_samples"]
    read.restype = ctypes.c_int64
    read.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint32, ctypes.c_int64, ctypes.c_size_t,
                     ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int64),
                     ctypes.POINTER(ctypes.c_int64)]
    observer_ptr = ctypes.cast(observer.ptr(), ctypes.c_void_p)
    size = 2 * _LIBCOSIM_CHUNK + 2
    values = [(ctypes.c_double * size)() for _ in observed]
    step_numbers = (ctypes.c_int64 * size)()
    times_ns = (ctypes.c_int64 * size)()

    def write_rows(first: int, last: int) -> float:
        """Rows of steps first..last from the observer; returns the time of the last one."""
        count = last - first + 1
        t = math.nan
        for (index, vr), buf in zip(observed, values):
            got = read(observer_ptr, index, vr, first, count, buf, step_numbers, times_ns)
            if got != count or step_numbers[0] != first:
                raise _ObserverGap(f"libcosim's observer returned {got} samples from step {step_numbers[0]} "
                                   f"where {count} from step {first} were expected")
        if first == 0 and last >= 1 and times_ns[1] - times_ns[0] != step_ns:
            raise SimulationError(f"libcosim stepped {(times_ns[1] - times_ns[0]) * 1e-9!r} s, not the file's "
                                  f"{plan.step!r} s")
        for i in range(count):
            t = times_ns[i] / 1e9
            rows.write(t, [buf[i] for buf in values])
        if rows.progress is not None:
            rows.progress(t)
        return t

    done = 0
    written = -1  # last step number written
    final = plan.start
    try:
        while done < plan.steps:
            chunk = min(_LIBCOSIM_CHUNK, plan.steps - done)
            if not execution.step(chunk):
                message = "; ".join(line.strip() for line in get_last_error_message().splitlines() if line.strip())
                # the steps completed before the failure are in the observer: keep them
                reached = round((execution.status().current_time * 1e-9 - plan.start) / plan.step)
                try:
                    if reached > written:
                        final = write_rows(written + 1, reached)
                except _ObserverGap:
                    pass  # it failed while initializing: nothing was recorded
                raise SimulationError(f"an FMU failed in the step from t = {final:.6g} s ({message}; the FMU's "
                                      "own message is in libcosim's log above)")
            done += chunk
            final = write_rows(written + 1, done)
            written = done
    finally:
        del execution  # frees the FMU instances now, not at garbage collection
        del observer
    notes = ["libcosim steps Jacobi-type (every FMU on the previous point's values): compare with "
             "`quadcosim run --algorithm jacobi`"]
    return final, notes


# ---- fmpy's SSP runner -------------------------------------------------------------------------------
def _run_fmpy_ssp(plan: _Plan, rows: _Rows) -> tuple[float, list[str]]:
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

    if plan.scaled:
        raise InputError(f"{plan.path}: fmpy's SSP runner copies connector values unchanged, but connection "
                         f"{plan.scaled[0]} has a LinearTransformation or a unit conversion "
                         "(use --engine quadcosim or libcosim)")
    names = plan.component_names
    for a in names:  # fmpy assigns 'A.x' to every component whose name 'A.x' starts with
        for b in names:
            if a != b and b.startswith(a):
                raise InputError(f"{plan.path}: fmpy's SSP runner cannot tell components {a!r} and {b!r} apart "
                                 "(one name starts with the other); rename one")
    values: dict[tuple[str, str], tuple[str, object]] = {}
    for comp, items in plan.parameters.items():
        for name, type_, value in items:
            values[(comp, name)] = (type_, value)
    for comp, items in plan.overrides.items():
        for name, _vr, type_, value in items:
            values[(comp, name)] = (type_, value)
    # typed Python values: fmpy converts Booleans with `value != 0.0`, which makes the string 'false' true
    parameter_set = ParameterSet(name="quadcosim", parameters=[
        Parameter(name=f"{comp}.{name}", type=type_, value=value) for (comp, name), (type_, value) in values.items()])

    work = Path(tempfile.mkdtemp(prefix="quadcosim-fmpy-ssp-"))
    try:
        ssp = plan.path
        if ssp.suffix.lower() != ".ssp":  # fmpy's runner reads .ssp archives only
            from .sspwrite import pack

            ssp = pack(plan.path, work / f"{plan.path.stem}.ssp")
        connectors = {c.parent.name + "." + c.name for c in _connectors(read_ssd(str(ssp)).system)}
        absent = [name for name in plan.observed if name not in connectors]
        if absent:
            raise InputError(f"{plan.path}: fmpy's SSP runner records only the .ssd's connectors; "
                             f"{', '.join(absent[:3])}{' ...' if len(absent) > 3 else ''} "
                             "have none (declare them, or leave them out with --record)")
        if rows.progress is not None:  # fmpy's runner is one call without a progress hook
            sys.stderr.write(f"fmpy-ssp {plan.path.name}: running {plan.steps} steps "
                             "(fmpy's SSP runner reports no progress)\n")
            sys.stderr.flush()
        try:
            result = simulate_ssp(str(ssp), start_time=plan.start, stop_time=plan.stop - 0.5 * plan.step,
                                  step_size=plan.step, parameter_set=parameter_set)
        except Exception as error:  # fmpy raises plain Exceptions (FMICallException, ...) with the FMU's status
            raise SimulationError(f"fmpy's SSP runner stopped: {error} (it shows no FMU log and keeps no rows; "
                                  "--engine quadcosim shows the FMU's message)") from None
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if len(result) != plan.steps:
        raise SimulationError(f"fmpy's SSP runner took {len(result)} steps where {plan.steps} were expected")
    columns = [result[name] for name in plan.observed]
    t = plan.start
    for k in range(plan.steps):
        label = float(result["time"][k])
        t = plan.start + (k + 1) * plan.step  # the values after the step that starts at `label`
        if abs(label - (t - plan.step)) > 1e-6 * plan.step:
            raise SimulationError(f"fmpy's SSP runner's row {k} is at t = {label!r} s, not {t - plan.step!r} s")
        rows.write(t, [float(c[k]) for c in columns])
    notes = ["fmpy's SSP runner steps Jacobi-type and starts every connector at 0.0 (the plant flies the first "
             "step with u1 = 0): compare with `quadcosim run --algorithm jacobi`",
             "fmpy's SSP runner records no row at the start time (its first row is after one step)"]
    return t, notes


def _connectors(system) -> Iterable:
    from fmpy.ssp.ssd import System

    for element in system.elements:
        if isinstance(element, System):
            yield from _connectors(element)
        else:
            yield from element.connectors


# ---- the whole loop as one FMU -------------------------------------------------------------------------
class _Collect(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


def build_container(ssp: Path, out: Path, *, step: float | None = None) -> Path:
    """The system of an .ssd/.ssp as one FMI 2.0 co-simulation FMU (fmu-manipulation-toolbox's container).

    Components are embedded in feedthrough order (so the container initializes each FMU after the
    ones it depends on), connections become the container's links, the .ssv values its start values;
    every output, every parameter and every unconnected input of a component is exposed as
    'Component.variable'. The container steps its FMUs Jacobi-type on the .ssd's step (or `step`).
    The file is byte-reproducible: the toolbox's random GUID, time stamp and user name are replaced.
    """
    from fmu_manipulation_toolbox.container import FMUContainer, FMUContainerError

    from .system import load, schedule

    out = Path(out)
    identifier = out.stem
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", identifier):
        raise InputError(f"{out}: the container's file name must be a C identifier (it names its binary)")
    with load(Path(ssp)) as bound:
        structure = bound.structure
        for c in structure.connections:
            if not bound.conversions[c].identity:
                raise InputError(f"{ssp}: connection {c.start} -> {c.end} has a LinearTransformation or a unit "
                                 "conversion, which the container's links cannot apply")
        h = step if step is not None else (structure.step_size or 1e-3)
        order: list[str] = []
        for stage in schedule(bound, {}):
            if stage.component not in order and stage.outputs:
                order.append(stage.component)
        order += [c for c in structure.components if c not in order]
        connected = {(c.end_element, c.end_connector) for c in structure.connections}

        work = Path(tempfile.mkdtemp(prefix="quadcosim-container-"))
        toolbox_log = logging.getLogger("fmu_manipulation_toolbox")
        collect = _Collect()
        saved = (toolbox_log.level, toolbox_log.propagate)
        toolbox_log.addHandler(collect)
        toolbox_log.setLevel(logging.INFO)
        toolbox_log.propagate = False  # its INFO lines are for its own CLI; errors are raised below
        try:
            for comp in order:
                shutil.copyfile(structure.components[comp].fmu_path, work / f"{comp}.fmu")
            container = FMUContainer(identifier, work, fmi_version=2)
            container.start_time = structure.start_time
            container.stop_time = structure.stop_time
            for comp in order:
                container.get_fmu(f"{comp}.fmu")
            for c in structure.connections:
                container.add_link(f"{c.start_element}.fmu", c.start_connector, f"{c.end_element}.fmu", c.end_connector)
            for comp in order:
                model = bound.models[comp]
                for p in structure.components[comp].parameters:
                    container.add_start_value(f"{comp}.fmu", p.name, _literal(p.value))
                for v in model.variables.values():
                    name = f"{comp}.{v.name}"
                    if v.causality == "output":
                        container.add_output(f"{comp}.fmu", v.name, name)
                    elif v.causality == "parameter" or (v.causality == "input" and (comp, v.name) not in connected):
                        container.add_input(name, f"{comp}.fmu", v.name)
            container.make_fmu(out.name, step_size=h, sequential=False, mt=False)
        except FMUContainerError as error:
            raise SspError(f"fmu-manipulation-toolbox refused the container: {error}", file=ssp) from None
        finally:
            toolbox_log.removeHandler(collect)
            toolbox_log.setLevel(saved[0])
            toolbox_log.propagate = saved[1]
        errors = [r.getMessage() for r in collect.records if r.levelno >= logging.ERROR]
        if errors:
            shutil.rmtree(work, ignore_errors=True)
            raise SspError("fmu-manipulation-toolbox: " + "; ".join(errors), file=ssp)
        try:
            path = _finish_container(work / out.name, out, bound, order, structure.system_name)
        finally:
            shutil.rmtree(work, ignore_errors=True)
    return path


def _literal(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def _finish_container(built: Path, out: Path, bound, order: list[str], system_name: str) -> Path:
    """Units and output dependencies from the inner FMUs, a content-derived GUID, fixed time stamps."""
    from lxml import etree

    from fmus.fmi.build import write_zip
    from fmus.fmi.variables import UNITS

    with zipfile.ZipFile(built) as zf:
        files = {info.filename: zf.read(info) for info in zf.infolist() if not info.is_dir()}
    root = etree.fromstring(files["modelDescription.xml"])
    variables = root.find("ModelVariables")
    index = {sv.get("name"): i for i, sv in enumerate(variables, start=1)}
    units: set[str] = set()
    for sv in variables:
        comp, sep, var = sv.get("name").partition(".")
        model = bound.models.get(comp)
        if not sep or model is None or var not in model.variables:
            continue  # the container's own variables (time, links)
        unit = model.variables[var].unit
        real = sv.find("Real")
        if real is not None and unit in UNITS:
            real.set("unit", unit)
            units.add(unit)
    if units:  # UnitDefinitions come right after CoSimulation (fmi2ModelDescription.xsd)
        definitions = etree.Element("UnitDefinitions")
        for name in sorted(units):
            u = etree.SubElement(definitions, "Unit", name=name)
            etree.SubElement(u, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
        root.find("CoSimulation").addnext(definitions)
    # an output depends directly on a container input only through its own FMU's declared feedthrough
    outputs = root.find("ModelStructure/Outputs")
    if outputs is not None:
        for unknown in outputs:
            comp, _, var = variables[int(unknown.get("index")) - 1].get("name").partition(".")
            deps = bound.models[comp].output_dependencies.get(var, ())
            unknown.set("dependencies", " ".join(str(index[f"{comp}.{d}"]) for d in deps if f"{comp}.{d}" in index))
    root.set("author", "quadcosim")
    root.set("description", f"{system_name} as one FMU: {', '.join(order)} (fmu-manipulation-toolbox container; "
                            "the inner FMUs are pythonfmu FMUs and need Python in the host process)")
    if "generationDateAndTime" in root.attrib:
        del root.attrib["generationDateAndTime"]
    root.set("guid", "")
    digest = hashlib.sha256()
    for name in sorted(files):
        if name != "modelDescription.xml":
            digest.update(name.encode() + b"\0" + files[name] + b"\0")
    digest.update(etree.tostring(root))
    root.set("guid", "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "quadcosim:" + digest.hexdigest())) + "}")
    files["modelDescription.xml"] = etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
    return write_zip(out, files)


__all__ = ["ENGINES", "JACOBI_ENGINES", "CONTAINER_NAME", "EngineResult", "run_engine", "build_container"]
