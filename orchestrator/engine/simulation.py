"""The master algorithm: initialise the FMUs per FMI 2.0 and step them on a fixed communication grid.

Algorithms
* ``ordered`` (default): at every communication point the outputs are propagated to the inputs in
  the topological order of the direct-feedthrough graph (from the FMUs' declared output
  dependencies), then every FMU steps. A controller with direct feedthrough therefore acts on the
  plant state of the same instant: a discrete-time loop with no added delay.
* ``jacobi``: every FMU steps on the inputs of the previous point, then all outputs are exchanged
  (the semantics of libcosim's fixed-step algorithm and of fmpy's SSP runner).

This module is the lifecycle of a run: the grid and the settings, the instances (instantiate, initialize,
reset, close), saved states, and the step loop that drives them. What is exchanged at each communication point
is the step plan (engine/plan.py: typed slots and calls), which the Python loop executes call by call and the C
loop (engine/native.py) runs for many steps at once, bit-identically; the rows go to the observers through
engine/rows.py.
"""

from __future__ import annotations

import logging
import math
import time
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any, Callable, Sequence

from ..errors import InputError, SimulationError, a_or_an, did_you_mean
from .fmu import FmuInstance
from .isolation import follow_plan, forget_plan, isolation_plan
from .limits import LimitChecker, resolve_limits
from .native import ALL_DONE, EXCHANGE_CALL, TEXT_CHANGED, NativeLoop
from .observers import MemoryObserver, Observer, RowCallback, observer_for
from .overrides import Resolved, parameter_value, resolve_overrides
from .plan import Call, CallKind, Layout, StepPlan
from .result import SimulationResult, status_of
from .rows import Rows
from .schedule import schedule
from .settings import ALGORITHMS, DEFAULT_STEP, DEFAULT_STOP_TIME, RunSettings
from .state import ComponentState, SavedState
from .system import System

log = logging.getLogger(__name__)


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
        self._checker: LimitChecker | None = None  # checker(), made at the first run
        needed: dict[str, list[str]] = {}
        for name in set(self.recorded) | {n for n, _, _ in self.limits}:
            comp, var = name.split(".", 1)
            needed.setdefault(comp, []).append(var)
        self.stages = schedule(system, needed)
        #: the slot of every output read at a communication point, by type (engine/plan.py)
        self.slot_layout = Layout(system, self.stages)
        self.instances: dict[str, FmuInstance] = {}
        #: the step plan over the instances (laid out by instantiate, before any step: typed as it is then)
        self.plan: StepPlan = None  # type: ignore[assignment]
        self._native: dict[bool, NativeLoop | None] = {}  # per algorithm (jacobi or not), built at the first run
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

    def sample_period_parameter_of(self, component: str) -> str | None:
        """The name of `component`'s parameter that is its sample period under these settings, or None.

        With `settings.sample_period_parameter` (e.g. 'Tc') a Real parameter of that name in seconds is a
        component's sample period; `settings.sample_periods` names it for a component whose parameter has another
        name ('Ts'), a Real parameter whose unit is s or none. Raises: InputError when a named one is not such a
        parameter of the component (or there is no such component)."""
        named = self.settings.sample_periods.get(component)
        models = self.system.models
        if named is None:
            name = self.settings.sample_period_parameter
            var = models[component].variables.get(name) if name and component in models else None
            ok = var is not None and var.causality == "parameter" and var.type == "Real" and var.unit == "s"
            return name if ok else None
        if component not in models:
            raise InputError(f"sample period of {component!r}: no such component{did_you_mean(component, models)}")
        variables = models[component].variables
        var = variables.get(named)
        if var is None or var.causality != "parameter" or var.type != "Real" or var.unit not in (None, "s"):
            what = f"no such variable{did_you_mean(named, variables)}" if var is None else (
                f"{a_or_an(var.causality)} {var.type}" + (f" in {var.unit}" if var.unit else ""))
            raise InputError(f"{component}.{named} is named as the sample period of {component}, but it is {what}: "
                             "it must be a Real parameter in seconds")
        return named

    def _check_sample_periods(self, overrides: dict[str, object]) -> None:
        """Refuse, before anything runs, a step that would skip a discrete component's samples: the
        communication step must be period / n for a whole n, for the period of each component that has one
        (`sample_period_parameter_of`)."""
        h = self.step
        source = "--step" if self.settings.step is not None else (
            f"baseStepSize of {self.system.origin}" if self.system.structure.step_size is not None
            else "default step")
        for comp in self.settings.sample_periods:
            self.sample_period_parameter_of(comp)  # a named one that does not exist is refused, always
        for comp in self.system.models:
            name = self.sample_period_parameter_of(comp)
            if name is None:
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

    @property
    def layout(self) -> list[str]:
        """The Real outputs read at each communication point, in propagation order."""
        return self.slot_layout.reals

    @property
    def int_layout(self) -> list[str]:
        """The Integer, Enumeration and Boolean outputs read, stage by stage."""
        return self.slot_layout.ints

    @property
    def str_layout(self) -> list[str]:
        """The String outputs read."""
        return self.slot_layout.texts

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
        """Lay out the step plan over the current instances (their call entries as they are now)."""
        self.plan = StepPlan(self.slot_layout, self.instances)
        self._native = {}
        self._plan_ready = True

    def _native_loop(self, jacobi: bool) -> NativeLoop | None:
        """The C step loop over this plan (engine/native.py), or None: switched off, no compiler, or an
        instance whose call entries were replaced in Python."""
        if not self.native_loop:
            return None
        if jacobi not in self._native:
            calls = self.plan.gets + self.plan.sets if jacobi else self.plan.calls
            self._native[jacobi] = NativeLoop.build(list(self.instances.values()), self.plan, calls)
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

        Raises:
            SimulationError: when no run ended on a communication point of the grid here, or an FMU cannot
                save its state.
        """
        if self._position is None or not self.instances or self._broken:
            raise SimulationError("no state to save: the instances did not end a run on a communication point")
        k, t = self._position
        components = {name: ComponentState(inst.model.md.guid, inst.model.name, inst.save_state(t))
                      for name, inst in self.instances.items()}
        return SavedState(self.system.structure.name or self.system.origin.name, t, self.start_time, self.step, k,
                          components, self.plan.outputs())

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

    # ---- the exchange ----------------------------------------------------------------------------
    def propagate(self, t: float, calls: list[Call] | None = None) -> None:
        """Execute the plan's calls (default: every stage in order: set inputs from the outputs read so far,
        then read the stage's outputs) at time t, in Python. Raises: FmuError for a failed call."""
        self.plan.exchange(t, calls)

    def _exchange(self, t: float) -> None:
        """Jacobi exchange: read every output first, then set every input from those values."""
        self.plan.exchange(t, self.plan.gets)
        self.plan.exchange(t, self.plan.sets)

    def _restore_instances(self, saved: SavedState) -> None:
        """After initialization: every FMU's saved state, and the outputs the master had read there."""
        for name, inst in self.instances.items():
            inst.restore_state(saved.components[name].data, saved.time)
        self.plan.restore_outputs(saved.outputs)

    def checker(self) -> LimitChecker:
        """The check of this run's rows (every number output read, and the limits); made once, as runs that go
        on a few steps at a time (run(go_on=True)) would otherwise pay for it at each one."""
        if self._checker is None:
            columns = self.slot_layout.numbers
            units = {name: self.system.variable(*name.split(".", 1)).unit for name in columns}
            self._checker = LimitChecker(columns, self.limits, units)
        return self._checker

    # ---- a run -------------------------------------------------------------------------------
    def _stop_of_run(self, stop_time: float | None, go_on: bool, parameters: dict[str, object] | None) -> float:
        """The stop time of one run, checked against where it starts; with `go_on`, that there is a run to go
        on from. Raises: InputError, SimulationError (see run())."""
        begin = self.start_time if self._resume is None else self._resume.time
        if go_on:
            if self._position is None or self._broken or not self.instances:
                raise SimulationError("nothing to go on from: no run ended on a communication point here")
            if parameters or self._resume is not None:
                raise InputError("a run that goes on takes its instances as they stand: no parameters or restored "
                                 "state (run without go_on)")
            begin = self._position[1]
        stop = self.stop_time if stop_time is None else stop_time
        if not (isinstance(stop, (int, float)) and math.isfinite(stop) and begin <= stop <= self.stop_time):
            raise InputError(f"the run's stop time {stop!r} s is not within [{begin:g}, {self.stop_time:g}] s")
        return float(stop)

    def run(self, parameters: dict[str, object] | None = None, *, output: Path | None = None,
            keep: bool | Sequence[str] = True,
            on_row: Callable[[float, list[float]], None] | None = None,
            progress: Callable[[float], None] | None = None, observers: tuple[Observer, ...] = (),
            after_initialize: Callable[["Simulation"], None] | None = None, check: bool = True,
            block_rows: int = 256, flush_seconds: float = 0.5, stop_time: float | None = None,
            go_on: bool = False) -> SimulationResult:
        """Initialise and run to the stop time.

        Parameters:
            parameters: 'Component.variable' -> value for this run, on top of the settings' overrides.
            output: results.csv to write as the run goes (a block at least every `flush_seconds`).
            keep: keep the rows in the result (`values`, a structured array); a sequence of recorded names
                keeps only those columns (and the time), e.g. what a long run's metrics read.
            on_row: called with (t, values) for every row, as blocks are handed over.
            progress: called with the time of the latest row (a few times a second of simulated time;
                it may raise KeyboardInterrupt to stop the run at that point).
            observers: further receivers of the rows (orchestrator.engine.observers.Observer).
            after_initialize: called once between initialization (or the point a run goes on from) and the
                first step.
            check: raise the run's SimulationError (with every row up to and including the faulty one
                handed over, and the result as `error.result`); False: return the result with its status.
            stop_time: end this run at this time [s] instead of the settings' stop time (not after it; at the
                start time the run only initializes), e.g. to go on from there with `go_on`.
            go_on: continue from the communication point where the last run ended, every instance as it stands:
                no reset, no initialization (values set on the instances in between count from there on). Its
                first row is the last run's last one.
        Returns: the SimulationResult.
        Raises: InputError for bad parameters or stop time (before anything runs); SimulationError (check=True)
            when an FMU fails or the run diverges, or for `go_on` with no run ended on the grid; KeyboardInterrupt
            after the rows computed so far are handed over.
        """
        stop = self._stop_of_run(stop_time, go_on, parameters)
        position = self._position if go_on else None  # (step index, time) to go on from
        self._apply_parameters(parameters)
        self.instantiate()
        if self._used and position is None:
            self.reset()
        self._used = True
        wall0 = time.perf_counter()
        t0, h = self.start_time, self.step
        resume, self._resume = self._resume, None
        self._position = None
        n_full = int(math.floor((stop - t0) / h + 1e-9))
        last = stop - (t0 + n_full * h)
        tail = last if last > 1e-9 * h else 0.0  # a shorter final step reaches the stop time exactly
        total = n_full + (1 if tail else 0)
        sinks: list[Observer] = []
        if output is not None:  # results.csv, or results.parquet with its provenance
            sinks.append(observer_for(Path(output), self.provenance if Path(output).suffix == ".parquet" else None))
        memory = None if keep is False else MemoryObserver(None if keep is True else list(keep))
        if memory is not None:
            sinks.append(memory)
        if on_row is not None:
            sinks.append(RowCallback(on_row))
        sinks.extend(observers)
        checker = self.checker()
        rows = Rows(sinks, checker, self.slot_layout, self.recorded, self.recorded_types, total // self.output_every + 1,
                    every=self.output_every, block_rows=block_rows, flush_seconds=flush_seconds, progress=progress)
        k = position[0] if position is not None else 0 if resume is None else resume.step_index
        error: SimulationError | None = None
        ended: list[tuple[str, float]] = []  # (component, time) of an FMU that ended the simulation
        try:
            try:
                if position is None:
                    self.initialize()
                if resume is not None:
                    self._restore_instances(resume)
                if after_initialize is not None:
                    after_initialize(self)
                jacobi = self.settings.algorithm == "jacobi"
                follow_plan(list(self.instances.values()), self.plan.gets + self.plan.sets if jacobi else self.plan.calls)
                try:
                    self._step_loop(rows, k, n_full, tail, stop, ended)
                finally:  # calls between runs (a run that goes on, a checkpoint) do not follow the step plan
                    forget_plan(self.instances.values())
                rows.drain()
            except BaseException:
                rows.drain()  # rows before an FMU failure or Ctrl-C; an earlier fault in them comes first
                raise
        except SimulationError as exc:
            error = exc
            self._broken = True  # the instances may be in an error state
        except BaseException:
            self._broken = True
            rows.close()
            raise
        rows.close()
        terminated = ended[0] if ended else None
        final_time = rows.last_time if rows.last_time is not None else t0
        result = SimulationResult(
            values=memory.structured() if memory is not None else None,
            columns=list(self.recorded), rows=rows.count, final_time=final_time,
            wall_seconds=time.perf_counter() - wall0, status=status_of(error), error=error,
            settings={**self.settings.describe(), "start_time": t0, "stop_time": stop, "step": h,
                      "terminated_by": None if terminated is None else {"component": terminated[0], "time": terminated[1]},
                      "overrides": dict(self._base_overrides, **(parameters or {}))},
            stages=self.stages, csv=None if output is None else Path(output), metrics_function=self.metrics_function)
        if error is not None:
            log.debug("run stopped: %s", error.describe())
            if check:
                error.result = result
                raise error
        return result

    def _apply_parameters(self, parameters: dict[str, object] | None) -> None:
        """This run's overrides: the settings' with `parameters` on top. Raises: InputError (nothing runs)."""
        if parameters:
            merged = {**self._base_overrides, **parameters}
            self.overrides = resolve_overrides(self.system, merged, "parameters")
            self._check_sample_periods(merged)
            self._overrides_are_base = False
        elif not self._overrides_are_base:
            self.overrides = resolve_overrides(self.system, self._base_overrides)
            self._overrides_are_base = True

    def _step_loop(self, rows: Rows, k: int, n_full: int, tail: float, stop: float,
                   ended: list[tuple[str, float]]) -> None:
        """Step the initialized instances from step index k to the run's stop time `stop`: n_full full steps
        (from the start time), then `tail` (a shorter last step, or 0), every row into `rows`. Runs of full steps go to the C loop where it
        applies; the Python loop makes the rest and handles every status the C loop stopped at.

        An FMU that asks to end the simulation (fmi2Terminated) ends the loop after the others finished that
        step, with (component, time) appended to `ended`. Raises: SimulationError (FmuError) for a failed call.
        """
        plan, t0, h = self.plan, self.start_time, self.step
        total = n_full + (1 if tail else 0)
        jacobi = self.settings.algorithm == "jacobi"
        step_fns = [(inst.do_step_fn, inst.c, inst) for inst in self.instances.values()]
        native = self._native_loop(jacobi)
        exchange = self._exchange if jacobi else self.propagate
        texts = bool(self.slot_layout.texts)
        t = t0 + k * h  # the grid of the first run, so that a resumed run is bit-identical to one that went on
        row_written = False  # the row of step k is in the block already (the C loop wrote it)
        while True:
            if not row_written:
                rows.add(k, t, plan)
            row_written = False
            if rows.due(k):
                rows.drain()
            if k >= total:
                self._position = (k, t) if k <= n_full else None  # a final shorter step is off the grid
                return
            first, first_status = 0, None  # the doStep to go on from, and what it returned in C
            if native is not None and k < n_full:
                # full steps up to the block's end or the next flush check (k a multiple of 64), in C
                count = min(n_full - k, rows.room, 64 - (k & 63))
                outcome = native.run(rows.block, rows.pending, k, count, t0, h)
                where, steps = outcome.where, outcome.steps
                if where == TEXT_CHANGED:  # the last step changed a text: its row has the new one
                    rows.added(k + 1, steps - 1, plan)
                    k += steps
                    t = t0 + k * h
                    plan.adopt_texts(t)
                    rows.added(k, 1, plan)
                    row_written = True
                    continue
                rows.added(k + 1, steps, plan)
                k += steps
                t = t0 + k * h
                if where == ALL_DONE:
                    row_written = True
                    continue
                if where == EXCHANGE_CALL:  # an exchange call, at the end of step k
                    k += 1
                    t = t0 + k * h
                    if texts:
                        plan.adopt_texts(t)  # raises the FMU's error for an FMI 3.0 text that is not UTF-8
                    call = native.calls[outcome.index]
                    raise call.instance.fail(CallKind(call.kind).fmi_name, outcome.status, t)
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
                    stopped = inst.termination_requested(t) if status == 2 else None
                    if stopped is None:
                        raise inst.fail("fmi2DoStep", status, t)
                    if not ended:
                        ended.append((inst.name, stopped))
            k += 1
            t = t0 + k * h if k <= n_full else stop
            if ended:  # an FMU asked to end the simulation: the others finished the step
                t = ended[0][1]
                exchange(t)
                rows.add(k, t, plan)
                log.info("t = %g s: %s asked to end the simulation (fmi2Terminated)", t, ended[0][0])
                return
            exchange(t)
