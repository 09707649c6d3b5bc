"""The master algorithm: initialise the FMUs per FMI 2.0 and step them on a fixed communication grid.

Algorithms
* ``ordered`` (default): at every communication point the outputs are propagated to the inputs in
  the topological order of the direct-feedthrough graph (from the FMUs' declared output
  dependencies), then every FMU steps. A controller with direct feedthrough therefore acts on the
  plant state of the same instant: the discrete-time loop of SPEC §9, with no added delay.
* ``jacobi``: every FMU steps on the inputs of the previous point, then all outputs are exchanged
  (the semantics of libcosim's fixed-step algorithm and of fmpy's SSP runner).

The step loop is the hot path: all output values live in one ctypes buffer that getReal writes
into directly, value references are preallocated, and a row of results is one slice of it.
"""

from __future__ import annotations

import ctypes
import math
import sys
import time
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from .errors import InputError, QuadcosimError, SimulationError, a_or_an, did_you_mean
from .fmu import FmuInstance, FmuVariable
from .recorder import BACKGROUND_MIN_ROWS, Clock, CsvRecorder
from .system import BoundSystem, Stage, schedule

ALGORITHMS = ("ordered", "jacobi")
DEFAULT_STOP_TIME = 10.0
DEFAULT_STEP = 1e-3

#: Flight limits checked on any component output of these names (a diverging flight stops the run).
DEFAULT_LIMITS: dict[str, tuple[float, float]] = {
    "*.phi": (-math.pi / 2, math.pi / 2),
    "*.theta": (-math.pi / 2, math.pi / 2),
    "*.x": (-1e3, 1e3),
    "*.y": (-1e3, 1e3),
    "*.z": (-1e3, 1e3),
}


@dataclass
class RunSettings:
    """What a run does beyond the system file; None means 'from the .ssd's DefaultExperiment'."""

    start_time: float | None = None
    stop_time: float | None = None
    step: float | None = None
    algorithm: str = "ordered"
    #: 'Component.variable' -> value (a start value or parameter, applied after the .ssv values)
    overrides: dict[str, object] = field(default_factory=dict)
    #: patterns of the outputs to record ('Plant.*', 'AttitudeController.u2'); None = every output
    record: list[str] | None = None
    #: 'pattern' -> (min, max) of outputs that end the run when left; None = DEFAULT_LIMITS
    limits: dict[str, tuple[float, float]] | None = None
    progress: bool = False


@dataclass
class RunResult:
    csv: Path | None
    columns: list[str]
    rows: int
    final_time: float
    wall_seconds: float
    algorithm: str
    step: float
    stop_time: float
    stages: list[Stage]
    data: dict[str, np.ndarray] | None = None  # the recorded rows, with run(keep=True)


def parse_value(var: FmuVariable, text: object, what: str) -> object:
    """A value for an FMU variable from a command-line or sweep literal, with a clear type error."""
    if var.type == "Real":
        try:
            value = float(text)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise InputError(f"{what}: {text!r} is not a number ({var.name} is Real)") from None
        if not math.isfinite(value):
            raise InputError(f"{what}: {text!r} is not a finite number")
        return value
    if var.type in ("Integer", "Enumeration"):
        if isinstance(text, bool):
            return int(text)
        try:
            number = float(text)  # type: ignore[arg-type]
            if number != int(number):
                raise ValueError
            return int(number)
        except (TypeError, ValueError):
            raise InputError(f"{what}: {text!r} is not an integer ({var.name} is Integer)") from None
    if var.type == "Boolean":
        if isinstance(text, bool):
            return text
        literal = str(text).strip().lower()
        if literal in ("1", "true", "yes", "on"):
            return True
        if literal in ("0", "false", "no", "off"):
            return False
        raise InputError(f"{what}: {text!r} is not a Boolean (use true or false)")
    return str(text)


class CoSimulation:
    """Instances of a bound system plus the precomputed plan of the step loop."""

    def __init__(self, bound: BoundSystem, settings: RunSettings | None = None) -> None:
        self.bound = bound
        self.settings = settings = settings or RunSettings()
        structure = bound.structure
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

        self.overrides = self._resolve_overrides(settings.overrides)
        self._check_sample_periods()
        self.recorded = self._resolve_record(settings.record)
        limits = DEFAULT_LIMITS if settings.limits is None else settings.limits
        self.limits = [(name, lo, hi) for name in self._all_outputs() for pattern, (lo, hi) in limits.items()
                       if fnmatchcase(name, pattern)]
        needed: dict[str, list[str]] = {}
        for name in set(self.recorded) | {n for n, _, _ in self.limits}:
            comp, var = name.split(".", 1)
            needed.setdefault(comp, []).append(var)
        self.stages = schedule(bound, needed)
        self.instances: dict[str, FmuInstance] = {}
        self._plan_ready = False

    # ---- names -------------------------------------------------------------------------------
    def _all_outputs(self) -> list[str]:
        return [f"{c}.{v}" for c in self.bound.components for v in self.bound.outputs(c)]

    def _split(self, name: str, what: str) -> tuple[str, FmuVariable]:
        comp, sep, var = name.partition(".")
        if not sep or not var:
            raise InputError(f"{what}: {name!r} must be 'Component.variable'")
        if comp not in self.bound.components:
            raise InputError(f"{what}: no component {comp!r}{did_you_mean(comp, self.bound.components)}")
        model = self.bound.models[comp]
        if var not in model.variables:
            raise InputError(f"{what}: component {comp!r} ({model.path.name}) has no variable {var!r}"
                             f"{did_you_mean(var, model.variables)}")
        return comp, model.variables[var]

    def set_overrides(self, overrides: dict[str, object], what: str = "--set") -> None:
        """Replace the overrides applied by the next initialize() (e.g. the next case of a sweep, after reset());
        `what` names their origin in error messages."""
        self.overrides = self._resolve_overrides(overrides, what)

    def _resolve_overrides(self, overrides: dict[str, object],
                           what: str = "--set") -> dict[str, list[tuple[FmuVariable, object]]]:
        resolved: dict[str, list[tuple[FmuVariable, object]]] = {}
        for name, raw in overrides.items():
            comp, var = self._split(name, what)
            if var.causality not in ("parameter", "input"):
                raise InputError(f"{what}: {name} is {a_or_an(var.causality)}; only parameters and inputs take values")
            resolved.setdefault(comp, []).append((var, parse_value(var, raw, f"{what} {name}")))
        return resolved

    def _check_sample_periods(self) -> None:
        """Refuse, before anything runs, a step that would skip a discrete controller's samples.

        A Real parameter `Tc` in seconds is a component's sample period (the convention of the project's
        sampled blocks); the communication step must be Tc / n for a whole n."""
        h = self.step
        source = "--step" if self.settings.step is not None else (
            f"baseStepSize of {self.bound.structure.origin}" if self.bound.structure.step_size is not None
            else "default step")
        for comp, model in self.bound.models.items():
            var = model.variables.get("Tc")
            if var is None or var.causality != "parameter" or var.type != "Real" or var.unit != "s":
                continue
            value: object = var.start
            for p in self.bound.components[comp].parameters:
                if p.name == "Tc":
                    value = p.value
            for v, override in self.overrides.get(comp, ()):
                if v.name == "Tc":
                    value = override
            try:
                Tc = float(value)  # type: ignore[arg-type]
            except (TypeError, ValueError):
                continue
            if not (math.isfinite(Tc) and Tc > 0.0):
                continue  # the FMU refuses it with its own message
            n = Tc / h
            if n < 1.0 - 1e-9 or abs(n - round(n)) > 1e-6 * max(1.0, n):
                raise InputError(
                    f"the communication step {h:g} s ({source}) does not fit {comp}.Tc = {Tc:g} s, the sample "
                    f"period of {comp}: use a step of Tc/n, e.g. {Tc:g} s or {Tc / 2:g} s, or set {comp}.Tc")

    def _resolve_record(self, patterns: list[str] | None) -> list[str]:
        outputs = self._all_outputs()
        if patterns is None:
            return outputs
        chosen: list[str] = []
        for pattern in patterns:
            matches = [o for o in outputs if fnmatchcase(o, pattern)]
            if not matches:
                raise InputError(f"--record: no output matches {pattern!r}{did_you_mean(pattern, outputs)}")
            chosen.extend(m for m in matches if m not in chosen)
        real = {f"{c}.{v.name}" for c, m in self.bound.models.items() for v in m.variables.values()
                if v.causality == "output" and v.type == "Real"}
        return [o for o in chosen if o in real]

    # ---- lifecycle ---------------------------------------------------------------------------
    def instantiate(self) -> None:
        for name in self.bound.components:
            if name not in self.instances:
                self.instances[name] = FmuInstance(self.bound.models[name], name)
        if not self._plan_ready:
            self._compile()

    def _compile(self) -> None:
        """Lay every read output out in one buffer and precompute the set/get calls of each stage."""
        def is_real(comp: str, var: str) -> bool:
            return self.bound.models[comp].variables[var].type == "Real"

        layout: list[str] = []  # Real outputs only; others are read where an Integer/Boolean input needs them
        for stage in self.stages:
            layout.extend(f"{stage.component}.{o}" for o in stage.outputs if is_real(stage.component, o))
        self.layout = layout
        self.slot = {name: i for i, name in enumerate(layout)}
        n = len(layout)
        self.values = (ctypes.c_double * max(n, 1))()
        self.value_refs = (ctypes.c_uint * max(n, 1))()
        for i, name in enumerate(layout):
            comp, var = name.split(".", 1)
            self.value_refs[i] = self.bound.models[comp].variables[var].vr
        size_d, size_u = ctypes.sizeof(ctypes.c_double), ctypes.sizeof(ctypes.c_uint)
        self.plan: list[tuple] = []
        self._keep: list = []  # the ctypes buffers whose addresses the plan passes
        pos = 0
        for stage in self.stages:
            inst = self.instances[stage.component]
            if stage.inputs:
                real = [c for c in stage.inputs if self.bound.variable(c.end_element, c.end_connector).type == "Real"]
                other = [c for c in stage.inputs if c not in real]
                if real:
                    vrs = (ctypes.c_uint * len(real))(*[self.bound.variable(c.end_element, c.end_connector).vr for c in real])
                    buf = (ctypes.c_double * len(real))()
                    sources = np.array([self.slot[c.start] for c in real], dtype=np.intp)
                    convs = [self.bound.conversions[c] for c in real]
                    scaled = None
                    if not all(cv.identity for cv in convs):  # unit conversion or LinearTransformation
                        scaled = (np.array([cv.factor for cv in convs]), np.array([cv.offset for cv in convs]))
                    buf_np = np.frombuffer(buf, dtype=np.float64)
                    self._keep += [vrs, buf]
                    self.plan.append((0, inst, inst.set_real_fn, ctypes.addressof(vrs), len(real),
                                      ctypes.addressof(buf), buf_np, sources, scaled, stage))
                for c in other:  # Integer/Boolean connections: rare, take the slow path
                    self.plan.append((2, inst, c, None, 0, None, None, None, None, stage))
            count = sum(1 for o in stage.outputs if is_real(stage.component, o))
            if count:
                # views into the shared buffers: getReal writes straight into the row of values
                vr_view = (ctypes.c_uint * count).from_buffer(self.value_refs, pos * size_u)
                value_view = (ctypes.c_double * count).from_buffer(self.values, pos * size_d)
                self._keep += [vr_view, value_view]
                self.plan.append((1, inst, inst.get_real_fn, ctypes.addressof(vr_view), count,
                                  ctypes.addressof(value_view), None, None, None, stage))
                pos += count
        self.values_np = np.frombuffer(self.values, dtype=np.float64)
        self._gets = [p for p in self.plan if p[0] == 1]
        self._sets = [p for p in self.plan if p[0] != 1]
        self._plan_ready = True

    def initialize(self) -> None:
        """Start values and parameters, initialization mode, initial outputs propagated in order."""
        t0, stop = self.start_time, self.stop_time
        for comp, inst in self.instances.items():
            for p in self.bound.components[comp].parameters:
                inst.set_value(self.bound.models[comp].variables[p.name], p.value, t0)
            for var, value in self.overrides.get(comp, ()):
                inst.set_value(var, value, t0)
            inst.setup_experiment(t0, stop)
        for inst in self.instances.values():
            inst.enter_initialization_mode(t0)
        self.propagate(t0)
        for inst in self.instances.values():
            inst.exit_initialization_mode(t0)

    def reset(self) -> None:
        """fmi2Reset every instance (back to the instantiated state); call initialize() next."""
        for inst in self.instances.values():
            inst.reset()

    def close(self) -> None:
        for inst in self.instances.values():
            inst.terminate()
            inst.free()
        self.instances.clear()

    def __enter__(self) -> "CoSimulation":
        self.instantiate()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- hot path ----------------------------------------------------------------------------
    def propagate(self, t: float, plan: list[tuple] | None = None) -> None:
        """Execute every stage: set inputs from the outputs read so far, then read the stage's outputs."""
        values = self.values_np
        take = values.take
        for kind, inst, fn, vrs, n, buf, buf_np, sources, scaled, stage in (self.plan if plan is None else plan):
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
            else:
                c = fn
                src = self.instances[c.start_element]
                value = src.get_value(self.bound.variable(c.start_element, c.start_connector), t)
                inst.set_value(self.bound.variable(c.end_element, c.end_connector), value, t)

    def _exchange(self, t: float) -> None:
        """Jacobi exchange: read every output first, then set every input from those values."""
        self.propagate(t, self._gets)
        self.propagate(t, self._sets)

    # ---- results: blocks of rows, checked and handed to the sinks in one go ----------------------
    def _block_checker(self):
        """(first_fault(rows) -> (row index, SimulationError) or None) over a block of full rows."""
        slot = {name: 1 + i for i, name in enumerate(self.layout)}  # column 0 is time
        rec_cols = np.array([slot[n] for n in self.recorded], dtype=np.intp)
        limits = [(slot[name], lo, hi, name) for name, lo, hi in self.limits]

        def first_fault(rows: np.ndarray):
            faults = []
            bad = ~np.isfinite(rows[:, 1:])
            if bad.any():  # the first non-finite output in propagation order: the source, not what it fed
                r = int(np.argmax(bad.any(axis=1)))
                faults.append((r, self.layout[int(np.argmax(bad[r]))], None))
            for col, lo, hi, name in limits:
                v = rows[:, col]
                out = ~((v >= lo) & (v <= hi))
                if out.any():
                    faults.append((int(np.argmax(out)), name, (lo, hi)))
            if not faults:
                return None
            r, name, bounds = min(faults, key=lambda f: (f[0], f[2] is not None))
            v = float(rows[r, slot[name]])
            comp, var = name.split(".", 1)
            t = float(rows[r, 0])
            if bounds is None or not math.isfinite(v):
                return r, SimulationError(f"is {v} (not finite)", component=comp, variable=var, time=t)
            unit = self.bound.models[comp].variables[var].unit or ""
            degrees = f" = {math.degrees(v):.4g} deg" if unit == "rad" else ""
            return r, SimulationError(f"left its limits [{bounds[0]:g}, {bounds[1]:g}] {unit} with {v:.6g} {unit}"
                                      f"{degrees} (diverging flight; see --limit)", component=comp, variable=var,
                                      time=t)

        return first_fault, rec_cols

    def run(self, csv_path: Path | None = None, *, on_row: Callable[[float, list[float]], None] | None = None,
            progress: Callable[[float], None] | None = None, keep: bool = False,
            block_rows: int = 256, flush_seconds: float = 0.5,
            after_initialize: Callable[["CoSimulation"], None] | None = None) -> RunResult:
        """Initialise and run to the stop time.

        Rows go to `csv_path` as they are computed (a block at least every `flush_seconds`), to
        `on_row(t, values)` (called as blocks are handed over), and with `keep` into RunResult.data.
        `after_initialize(sim)` runs once between initialization and the first step. A fault (an FMU status, a
        non-finite output, a flight out of its limits) raises SimulationError after every row up to
        and including the faulty one has been written.
        """
        self.instantiate()
        wall0 = time.perf_counter()
        t0, h, stop = self.start_time, self.step, self.stop_time
        n_full = int(math.floor((stop - t0) / h + 1e-9))
        last = stop - (t0 + n_full * h)
        tail = last if last > 1e-9 * h else 0.0  # a shorter final step reaches the stop time exactly
        total = n_full + (1 if tail else 0)
        recorder = None
        if csv_path is not None:
            recorder = CsvRecorder(csv_path, self.recorded, background=total >= BACKGROUND_MIN_ROWS)
        first_fault, rec_cols = self._block_checker()
        out_cols = np.r_[0, rec_cols]  # time, then the recorded outputs
        kept: list[np.ndarray] = []
        block = np.empty((block_rows, 1 + len(self.layout)))
        values = np.frombuffer(self.values, dtype=np.float64, count=len(self.layout))
        clock = Clock(flush_seconds)
        state = {"rows": 0}

        def drain(n: int) -> None:
            """Check, write and hand over the first n rows of the block; raise at the first fault."""
            if n == 0:
                return
            pending[0] = 0  # these rows are handled once, even if handling them raises
            rows = block[:n]
            fault = first_fault(rows)
            if fault is not None:
                rows = rows[:fault[0] + 1]
            out = rows[:, out_cols]
            if recorder is not None:
                recorder.write_block(out)
            if keep:
                kept.append(out.copy())
            if on_row is not None:
                for r in out.tolist():
                    on_row(r[0], r[1:])
            state["rows"] += len(out)
            if fault is not None:
                raise fault[1]

        jacobi = self.settings.algorithm == "jacobi"
        step_fns = [(inst.do_step_fn, inst.c, inst) for inst in self.instances.values()]
        exchange = self._exchange if jacobi else self.propagate
        t = t0
        k = 0
        pending = [0]  # rows filled in the block and not yet drained
        try:
            try:
                self.initialize()
                if after_initialize is not None:
                    after_initialize(self)
                while True:
                    i = pending[0]
                    block[i, 0] = t
                    block[i, 1:] = values
                    pending[0] = i = i + 1
                    if i == block_rows or ((k & 63) == 0 and clock.due()):
                        drain(i)
                    if k >= total:
                        break
                    dt = h if k < n_full else tail
                    for fn, c, inst in step_fns:
                        try:
                            status = fn(c, t, dt, 1)
                        except Exception as error:
                            raise inst.python_error("fmi2DoStep", error, t) from None
                        if status > 1:
                            raise inst.fail("fmi2DoStep", status, t)
                    k += 1
                    t = t0 + k * h if k <= n_full else stop
                    exchange(t)
                    if progress is not None and (k & 511) == 0:
                        progress(t)
                drain(pending[0])
            except BaseException:
                drain(pending[0])  # rows before an FMU failure or Ctrl-C; an earlier fault in them comes first
                raise
        finally:
            if recorder is not None:
                recorder.close()
        data = None
        if keep:
            rows = np.concatenate(kept) if kept else np.empty((0, 1 + len(self.recorded)))
            data = {"time": rows[:, 0]}
            data.update({name: rows[:, 1 + j] for j, name in enumerate(self.recorded)})
        return RunResult(csv_path, list(self.recorded), state["rows"], t, time.perf_counter() - wall0,
                         self.settings.algorithm, h, stop, self.stages, data)


class Progress:
    """A one-line progress report on stderr (a bar on a terminal, a line per 10 % otherwise)."""

    def __init__(self, start: float, stop: float, label: str, stream=None) -> None:
        self.start, self.stop, self.label = start, stop, label
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.wall0 = time.perf_counter()
        self.last_print = 0.0
        self.last_decile = -1

    def __call__(self, t: float) -> None:
        now = time.perf_counter()
        frac = min(1.0, (t - self.start) / (self.stop - self.start))
        if self.tty:
            if now - self.last_print < 0.2 and frac < 1.0:
                return
            self.last_print = now
            elapsed = now - self.wall0
            eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
            bar = "#" * int(30 * frac)
            self.stream.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}%  t = {t:7.3f} s  "
                              f"{elapsed:5.1f} s elapsed, ~{eta:4.0f} s left ")
            self.stream.flush()
        else:
            decile = int(10 * frac)
            if decile > self.last_decile:
                self.last_decile = decile
                self.stream.write(f"{self.label}: {100 * frac:3.0f}% (t = {t:.3f} s, "
                                  f"{now - self.wall0:.1f} s elapsed)\n")
                self.stream.flush()

    def done(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def run_file(path: Path, settings: RunSettings, csv_path: Path | None, *,
             progress_label: str | None = None) -> RunResult:
    """Load, run and close: the whole job of `quadcosim run` minus reporting."""
    from .system import load

    with load(path) as bound:
        sim = CoSimulation(bound, settings)
        meter = Progress(sim.start_time, sim.stop_time, progress_label) if progress_label else None
        try:
            sim.instantiate()
            return sim.run(csv_path, progress=meter)
        finally:
            if meter is not None:
                meter.done()
            sim.close()


def expand_shortcuts(bound: BoundSystem, shortcuts: dict[str, object]) -> dict[str, object]:
    """'variable' -> value for every component that has a parameter of that name (e.g. switching, width)."""
    overrides: dict[str, object] = {}
    for var, value in shortcuts.items():
        owners = [c for c, m in bound.models.items() if var in m.variables and m.variables[var].causality == "parameter"]
        if not owners:
            raise InputError(f"no component of {bound.structure.origin} has a parameter {var!r}")
        for c in owners:
            overrides[f"{c}.{var}"] = value
    return overrides


__all__ = ["CoSimulation", "RunSettings", "RunResult", "run_file", "QuadcosimError", "expand_shortcuts"]
