"""Our .ssd/.ssp on the Open Simulation Platform's libcosim (libcosimpy).

libcosim loads the file with its own SSP parser (component-level .ssv bindings, the OSP step-size
annotation) and steps it with its fixed-step algorithm, which is Jacobi-type: every FMU steps on the
values of the previous communication point. Its initialization propagates the initial outputs (N passes
in initialization mode), as ours does. Time is counted in whole nanoseconds.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy._internal import get_last_error_message, libcosimc

from ..errors import InputError, SimulationError, SspError
from ..workfolder import WorkFolder
from .common import EnginePlan, Rows, refuse_set_enumerations, without_enumeration_parameters

_LIBCOSIM_CHUNK = 500  # steps per libcosim call; rows are read and written after each chunk
#: what libcosim's time-series observer records: the C function and the sample type, per FMI type
_SAMPLES: dict[str, tuple[str, type[ctypes.c_double] | type[ctypes.c_int]]] = {
    "Real": ("cosim_observer_slave_get_real_samples", ctypes.c_double),
    "Integer": ("cosim_observer_slave_get_integer_samples", ctypes.c_int),
    "Enumeration": ("cosim_observer_slave_get_integer_samples", ctypes.c_int)}


class _ObserverGap(Exception):
    """libcosim's observer does not hold the samples asked for."""


def run(plan: EnginePlan, rows: Rows) -> list[str]:
    """Run the plan on libcosim, handing its rows to `rows`; returns the notes on how libcosim differs.

    libcosim 0.11 leaves FMI 2.0 Enumeration variables out of the model ("not supported, ... will be ignored")
    and aborts the process on an ssv:Enumeration: a system whose parameter sets have one runs from a copy
    without them, when each is the FMU's start value (else InputError: libcosim would not apply it)."""
    refuse(plan)
    if not any(type_ == "Enumeration" for items in plan.parameters.values() for _, type_, _ in items):
        return _run(plan, rows, plan.path)
    with WorkFolder("libcosim") as work:
        return _run(plan, rows, without_enumeration_parameters(plan.path, work.path))


def refuse(plan: EnginePlan) -> None:
    """Raise InputError for what libcosim cannot run as written (before any row is written): ssc:Enumeration
    connectors, unit conversions, a step that is not whole nanoseconds, an Enumeration set to another value
    than the FMU's start."""
    if "Enumeration" in plan.connector_types:  # libcosim 0.11's SSP parser aborts the process on them
        raise InputError(f"{plan.path}: libcosim cannot read ssc:Enumeration connectors (its SSP parser stops the "
                         "process); use --engine quadcosim, or declare them as ssc:Integer for libcosim")
    if plan.unit_scaled:
        raise InputError(f"{plan.path}: libcosim applies LinearTransformations but no unit conversion; connection "
                         f"{plan.unit_scaled[0]} needs one (use --engine quadcosim, or make the units equal)")
    step_ns = round(plan.step * 1e9)
    if step_ns <= 0 or abs(step_ns * 1e-9 - plan.step) > 1e-12 * plan.step:
        raise InputError(f"libcosim counts time in whole nanoseconds: a step of {plan.step!r} s is not one")
    refuse_set_enumerations(plan, "libcosim")


def _run(plan: EnginePlan, rows: Rows, source: Path) -> list[str]:
    step_ns = round(plan.step * 1e9)
    log_output_level(CosimLogLevel.WARNING)  # libcosim logs every FMU load at INFO level on stdout
    try:  # without --step, libcosim takes the step from the file's osp:FixedStepAlgorithm annotation
        execution = CosimExecution.from_ssp_file(str(source.resolve()),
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
            if name in plan.enumerations.get(comp, {}):
                continue  # libcosim has no such variable; refuse_set_enumerations saw that it is the start value
            index = slaves[comp]
            vr = references[(index, name)]
            setter = {"Real": execution.real_initial_value, "Integer": execution.integer_initial_value,
                      "Boolean": execution.boolean_initial_value}.get(type_)
            if setter is None or not setter(index, vr, value):
                raise InputError(f"--set {comp}.{name}: libcosim refused the value {value!r} "
                                 f"({get_last_error_message()})")

    observer = CosimObserver.create_time_series(buffer_size=2 * _LIBCOSIM_CHUNK + 2)
    execution.add_observer(observer)
    observed = []
    for name, type_ in zip(plan.observed, plan.observed_types):
        if type_ not in _SAMPLES:
            raise InputError(f"{plan.path}: libcosim's observer records Real and Integer values only; {name} is "
                             f"{type_} (leave it out with --record, or use --engine quadcosim)")
        comp, var = name.split(".", 1)
        index = slaves[comp]
        vr = references[(index, var)]
        kind = CosimVariableType.REAL if type_ == "Real" else CosimVariableType.INTEGER
        observer.start_time_series(index, vr, kind)
        observed.append((index, vr, type_))

    # libcosimpy's own sample reader drops the sample of step 0 (it counts step numbers equal to 0 as
    # empty slots), so the C functions are called directly.
    readers = {}
    for type_, (function, ctype) in _SAMPLES.items():
        read = libcosimc()[function]
        read.restype = ctypes.c_int64
        read.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint32, ctypes.c_int64, ctypes.c_size_t,
                         ctypes.POINTER(ctype), ctypes.POINTER(ctypes.c_int64), ctypes.POINTER(ctypes.c_int64)]
        readers[type_] = read
    observer_ptr = ctypes.cast(observer.ptr(), ctypes.c_void_p)
    size = 2 * _LIBCOSIM_CHUNK + 2
    values = [(_SAMPLES[type_][1] * size)() for _, _, type_ in observed]
    step_numbers = (ctypes.c_int64 * size)()
    times_ns = (ctypes.c_int64 * size)()

    def write_rows(first: int, last: int) -> float:
        """Rows of steps first..last from the observer; returns the time of the last one."""
        count = last - first + 1
        for (index, vr, type_), buf in zip(observed, values):
            got = readers[type_](observer_ptr, index, vr, first, count, buf, step_numbers, times_ns)
            if got != count or step_numbers[0] != first:
                raise _ObserverGap(f"libcosim's observer returned {got} samples from step {step_numbers[0]} "
                                   f"where {count} from step {first} were expected")
        if first == 0 and last >= 1 and times_ns[1] - times_ns[0] != step_ns:
            raise SimulationError(f"libcosim stepped {(times_ns[1] - times_ns[0]) * 1e-9!r} s, not the file's "
                                  f"{plan.step!r} s")
        times = np.array(times_ns[:count], dtype=np.float64) / 1e9
        rows.write(times, np.column_stack([np.ctypeslib.as_array(buf)[:count].astype(np.float64) for buf in values]))
        return float(times[-1])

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
    return notes


