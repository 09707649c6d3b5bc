"""The master algorithm: initialise the FMUs per FMI 2.0 and step them on a fixed communication grid.

Algorithms
* ``ordered`` (default): at every communication point the outputs are propagated to the inputs in
  the topological order of the direct-feedthrough graph (from the FMUs' declared output
  dependencies), then every FMU steps. A controller with direct feedthrough therefore acts on the
  plant state of the same instant: a discrete-time loop with no added delay.
* ``jacobi``: every FMU steps on the inputs of the previous point, then all outputs are exchanged
  (the semantics of libcosim's fixed-step algorithm and of fmpy's SSP runner).

The step loop is the hot path: all output values live in one ctypes buffer that getReal writes
into directly, value references are preallocated, and a row of results is one slice of it. Rows are
copied into blocks; each block is checked (orchestrator.engine.limits) and handed to the observers.
"""

from __future__ import annotations

import ctypes
import logging
import math
import time
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any, Callable, NamedTuple

import numpy as np

from ..errors import InputError, SimulationError, did_you_mean
from ..ssp.model import Connection
from .fmu import BINARY_TYPE, FmuInstance
from .isolation import follow_plan, forget_plan, isolation_plan
from .limits import LimitChecker, resolve_limits
from .native import NativeLoop
from .observers import MemoryObserver, Observer, RowCallback, observer_for
from .overrides import Resolved, parameter_value, resolve_overrides
from .result import SimulationResult, status_of
from .schedule import Stage, schedule
from .settings import ALGORITHMS, DEFAULT_STEP, DEFAULT_STOP_TIME, RunSettings
from .state import ComponentState, SavedState
from .system import System

log = logging.getLogger(__name__)

# kinds of calls in the step plan: Real first (the hot path), then the other types
SET, GET, SET_INT, GET_INT, SET_STR, GET_STR = 0, 1, 2, 3, 4, 5
GETS = (GET, GET_INT, GET_STR)
_FMI_NAME = {SET: "fmi2SetReal", GET: "fmi2GetReal", SET_STR: "fmi2SetString", GET_STR: "fmi2GetString"}


class Call(NamedTuple):
    """One FMI call of the step plan (a tuple: the hot loop unpacks it)."""

    kind: int  # GET/GET_INT (get into the row buffers), SET/SET_INT (set from them), GET_STR/SET_STR (strings)
    instance: FmuInstance
    fn: Any  # the FMI entry point (void* prototype); None for strings
    vrs: Any  # address of the value references (strings: the list of them)
    count: int
    buf: int | None  # address of the values
    buf_np: np.ndarray | None  # SET/SET_INT: numpy view of the values buffer
    sources: Any  # SET*: slots of the source outputs in the row buffers; GET_STR: first slot
    scaled: Any  # SET: (factor, offset) of unit conversions, else None; *_INT: the FMI function's name
    stage: Stage


class Simulation:
    """A bound system's FMU instances plus the precomputed plan of the step loop.

    The instances are kept between runs: `run(parameters)` resets them (fmi2Reset) when they ran before,
    so a sweep or an optimisation pays extraction and instantiation once. `metrics` is the function that
    `SimulationResult.metrics()` calls.
    """

    def __init__(self, system: System, settings: RunSettings | None = None, *,
                 metrics: Callable[[SimulationResult], Any] | None = None) -> None:
        self.system = system
        self.settings = settings = settings or RunSettings()
        self.metrics_function = metrics
        structure = system.structure
        if settings.algorithm not in ALGORITHMS:
            raise InputError(f"unknown algorithm {settings.algorithm!r}: use {' or '.join(ALGORITHMS)}")
        self.start_time = structure.start_time if settings.start_time is None else settings.start_time
        self.stop_time = settings.stop_time if settings.stop_time is not None else (
            structure.stop_time if structure.stop_time is not None else DEFAULT_STOP_TIME)
        self.step = settings.step if settings.step is not None else (
            structure.step_size if structure.step_size is not None else DEFAULT_STEP)
        for name, value in (("start time", self.start_time), ("stop time", self.stop_time), ("step", self.step)):
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"the {name} must be a finite number (got {value!r})")
        if self.step <= 0.0:
            raise InputError(f"the communication step must be > 0 s (got {self.step:g} s)")
        if self.stop_time <= self.start_time:
            raise InputError(f"the stop time ({self.stop_time:g} s) must be after the start time ({self.start_time:g} s)")
        if (self.stop_time - self.start_time) / self.step > 1e9:
            raise InputError(f"{(self.stop_time - self.start_time) / self.step:.3g} steps is too many: use a larger step")

        #: the components whose FMUs run each in a process of their own, and how (engine/isolation.py)
        self.isolation = isolation_plan(structure.components, settings.isolate, settings.step_timeout)
        self.output_every = 1  # record every n-th communication point
        if settings.output_interval is not None:
            every = settings.output_interval / self.step
            if not (math.isfinite(every) and every >= 1 - 1e-9 and abs(every - round(every)) <= 1e-6 * every):
                raise InputError(f"the output interval {settings.output_interval:g} s is not a whole number of "
                                 f"{self.step:g} s communication steps")
            self.output_every = int(round(every))
        self._base_overrides: dict[str, object] = dict(settings.overrides)
        self.overrides: Resolved = resolve_overrides(system, self._base_overrides)
        self._overrides_are_base = True
        self._check_sample_periods(self._base_overrides)
        self.recorded = self._resolve_record(settings.record)
        self.limits = resolve_limits([o for o in system.output_names() if self._type(o) != "String"], settings.limits)
        needed: dict[str, list[str]] = {}
        for name in set(self.recorded) | {n for n, _, _ in self.limits}:
            comp, var = name.split(".", 1)
            needed.setdefault(comp, []).append(var)
        self.stages = schedule(system, needed)
        read = [(f"{st.component}.{o}", BINARY_TYPE[system.models[st.component].variables[o].type])
                for st in self.stages for o in st.outputs]
        #: the outputs read at each communication point, in propagation order: Real ones (the master's row of
        #: doubles), Integer, Enumeration and Boolean ones (a row of ints) and String ones
        self.layout = [name for name, kind in read if kind == "Real"]
        self.int_layout = [f"{st.component}.{o}" for st in self.stages for kind in ("Integer", "Boolean")
                           for o in st.outputs if BINARY_TYPE[system.models[st.component].variables[o].type] == kind]
        self.str_layout = [name for name, kind in read if kind == "String"]
        self.instances: dict[str, FmuInstance] = {}
        self._plan_ready = False
        #: False: the Python step loop, even where the C one (engine/native.py) applies (the same numbers)
        self.native_loop = True
        self._used = False  # the instances have run: reset them before the next run
        self._broken = False  # a run failed: new instances before the next run
        self._resume: SavedState | None = None  # the next run goes on from this saved state
        self._position: tuple[int, float] | None = None  # (step index, time) where the instances stand

    # ---- names -------------------------------------------------------------------------------
    def set_overrides(self, overrides: dict[str, object], what: str = "--set") -> None:
        """Replace the values applied by the next runs (e.g. the next case of a sweep); `what` names their
        origin in error messages. Raises InputError for a bad name or value (nothing is changed then)."""
        resolved = resolve_overrides(self.system, overrides, what)
        self._check_sample_periods(overrides)
        self._base_overrides, self.overrides = dict(overrides), resolved
        self._overrides_are_base = True

    def _check_sample_periods(self, overrides: dict[str, object]) -> None:
        """Refuse, before anything runs, a step that would skip a discrete component's samples.

        With `settings.sample_period_parameter` (e.g. 'Tc'), a Real parameter of that name in seconds is
        a component's sample period: the communication step must be Tc / n for a whole n."""
        name = self.settings.sample_period_parameter
        if not name:
            return
        h = self.step
        source = "--step" if self.settings.step is not None else (
            f"baseStepSize of {self.system.origin}" if self.system.structure.step_size is not None
            else "default step")
        for comp, model in self.system.models.items():
            var = model.variables.get(name)
            if var is None or var.causality != "parameter" or var.type != "Real" or var.unit != "s":
                continue
            try:
                period = float(parameter_value(self.system, overrides, comp, name))  # type: ignore[arg-type]
            except (TypeError, ValueError):
                continue
            if not (math.isfinite(period) and period > 0.0):
                continue  # the FMU refuses it with its own message
            n = period / h
            if n < 1.0 - 1e-9 or abs(n - round(n)) > 1e-6 * max(1.0, n):
                raise InputError(
                    f"the communication step {h:g} s ({source}) does not fit {comp}.{name} = {period:g} s, the "
                    f"sample period of {comp}: use a step of {name}/n, e.g. {period:g} s or {period / 2:g} s, "
                    f"or set {comp}.{name}")

    def _type(self, name: str) -> str:
        return self.system.variable(*name.split(".", 1)).type

    def _resolve_record(self, patterns: list[str] | None) -> list[str]:
        """The outputs to record: numbers first (in output order), then strings."""
        outputs = self.system.output_names()
        if patterns is None:
            chosen = outputs
        else:
            chosen = []
            for pattern in patterns:
                matches = [o for o in outputs if fnmatchcase(o, pattern)]
                if not matches:
                    raise InputError(f"--record: no output matches {pattern!r}{did_you_mean(pattern, outputs)}")
                chosen.extend(m for m in matches if m not in chosen)
        return [o for o in chosen if self._type(o) != "String"] + [o for o in chosen if self._type(o) == "String"]

    @property
    def recorded_types(self) -> list[str]:
        """The FMI type of each recorded output."""
        return [self._type(name) for name in self.recorded]

    # ---- lifecycle ---------------------------------------------------------------------------
    def instantiate(self) -> None:
        """Instantiate every component's FMU (once) and lay out the step plan."""
        if self._broken:
            self.close()
            self._broken = False
        for name in self.system.components:
            if name not in self.instances:
                self.instances[name] = FmuInstance(self.system.models[name], name,
                                                   isolation=self.isolation.get(name))
                self._plan_ready = False
        if not self._plan_ready:
            self._compile()

    def _compile(self) -> None:
        """Lay every read output out in typed buffers and precompute the set/get calls of each stage."""
        system = self.system
        layout, int_layout = self.layout, self.int_layout
        self.slot = {name: i for i, name in enumerate(layout)}
        self.int_slot = {name: i for i, name in enumerate(int_layout)}
        self.str_slot = {name: i for i, name in enumerate(self.str_layout)}
        self.values = (ctypes.c_double * max(len(layout), 1))()
        self.ivalues = (ctypes.c_int * max(len(int_layout), 1))()
        self.svalues: list[str] = [""] * len(self.str_layout)
        self.value_refs = (ctypes.c_uint * max(len(layout), 1))()
        self.int_value_refs = (ctypes.c_uint * max(len(int_layout), 1))()
        for refs, names in ((self.value_refs, layout), (self.int_value_refs, int_layout)):
            for i, name in enumerate(names):
                refs[i] = system.variable(*name.split(".", 1)).vr
        size_d, size_u, size_i = ctypes.sizeof(ctypes.c_double), ctypes.sizeof(ctypes.c_uint), ctypes.sizeof(ctypes.c_int)
        self.plan: list[Call] = []
        self._keep: list = []  # the ctypes buffers whose addresses the plan passes
        pos = ipos = 0

        def end_var(c: Connection):
            return system.variable(c.end_element, c.end_connector)

        for stage in self.stages:
            inst = self.instances[stage.component]
            by_type: dict[str, list[Connection]] = {}
            for c in stage.inputs:
                by_type.setdefault(BINARY_TYPE[end_var(c).type], []).append(c)
            real = by_type.get("Real", [])
            if real:
                vrs = (ctypes.c_uint * len(real))(*[end_var(c).vr for c in real])
                buf = (ctypes.c_double * len(real))()
                sources = np.array([self.slot[c.start] for c in real], dtype=np.intp)
                convs = [system.conversions[c] for c in real]
                scaled = None
                if not all(cv.identity for cv in convs):  # unit conversion or LinearTransformation
                    scaled = (np.array([cv.factor for cv in convs]), np.array([cv.offset for cv in convs]))
                buf_np = np.frombuffer(buf, dtype=np.float64)
                self._keep += [vrs, buf]
                self.plan.append(Call(SET, inst, inst.set_real_fn, ctypes.addressof(vrs), len(real),
                                      ctypes.addressof(buf), buf_np, sources, scaled, stage))
            for kind, fn, name in (("Integer", inst.set_integer_fn, "fmi2SetInteger"),
                                   ("Boolean", inst.set_boolean_fn, "fmi2SetBoolean")):
                conns = by_type.get(kind, [])
                if conns:
                    vrs = (ctypes.c_uint * len(conns))(*[end_var(c).vr for c in conns])
                    buf = (ctypes.c_int * len(conns))()
                    sources = np.array([self.int_slot[c.start] for c in conns], dtype=np.intp)
                    self._keep += [vrs, buf]
                    self.plan.append(Call(SET_INT, inst, fn, ctypes.addressof(vrs), len(conns), ctypes.addressof(buf),
                                          np.frombuffer(buf, dtype=np.intc), sources, name, stage))
            strings = by_type.get("String", [])
            if strings:
                self.plan.append(Call(SET_STR, inst, None, [end_var(c).vr for c in strings], len(strings), None, None,
                                      [self.str_slot[c.start] for c in strings], None, stage))
            outputs = [(o, BINARY_TYPE[system.models[stage.component].variables[o].type]) for o in stage.outputs]
            count = sum(1 for _, kind in outputs if kind == "Real")
            if count:
                # views into the shared buffers: getReal writes straight into the row of values
                vr_view = (ctypes.c_uint * count).from_buffer(self.value_refs, pos * size_u)
                value_view = (ctypes.c_double * count).from_buffer(self.values, pos * size_d)
                self._keep += [vr_view, value_view]
                self.plan.append(Call(GET, inst, inst.get_real_fn, ctypes.addressof(vr_view), count,
                                      ctypes.addressof(value_view), None, None, None, stage))
                pos += count
            for kind, fn, name in (("Integer", inst.get_integer_fn, "fmi2GetInteger"),
                                   ("Boolean", inst.get_boolean_fn, "fmi2GetBoolean")):
                n = sum(1 for _, k in outputs if k == kind)
                if n:  # int_layout keeps a stage's Integer and Boolean outputs in the order the stage reads them
                    names = [f"{stage.component}.{o}" for o, k in outputs if k == kind]
                    first = self.int_slot[names[0]]
                    assert [self.int_slot[x] for x in names] == list(range(first, first + n))
                    vr_view = (ctypes.c_uint * n).from_buffer(self.int_value_refs, first * size_u)
                    value_view = (ctypes.c_int * n).from_buffer(self.ivalues, first * size_i)
                    self._keep += [vr_view, value_view]
                    self.plan.append(Call(GET_INT, inst, fn, ctypes.addressof(vr_view), n, ctypes.addressof(value_view),
                                          None, None, name, stage))
                    ipos += n
            text = [o for o, k in outputs if k == "String"]
            if text:
                first = self.str_slot[f"{stage.component}.{text[0]}"]
                self.plan.append(Call(GET_STR, inst, None, [system.variable(stage.component, o).vr for o in text],
                                      len(text), None, None, first, None, stage))
        self.values_np = np.frombuffer(self.values, dtype=np.float64)
        self.ivalues_np = np.frombuffer(self.ivalues, dtype=np.intc)
        self._gets = [p for p in self.plan if p.kind in GETS]
        self._sets = [p for p in self.plan if p.kind not in GETS]
        self._native: dict[bool, NativeLoop | None] = {}  # per algorithm (jacobi or not), built at the first run
        self._plan_ready = True

    def _native_loop(self, jacobi: bool) -> NativeLoop | None:
        """The C step loop over this plan (engine/native.py), or None: switched off, no compiler, or a plan with
        calls other than Real ones."""
        if not self.native_loop or self.int_layout or self.str_layout:
            return None
        if jacobi not in self._native:
            plan = self._gets + self._sets if jacobi else self.plan
            self._native[jacobi] = NativeLoop.build(list(self.instances.values()), plan, self.values,
                                                    len(self.layout))
        return self._native[jacobi]

    def initialize(self) -> None:
        """Start values and parameters, initialization mode, initial outputs propagated in order."""
        t0, stop = self.start_time, self.stop_time
        forget_plan(self.instances.values())  # isolated FMUs: no prefetch until the step loop (run) starts
        for comp, inst in self.instances.items():
            for p in self.system.components[comp].parameters:
                inst.set_value(self.system.models[comp].variables[p.name], p.value, t0)
            for var, value in self.overrides.get(comp, ()):
                inst.set_value(var, value, t0)
            inst.setup_experiment(t0, stop)
        for inst in self.instances.values():
            inst.enter_initialization_mode(t0)
        self.propagate(t0)
        for inst in self.instances.values():
            inst.exit_initialization_mode(t0)

    def reset(self) -> None:
        """fmi2Reset every instance (back to the instantiated state); initialize() comes next."""
        for inst in self.instances.values():
            inst.reset()
        self._used = False

    def close(self) -> None:
        """Terminate and free every instance (a later run instantiates new ones)."""
        for inst in self.instances.values():
            inst.terminate()
            inst.free()
        self.instances.clear()
        self._plan_ready = False
        self._used = False

    def __enter__(self) -> "Simulation":
        self.instantiate()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def provenance(self) -> dict[str, Any]:
        """What this run is made of: the system file and every FMU with their SHA-256, the settings, and the
        versions of the packages that ran it (the metadata of a Parquet result)."""
        import hashlib
        import platform
        from importlib import metadata

        def digest(path: Path) -> str:
            return hashlib.sha256(Path(path).read_bytes()).hexdigest()

        def version(name: str) -> str | None:
            try:
                return metadata.version(name)
            except metadata.PackageNotFoundError:
                return None

        origin = self.system.origin
        return {"system": {"path": str(origin), "sha256": digest(origin if origin.is_file() else self.system.structure.file)},
                "fmus": {name: {"path": str(m.path), "sha256": digest(m.path), "guid": m.md.guid,
                                "model": m.name} for name, m in self.system.models.items()},
                "settings": {**self.settings.describe(), "start_time": self.start_time, "stop_time": self.stop_time,
                             "step": self.step},
                "versions": {"python": platform.python_version(),
                             **{p: version(p) for p in ("quadcosim", "fmpy", "pythonfmu", "numpy", "pyarrow")}}}

    # ---- saved states ------------------------------------------------------------------------
    def checkpoint(self) -> SavedState:
        """Every FMU's state where the last run ended (a communication point), to go on from later.

        Raises: SimulationError when no run ended on a communication point of the grid here, or an FMU
            cannot save its state.
        """
        if self._position is None or not self.instances or self._broken:
            raise SimulationError("no state to save: the instances did not end a run on a communication point")
        k, t = self._position
        components = {name: ComponentState(inst.model.md.guid, inst.model.name, inst.save_state(t))
                      for name, inst in self.instances.items()}
        outputs: dict[str, float | str] = dict(zip(self.layout, self.values_np[:len(self.layout)].tolist()))
        outputs.update(zip(self.int_layout, map(float, self.ivalues_np[:len(self.int_layout)].tolist())))
        outputs.update(zip(self.str_layout, self.svalues))
        return SavedState(self.system.structure.name or self.system.origin.name, t, self.start_time, self.step, k,
                          components, outputs)

    def restore(self, saved: SavedState) -> None:
        """Make the next run go on from `saved` (its time, every FMU's state, the outputs read there) to the
        stop time. The state must come from this system, built from the same FMUs, on the same grid.

        Raises: InputError naming what does not match (nothing is changed then).
        """
        where = f"the state saved at t = {saved.time:g} s (system {saved.system})"
        if set(saved.components) != set(self.system.components):
            raise InputError(f"{where} has components {', '.join(sorted(saved.components))}; "
                             f"{self.system.origin} has {', '.join(self.system.components)}")
        for name, c in saved.components.items():
            model = self.system.models[name]
            if c.model != model.name:
                raise InputError(f"{where}: component {name!r} was {c.model}; in {self.system.origin} it is "
                                 f"{model.name} ({model.path.name}): a state of another system")
            if c.guid != model.md.guid:
                raise InputError(f"{where}: component {name!r} was {c.model} with GUID {c.guid}; {model.path} is "
                                 f"GUID {model.md.guid} (another build of the FMU): run the system the state came from")
        if saved.step != self.step or saved.start_time != self.start_time:
            raise InputError(f"{where} is on the grid {saved.start_time:g} s + k * {saved.step:g} s; this run's grid "
                             f"is {self.start_time:g} s + k * {self.step:g} s")
        if saved.start_time + saved.step_index * saved.step != saved.time:
            raise InputError(f"{where} is between two communication points (a run that ended with a shorter step)")
        if saved.time >= self.stop_time:
            raise InputError(f"{where}: the stop time {self.stop_time:g} s is not after it")
        missing = [name for name in self.layout + self.int_layout + self.str_layout if name not in saved.outputs]
        if missing:
            raise InputError(f"{where} has no value of {', '.join(missing[:3])} (saved with other outputs recorded)")
        self._resume = saved

    # ---- hot path ----------------------------------------------------------------------------
    def propagate(self, t: float, plan: list[Call] | None = None) -> None:
        """Execute every stage: set inputs from the outputs read so far, then read the stage's outputs."""
        values = self.values_np
        take = values.take
        for kind, inst, fn, vrs, n, buf, buf_np, sources, scaled, _stage in (self.plan if plan is None else plan):
            if kind == 1:
                try:
                    status = fn(inst.c, vrs, n, buf)
                except Exception as error:
                    raise inst.python_error("fmi2GetReal", error, t) from None
                if status > 1:
                    raise inst.fail("fmi2GetReal", status, t)
            elif kind == 0:
                if scaled is None:
                    take(sources, out=buf_np)
                else:
                    buf_np[:] = scaled[0] * values[sources] + scaled[1]
                try:
                    status = fn(inst.c, vrs, n, buf)
                except Exception as error:
                    raise inst.python_error("fmi2SetReal", error, t) from None
                if status > 1:
                    raise inst.fail("fmi2SetReal", status, t)
            else:  # Integer, Enumeration, Boolean and String values: rare, out of the Real path
                self._other_call(kind, inst, fn, vrs, n, buf, buf_np, sources, scaled, t)

    def _other_call(self, kind: int, inst: FmuInstance, fn, vrs, n: int, buf, buf_np, sources, name, t: float) -> None:
        if kind == SET_INT:
            self.ivalues_np.take(sources, out=buf_np)
        if kind in (SET_INT, GET_INT):
            try:
                status = fn(inst.c, vrs, n, buf)
            except Exception as error:
                raise inst.python_error(name, error, t) from None
            if status > 1:
                raise inst.fail(name, status, t)
        elif kind == GET_STR:
            self.svalues[sources:sources + n] = inst.get_strings(vrs, t)
        else:
            inst.set_strings(vrs, [self.svalues[i] for i in sources], t)

    def _restore_instances(self, saved: SavedState) -> None:
        """After initialization: every FMU's saved state, and the outputs the master had read there."""
        for name, inst in self.instances.items():
            inst.restore_state(saved.components[name].data, saved.time)
        for i, name in enumerate(self.layout):
            self.values_np[i] = saved.outputs[name]
        for i, name in enumerate(self.int_layout):
            self.ivalues_np[i] = int(saved.outputs[name])
        for i, name in enumerate(self.str_layout):
            self.svalues[i] = str(saved.outputs[name])

    def _exchange(self, t: float) -> None:
        """Jacobi exchange: read every output first, then set every input from those values."""
        self.propagate(t, self._gets)
        self.propagate(t, self._sets)

    def checker(self) -> LimitChecker:
        """The check of this run's rows (every number output read, and the limits)."""
        columns = self.layout + self.int_layout
        units = {name: self.system.variable(*name.split(".", 1)).unit for name in columns}
        return LimitChecker(columns, self.limits, units)

    # ---- a run -------------------------------------------------------------------------------
    def run(self, parameters: dict[str, object] | None = None, *, output: Path | None = None, keep: bool = True,
            on_row: Callable[[float, list[float]], None] | None = None,
            progress: Callable[[float], None] | None = None, observers: tuple[Observer, ...] = (),
            after_initialize: Callable[["Simulation"], None] | None = None, check: bool = True,
            block_rows: int = 256, flush_seconds: float = 0.5) -> SimulationResult:
        """Initialise and run to the stop time.

        Parameters:
            parameters: 'Component.variable' -> value for this run, on top of the settings' overrides.
            output: results.csv to write as the run goes (a block at least every `flush_seconds`).
            keep: keep the rows in the result (`values`, a structured array).
            on_row: called with (t, values) for every row, as blocks are handed over.
            progress: called with the time of the latest row (a few times a second of simulated time;
                it may raise KeyboardInterrupt to stop the run at that point).
            observers: further receivers of the rows (orchestrator.engine.observers.Observer).
            after_initialize: called once between initialization and the first step.
            check: raise the run's SimulationError (with every row up to and including the faulty one
                handed over, and the result as `error.result`); False: return the result with its status.
        Returns: the SimulationResult.
        Raises: InputError for bad parameters (before anything runs); SimulationError (check=True) when an FMU
            fails or the run diverges; KeyboardInterrupt after the rows computed so far are handed over.
        """
        if parameters:
            merged = {**self._base_overrides, **parameters}
            self.overrides = resolve_overrides(self.system, merged, "parameters")
            self._check_sample_periods(merged)
            self._overrides_are_base = False
        elif not self._overrides_are_base:
            self.overrides = resolve_overrides(self.system, self._base_overrides)
            self._overrides_are_base = True
        self.instantiate()
        if self._used:
            self.reset()
        self._used = True
        wall0 = time.perf_counter()
        t0, h, stop = self.start_time, self.step, self.stop_time
        resume, self._resume = self._resume, None
        self._position = None
        n_full = int(math.floor((stop - t0) / h + 1e-9))
        last = stop - (t0 + n_full * h)
        tail = last if last > 1e-9 * h else 0.0  # a shorter final step reaches the stop time exactly
        total = n_full + (1 if tail else 0)
        sinks: list[Observer] = []
        if output is not None:  # results.csv, or results.parquet with its provenance
            sinks.append(observer_for(Path(output), self.provenance if Path(output).suffix == ".parquet" else None))
        memory = MemoryObserver() if keep else None
        if memory is not None:
            sinks.append(memory)
        if on_row is not None:
            sinks.append(RowCallback(on_row))
        sinks.extend(observers)
        checker = self.checker()
        nr, ni, ns = len(self.layout), len(self.int_layout), len(self.str_layout)
        slot = {name: 1 + i for i, name in enumerate(self.layout + self.int_layout)}  # column 0 is time
        numbers = [n for n in self.recorded if n in slot]
        out_cols = np.array([0] + [slot[n] for n in numbers], dtype=np.intp)
        text_cols = np.array([self.str_slot[n] for n in self.recorded if n not in slot], dtype=np.intp)
        block = np.empty((block_rows, 1 + nr + ni))
        texts = np.empty((block_rows, ns), dtype=object) if len(text_cols) else None
        values = np.frombuffer(self.values, dtype=np.float64, count=nr)
        ivalues = np.frombuffer(self.ivalues, dtype=np.intc, count=ni)
        every = self.output_every
        next_flush = [time.perf_counter() + flush_seconds]
        state: dict[str, Any] = {"rows": 0, "last": None}
        pending = [0]  # rows filled in the block and not yet drained
        block_k = [0]  # the step index of the block's first row

        def drain(n: int) -> None:
            """Check and hand over the first n rows of the block; raise at the first fault."""
            if n == 0:
                return
            pending[0] = 0  # these rows are handled once, even if handling them raises
            rows = block[:n]
            fault = checker.first_fault(rows)
            last = n if fault is None else fault[0] + 1
            rows, text_rows = block[:last], None if texts is None else texts[:last]
            if every > 1:  # every n-th communication point from the start, and a faulty row
                keep = (np.arange(block_k[0], block_k[0] + last) % every) == 0
                if fault is not None:
                    keep[-1] = True
                rows = rows[keep]
                text_rows = None if text_rows is None else text_rows[keep]
            out = rows[:, out_cols]
            text = None if text_rows is None else text_rows[:, text_cols]
            if len(out):
                for sink in sinks:
                    sink.rows(out, text)
                state["rows"] += len(out)
                state["last"] = float(out[-1, 0])
            if fault is not None:
                raise fault[1]
            if progress is not None:
                progress(float(block[last - 1, 0]))

        jacobi = self.settings.algorithm == "jacobi"
        step_fns = [(inst.do_step_fn, inst.c, inst) for inst in self.instances.values()]
        native = self._native_loop(jacobi)
        exchange = self._exchange if jacobi else self.propagate
        k = 0 if resume is None else resume.step_index
        t = t0 + k * h  # the grid of the first run, so that a resumed run is bit-identical to one that went on
        error: SimulationError | None = None
        terminated: tuple[str, float] | None = None  # (component, time) of an FMU that ended the simulation
        for sink in sinks:
            sink.start(self.recorded, total // every + 1, self.recorded_types)
        try:
            try:
                self.initialize()
                if resume is not None:
                    self._restore_instances(resume)
                if after_initialize is not None:
                    after_initialize(self)
                follow_plan(list(self.instances.values()), self._gets + self._sets if jacobi else self.plan)
                recorded = False  # the row of step k is in the block already (the C loop wrote it)
                while True:
                    if not recorded:
                        i = pending[0]
                        if i == 0:
                            block_k[0] = k
                        block[i, 0] = t
                        block[i, 1:nr + 1] = values
                        if ni:
                            block[i, nr + 1:] = ivalues
                        if texts is not None:
                            texts[i] = self.svalues
                        pending[0] = i + 1
                    recorded = False
                    i = pending[0]
                    if i == block_rows or ((k & 63) == 0 and time.perf_counter() >= next_flush[0]):
                        next_flush[0] = time.perf_counter() + flush_seconds
                        drain(i)
                    if k >= total:
                        self._position = (k, t) if k <= n_full else None  # a final shorter step is off the grid
                        break
                    first, first_status = 0, None  # the doStep to go on from, and what it returned in C
                    if native is not None and k < n_full:
                        # full steps up to the block's end or the next flush check (k a multiple of 64), in C
                        i = pending[0]
                        count = min(n_full - k, block_rows - i, 64 - (k & 63))
                        if i == 0:
                            block_k[0] = k + 1
                        outcome = native.run(block, i, k, count, t0, h)
                        pending[0] = i + outcome.steps
                        k += outcome.steps
                        t = t0 + k * h
                        if outcome.where == 0:
                            recorded = True
                            continue
                        if outcome.where == 2:  # an exchange call, at the end of step k
                            k += 1
                            t = t0 + k * h
                            call = native.plan[outcome.index]
                            raise call.instance.fail("fmi2GetReal" if call.kind == GET else "fmi2SetReal", outcome.status, t)
                        first, first_status = outcome.index, outcome.status  # a doStep: handled as below
                    dt = h if k < n_full else tail
                    for index in range(first, len(step_fns)):
                        fn, c, inst = step_fns[index]
                        if first_status is not None and index == first:
                            status = first_status
                        else:
                            try:
                                status = fn(c, t, dt, 1)
                            except Exception as exc:
                                raise inst.python_error("fmi2DoStep", exc, t) from None
                        if status > 1:
                            ended = inst.termination_requested(t) if status == 2 else None
                            if ended is None:
                                raise inst.fail("fmi2DoStep", status, t)
                            terminated = terminated or (inst.name, ended)
                    k += 1
                    t = t0 + k * h if k <= n_full else stop
                    if terminated is not None:  # an FMU asked to end the simulation: the others finished the step
                        t = terminated[1]
                        exchange(t)
                        i = pending[0]
                        block[i, 0], block[i, 1:nr + 1] = t, values
                        if ni:
                            block[i, nr + 1:] = ivalues
                        if texts is not None:
                            texts[i] = self.svalues
                        pending[0] = i + 1
                        log.info("t = %g s: %s asked to end the simulation (fmi2Terminated)", t, terminated[0])
                        break
                    exchange(t)
                drain(pending[0])
            except BaseException:
                drain(pending[0])  # rows before an FMU failure or Ctrl-C; an earlier fault in them comes first
                raise
        except SimulationError as exc:
            error = exc
            self._broken = True  # the instances may be in an error state
        except BaseException:
            self._broken = True
            for sink in sinks:
                sink.close()
            raise
        for sink in sinks:
            sink.close()
        final_time = state["last"] if state["last"] is not None else t0
        result = SimulationResult(
            values=memory.structured(self.recorded, self.recorded_types) if memory is not None else None,
            columns=list(self.recorded), rows=state["rows"], final_time=final_time,
            wall_seconds=time.perf_counter() - wall0, status=status_of(error), error=error,
            settings={**self.settings.describe(), "start_time": t0, "stop_time": stop, "step": h,
                      "terminated_by": None if terminated is None else {"component": terminated[0], "time": terminated[1]},
                      "overrides": dict(self._base_overrides, **(parameters or {}))},
            stages=self.stages, csv=None if output is None else Path(output), metrics_function=self.metrics_function)
        if error is not None:
            log.debug("run stopped: %s", error.describe())
            if check:
                error.result = result  # type: ignore[attr-defined]
                raise error
        return result
