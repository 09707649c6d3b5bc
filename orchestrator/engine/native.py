"""The master's step loop in C (stepper.c), compiled on first use and cached.

The Python loop in `Simulation.run` makes one ctypes call per FMI call and one numpy call per input gather,
about 0.7 us each before the FMU does anything; `NativeLoop` hands runs of full communication steps to
`run_steps` in stepper.c, which makes the same calls in the same order from C and writes the same rows. It
applies to a plan of Real values only (Integer, Boolean and String connections or outputs keep the Python
loop), over FMI 2.0 and 3.0 binaries called through their C functions. Results are bit-identical to the
Python loop's (tested).

The library is compiled with the C compiler ($CC, else cc, else gcc) into
`<user cache>/quadcosim/native/<hash>/` (the hash covers the source, the compiler command and the
platform), with no temporary file outside that folder. Without a compiler, or with QUADCOSIM_NATIVE_LOOP=0
in the environment, the Python loop runs; the reason is logged once.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

SOURCE = Path(__file__).with_name("stepper.c")
#: "0" in the environment: every run uses the Python loop
VARIABLE = "QUADCOSIM_NATIVE_LOOP"
_FLAGS = ("-std=c11", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-pipe")

_library: Any = None  # the loaded library, False once it cannot be had


class _Call(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_int), ("fmi_version", ctypes.c_int), ("fn", ctypes.c_void_p),
                ("instance", ctypes.c_void_p), ("vr", ctypes.c_void_p), ("n", ctypes.c_size_t),
                ("buf", ctypes.c_void_p), ("sources", ctypes.c_void_p), ("factor", ctypes.c_void_p),
                ("offset", ctypes.c_void_p)]


class _Step(ctypes.Structure):
    _fields_ = [("fmi_version", ctypes.c_int), ("fn", ctypes.c_void_p), ("instance", ctypes.c_void_p),
                ("flags", ctypes.c_void_p), ("last_successful_time", ctypes.c_void_p)]


class Outcome(ctypes.Structure):
    """Where run_steps stopped: `where` 0 (all steps done), 1 (the doStep of step_fns[index]) or 2 (the
    exchange call plan[index]), with the status it returned, after `steps` complete steps."""

    _fields_ = [("where", ctypes.c_int), ("index", ctypes.c_int), ("status", ctypes.c_int), ("steps", ctypes.c_long)]


def cache_folder() -> Path:
    """Where the compiled loop is kept: `<user cache>/quadcosim/native`."""
    import platformdirs

    return platformdirs.user_cache_path("quadcosim", appauthor=False) / "native"


def c_compiler() -> list[str] | None:
    """The C compiler command: $CC, else cc, else gcc; None when there is none."""
    named = os.environ.get("CC")
    if named:
        return named.split()
    for name in ("cc", "gcc"):
        if shutil.which(name):
            return [name]
    return None


def _build(compiler: list[str]) -> Path:
    """The compiled library for this source and compiler, compiled now if it is not in the cache."""
    return build_cached(compiler, [SOURCE], "stepper.so", _FLAGS)


def build_cached(compiler: list[str], sources: list[Path], target_name: str, flags: tuple[str, ...],
                 inputs: tuple[Path, ...] = ()) -> Path:
    """`compiler flags -o target sources` into `<cache folder>/<hash>/target_name`, unless it is there already.

    The hash covers the sources and `inputs` (headers), the compiler command, the flags and the platform;
    the compiler's temporary files stay in that folder. Returns: the path of the target.
    Raises: OSError when the compiler fails (its last words in the message)."""
    content = b"".join(Path(p).read_bytes() for p in (*sources, *inputs))
    key = hashlib.sha256(content + repr((compiler, flags, target_name, platform.machine(),
                                         sys.platform)).encode()).hexdigest()[:16]
    folder = cache_folder() / key
    target = folder / target_name
    if target.is_file():
        return target
    folder.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="build-", dir=folder))  # the compiler's own temporary files go here too
    try:
        out = work / target_name
        done = subprocess.run([*compiler, *flags, "-o", str(out), *map(str, sources)], capture_output=True,
                              text=True, env={**os.environ, "TMPDIR": str(work)}, timeout=120)
        if done.returncode != 0:
            raise OSError(f"{compiler[0]} failed on {', '.join(map(str, sources))}: {done.stderr.strip()[-2000:]}")
        os.replace(out, target)  # atomic: a concurrent process sees the whole file or none
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return target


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
            lib.run_steps.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p,
                                      ctypes.c_size_t, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_long,
                                      ctypes.c_long, ctypes.c_double, ctypes.c_double, ctypes.c_void_p]
            released = ctypes.CDLL(lib._name)  # the same library, called with the GIL released
            released.run_steps.restype, released.run_steps.argtypes = lib.run_steps.restype, lib.run_steps.argtypes
            _library = (lib.run_steps, released.run_steps)
        except (OSError, subprocess.SubprocessError) as error:
            log.info("the step loop runs in Python: %s", error)
            _library = False
    return _library or None


class NativeLoop:
    """run_steps over one Simulation's plan: built once per compiled plan, or None where it does not apply."""

    def __init__(self, run_steps, steps: ctypes.Array, n_steps: int, calls: ctypes.Array, plan: list,
                 values: ctypes.Array, n_values: int, keep: list) -> None:
        self._run_steps = run_steps
        self._steps, self._n_steps, self._calls, self._keep = steps, n_steps, calls, keep
        #: the exchange plan in call order: Outcome.index of a failed exchange call points into it
        self.plan = plan
        self._values, self._values_at, self._n_values = values, ctypes.addressof(values), n_values
        self.outcome = Outcome()
        self._outcome_at = ctypes.addressof(self.outcome)

    @classmethod
    def build(cls, instances: list, plan: list, values: ctypes.Array, n_values: int) -> "NativeLoop | None":
        """A NativeLoop for these instances (in step order) and this exchange plan (in call order), or None: no
        library, or a call that is not Real (logged at debug level)."""
        funcs = library()
        if funcs is None or not instances:
            return None
        steps = (_Step * max(len(instances), 1))()
        keep: list = []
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
        calls = (_Call * max(len(plan), 1))()
        names = {(2, 1): "fmi2GetReal", (2, 0): "fmi2SetReal", (3, 1): "fmi3GetFloat64", (3, 0): "fmi3SetFloat64"}
        for i, (kind, inst, fn, vrs, n, buf, _buf_np, sources, scaled, stage) in enumerate(plan):
            if kind not in (0, 1):
                log.debug("the step loop runs in Python: %s has a %s call", stage.component, kind)
                return None
            version = inst.model.fmi_version
            if not inst.is_own_call(fn):
                log.debug("the step loop runs in Python: %s's call is wrapped in Python", stage.component)
                return None
            address = inst.function_address(names[version, kind])
            c = calls[i]
            c.kind, c.fmi_version, c.fn, c.instance, c.vr, c.n, c.buf = kind, version, address, inst.c, vrs, n, buf
            if kind == 0:
                src = np.ascontiguousarray(sources, dtype=np.intp)
                keep.append(src)
                c.sources = src.ctypes.data
                if scaled is not None:
                    factor = np.ascontiguousarray(scaled[0], dtype=np.float64)
                    offset = np.ascontiguousarray(scaled[1], dtype=np.float64)
                    keep += [factor, offset]
                    c.factor, c.offset = factor.ctypes.data, offset.ctypes.data
        all_python = all(inst.runs_python for inst in instances)
        # pythonfmu binaries take the GIL themselves: called holding it, as the Python loop does (PYFUNCTYPE);
        # other FMUs with it released (their logger callbacks may come from another thread)
        run_steps = funcs[0] if all_python else funcs[1]
        return cls(run_steps, steps, len(instances), calls, list(plan), values, n_values, keep)

    def run(self, rows: np.ndarray, first_row: int, k0: int, count: int, t0: float, h: float) -> Outcome:
        """Run `count` full steps from step index k0, their rows into rows[first_row:first_row + count]
        (C-contiguous float64, time then the Real values). Returns the Outcome (also `self.outcome`)."""
        stride = rows.shape[1]
        address = rows.ctypes.data + first_row * stride * 8
        self._run_steps(ctypes.addressof(self._steps), self._n_steps, ctypes.addressof(self._calls), len(self.plan),
                        self._values_at, self._n_values, address, stride, k0, count, t0, h, self._outcome_at)
        return self.outcome
