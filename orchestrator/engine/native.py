"""The master's step loop in C (stepper.c), compiled on first use and cached.

The Python loop (`StepPlan.exchange`, driven by `Simulation.run`) makes one ctypes call per FMI call and one
numpy call per input gather, about 0.7 us each before the FMU does anything; `NativeLoop` hands runs of full
communication steps to `run_steps` in stepper.c, which makes the same calls of the same plan (engine/plan.py)
in the same order on the same typed slots and writes the same rows: every type the master carries (Real,
Integer, Enumeration, Boolean, String; FMI 3.0's Float64, Int32, Boolean, String), FMI 2.0 and 3.0 binaries
mixed, called through their C functions. Results are bit-identical to the Python loop's (tested). Only an
instance whose entry points a caller replaced in Python keeps the Python loop.

The library is compiled with the C compiler ($CC, else cc, else gcc) into
`<user cache>/quadcosim/native/<hash>/` (the hash covers the source, the compiler command and the
platform), with no temporary file outside that folder. Without a compiler, or with QUADCOSIM_NATIVE_LOOP=0
in the environment, the Python loop runs; the reason is logged once.
"""

from __future__ import annotations

import ctypes
import logging
import os
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

from .ccompile import build_cached, c_compiler
from .fmu import FMI3_CALLS, FmuInstance
from .plan import CallKind, StepPlan

log = logging.getLogger(__name__)

SOURCE = Path(__file__).with_name("stepper.c")
#: "0" in the environment: every run uses the Python loop
VARIABLE = "QUADCOSIM_NATIVE_LOOP"
#: the call kinds are the plan's (plan.CallKind), defined for stepper.c at compile time
_FLAGS = ("-std=c11", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-pipe",
          *(f"-DKIND_{kind.name}={int(kind)}" for kind in CallKind))

_library: Any = None  # the loaded library, False once it cannot be had


class _Call(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_int), ("fmi_version", ctypes.c_int), ("fn", ctypes.c_void_p),
                ("instance", ctypes.c_void_p), ("vr", ctypes.c_void_p), ("n", ctypes.c_size_t),
                ("buf", ctypes.c_void_p), ("sources", ctypes.c_void_p), ("factor", ctypes.c_void_p),
                ("offset", ctypes.c_void_p), ("first", ctypes.c_size_t), ("booleans", ctypes.c_void_p),
                ("wide", ctypes.c_void_p), ("fn64", ctypes.c_void_p), ("wide_buf", ctypes.c_void_p)]


class _Step(ctypes.Structure):
    _fields_ = [("fmi_version", ctypes.c_int), ("fn", ctypes.c_void_p), ("instance", ctypes.c_void_p),
                ("flags", ctypes.c_void_p), ("last_successful_time", ctypes.c_void_p)]


class _Plan(ctypes.Structure):
    _fields_ = [("steps", ctypes.c_void_p), ("n_steps", ctypes.c_int), ("calls", ctypes.c_void_p),
                ("n_calls", ctypes.c_int), ("reals", ctypes.c_void_p), ("n_reals", ctypes.c_size_t),
                ("ints", ctypes.c_void_p), ("n_ints", ctypes.c_size_t), ("texts", ctypes.c_void_p),
                ("copies", ctypes.c_void_p), ("capacity", ctypes.c_void_p), ("n_texts", ctypes.c_size_t)]


#: Outcome.where
ALL_DONE, DO_STEP, EXCHANGE_CALL, TEXT_CHANGED = 0, 1, 2, 3
#: Outcome.status of a get of FMI 3.0 texts that returned bytes that are not UTF-8
TEXT_NOT_UTF8 = -1


class Outcome(ctypes.Structure):
    """Where run_steps stopped: `where` ALL_DONE, DO_STEP (the doStep of instance `index`), EXCHANGE_CALL (the
    call `index` of the exchange, which returned `status`) or TEXT_CHANGED (the last step changed a String
    slot), after `steps` complete steps (rows written)."""

    _fields_ = [("where", ctypes.c_int), ("index", ctypes.c_int), ("status", ctypes.c_int), ("steps", ctypes.c_long)]


def _build(compiler: list[str]) -> Path:
    """The compiled library for this source and compiler, compiled now if it is not in the cache."""
    return build_cached(compiler, [SOURCE], "stepper.so", _FLAGS)


def library() -> Any:
    """The loaded stepper library, or None (logged once) when it cannot be had or is switched off."""
    global _library
    if os.environ.get(VARIABLE) == "0":
        return None
    if _library is None:
        compiler = c_compiler()
        try:
            if compiler is None:
                raise OSError("no C compiler (cc, gcc or $CC) to compile it")
            lib = ctypes.PyDLL(str(_build(compiler)))
            lib.run_steps.restype = ctypes.c_long
            lib.run_steps.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_long,
                                      ctypes.c_long, ctypes.c_double, ctypes.c_double, ctypes.c_void_p]
            lib.free_texts.restype, lib.free_texts.argtypes = None, [ctypes.c_void_p]
            released = ctypes.CDLL(lib._name)  # the same library, called with the GIL released
            released.run_steps.restype, released.run_steps.argtypes = lib.run_steps.restype, lib.run_steps.argtypes
            _library = (lib.run_steps, released.run_steps, lib.free_texts)
        except (OSError, subprocess.SubprocessError) as error:
            log.info("the step loop runs in Python: %s", error)
            _library = False
    return _library or None


class NativeLoop:
    """run_steps over one StepPlan's calls: built once per plan and exchange order, or None where it does not
    apply. The plan's slots are shared with the Python loop: either loop goes on from where the other stopped."""

    def __init__(self, run_steps, free_texts, plan: StepPlan, calls: list, c_plan: _Plan, keep: list) -> None:
        self._run_steps, self._free_texts = run_steps, free_texts
        #: the exchange in call order: Outcome.index of a failed exchange call points into it
        self.calls = calls
        self.step_plan = plan
        self._c_plan, self._c_plan_at, self._keep = c_plan, ctypes.addressof(c_plan), keep
        self.outcome = Outcome()
        self._outcome_at = ctypes.addressof(self.outcome)
        self._rows: np.ndarray | None = None  # the last block of rows, and its address
        self._rows_at = 0

    @classmethod
    def build(cls, instances: list[FmuInstance], plan: StepPlan, calls: list) -> "NativeLoop | None":
        """A NativeLoop for these instances (in step order) and these calls of `plan` (the exchange, in call
        order), or None: no library, or an instance whose entry points a caller replaced (logged at debug
        level)."""
        funcs = library()
        if funcs is None or not instances:
            return None
        steps = (_Step * len(instances))()
        keep: list = [steps]
        for i, inst in enumerate(instances):
            version = inst.model.fmi_version
            if not inst.is_own_call(inst.do_step_fn):
                log.debug("the step loop runs in Python: %s's doStep is wrapped in Python", inst.name)
                return None
            address = inst.function_address("fmi3DoStep" if version == 3 else "fmi2DoStep")
            steps[i].fmi_version, steps[i].fn, steps[i].instance = version, address, inst.c
            if version == 3:
                steps[i].flags = ctypes.addressof(inst._step_flags)
                steps[i].last_successful_time = ctypes.addressof(inst._last_successful)
        c_calls = (_Call * max(len(calls), 1))()
        keep.append(c_calls)
        for i, (kind, inst, fn, vrs, n, buf, _view, sources, conversion, first, stage) in enumerate(calls):
            kind = CallKind(kind)
            version = inst.model.fmi_version
            if not inst.is_own_call(fn):
                log.debug("the step loop runs in Python: %s's %s is wrapped in Python", stage.component, kind.name)
                return None
            name = kind.fmi_name
            c = c_calls[i]
            if version == 3 and inst.fmi3_enumerations and kind.value_type == kind.value_type.INTEGER:
                refs = (ctypes.c_uint * n).from_address(vrs if isinstance(vrs, int) else ctypes.addressof(vrs))
                wide = [vr in inst.fmi3_enumerations for vr in refs]
                if any(wide):  # an Enumeration travels as fmi3Int64, as FmuInstance's Python call makes it
                    flags, values64 = (ctypes.c_ubyte * n)(*wide), (ctypes.c_int64 * n)()
                    keep += [flags, values64]
                    c.wide, c.wide_buf = ctypes.addressof(flags), ctypes.addressof(values64)
                    c.fn64 = inst.function_address("fmi3GetInt64" if kind.is_get else "fmi3SetInt64")
            c.kind, c.fmi_version, c.instance, c.vr, c.n, c.buf = int(kind), version, inst.c, vrs, n, buf
            c.fn = inst.function_address(FMI3_CALLS[name] if version == 3 else name)
            c.first = max(first, 0)
            if sources is not None:
                src = np.ascontiguousarray(sources, dtype=np.intp)
                keep.append(src)
                c.sources = src.ctypes.data
            if conversion is not None:
                factor = np.ascontiguousarray(conversion[0], dtype=np.float64)
                offset = np.ascontiguousarray(conversion[1], dtype=np.float64)
                keep += [factor, offset]
                c.factor, c.offset = factor.ctypes.data, offset.ctypes.data
            if version == 3 and kind.value_type == kind.value_type.BOOLEAN:  # fmi3Boolean is a C bool
                booleans = (ctypes.c_bool * n)()
                keep.append(booleans)
                c.booleans = ctypes.addressof(booleans)
        layout = plan.layout
        n_texts = len(layout.texts)
        copies, capacity = (ctypes.c_void_p * max(n_texts, 1))(), (ctypes.c_size_t * max(n_texts, 1))()
        keep += [copies, capacity]
        c_plan = _Plan(ctypes.addressof(steps), len(instances), ctypes.addressof(c_calls), len(calls),
                       ctypes.addressof(plan.reals), len(layout.reals), ctypes.addressof(plan.ints),
                       len(layout.ints), ctypes.addressof(plan.texts), ctypes.addressof(copies),
                       ctypes.addressof(capacity), n_texts)
        all_python = all(inst.runs_python for inst in instances)
        # pythonfmu binaries take the GIL themselves: called holding it, as the Python loop does (PYFUNCTYPE);
        # other FMUs with it released (their logger callbacks may come from another thread)
        run_steps = funcs[0] if all_python else funcs[1]
        return cls(run_steps, funcs[2], plan, list(calls), c_plan, keep)

    def run(self, rows: np.ndarray, first_row: int, k0: int, count: int, t0: float, h: float) -> Outcome:
        """Run `count` full steps from step index k0, their rows into rows[first_row:first_row + count]
        (C-contiguous float64: time, the Real slots, the int slots). Returns the Outcome (also `self.outcome`).

        After TEXT_CHANGED or EXCHANGE_CALL the String slots the loop changed point to its own copies: the
        caller takes them into the plan (`StepPlan.adopt_texts`) before anything else, and while this loop is
        alive (it frees the copies)."""
        if rows is not self._rows:  # numpy's address lookup costs more than the call: once per block
            self._rows, self._rows_at = rows, rows.ctypes.data
        stride = rows.shape[1]
        self._run_steps(self._c_plan_at, self._rows_at + first_row * stride * 8, stride, k0, count, t0, h,
                        self._outcome_at)
        return self.outcome

    def __del__(self) -> None:
        free = getattr(self, "_free_texts", None)
        if free is not None and self._c_plan.n_texts:
            free(self._c_plan_at)
