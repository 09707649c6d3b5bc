"""Process isolation of FMUs: an isolated FMU runs in a child process, so that its crash or hang stays there.

The engine loads the proxy FMU binary (proxy.c) in place of the FMU's own binary; each instance starts a
child (proxy_child.c) that loads the real binary and runs the calls the proxy forwards over shared memory and
a pipe (proxy.h). Values, statuses, FMU states and the FMU's messages come back as the real FMU gave them,
so both step loops (the Python one and stepper.c) drive an isolated FMU as they drive any other, and the
results are bit-identical to an in-process run.

When the child ends during a call (a signal such as SIGSEGV, an abort(), an exit()) or a call takes longer
than the step timeout (the child is then killed), the call returns Fatal and `fault_error` turns what the
proxy recorded into an `FmuCrashError` or `FmuTimeoutError` naming the component, the FMU, the call and the
time. Both programs are compiled on first use into the user cache (engine/ccompile.py's `build_cached`) against
fmpy's copy of the FMI headers; Linux only (memfd, pidfd, posix_spawn).
"""

from __future__ import annotations

import ctypes
import logging
import os
import signal
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import fmpy

from typing import Mapping

from ..errors import FmuCrashError, FmuError, FmuTimeoutError, InputError, did_you_mean
from ..ssp.model import Component
from .ccompile import build_cached, c_compiler

log = logging.getLogger(__name__)

#: seconds a call into an isolated FMU may take before the run stops and the FMU's process is killed
DEFAULT_STEP_TIMEOUT_S = 60.0
#: how long each side of the channel spins on the other's answer before it sleeps [us] (environment variable)
SPIN_VARIABLE = "QUADCOSIM_ISOLATION_SPIN_US"
DEFAULT_SPIN_US = 0.0

_HERE = Path(__file__).parent
PROXY_SOURCE, CHILD_SOURCE, PROTOCOL_HEADER = _HERE / "proxy.c", _HERE / "proxy_child.c", _HERE / "proxy.h"
_FAULTS = {1: "signal", 2: "exit", 3: "timeout", 4: "lost", 5: "start"}
_lock = threading.Lock()
_binaries: tuple[Path, Path] | None = None
_libraries: dict[str, ctypes.CDLL] = {}


@dataclass(frozen=True)
class Isolation:
    """How one component's FMU runs in a process of its own: `step_timeout_s` the longest a call may take
    (None: no limit)."""

    step_timeout_s: float | None = DEFAULT_STEP_TIMEOUT_S


def isolation_plan(components: Mapping[str, Component], isolate: bool | tuple[str, ...] | list[str] | None,
                   step_timeout: float | None) -> dict[str, Isolation]:
    """The components whose FMUs run each in a process of its own, and how.

    Parameters: `components` the system's (those its file annotates are isolated in any case); `isolate` True for
    every component, names for those, False/None/() for the annotated ones only; `step_timeout` [s] for every
    isolated FMU (0: no limit; None: each component's stepTimeout annotation, else DEFAULT_STEP_TIMEOUT_S).
    Returns: component name -> Isolation. Raises: InputError for an unknown name or a bad timeout, and for a
    timeout with nothing isolated (a call in the master's own process cannot be stopped).
    """
    if isinstance(isolate, str):
        isolate = (isolate,)
    if isolate is True:
        chosen = set(components)
    else:
        chosen = {name for name, c in components.items() if c.isolate}
        for name in isolate or ():
            if name not in components:
                raise InputError(f"--isolate {name}: no component of that name{did_you_mean(name, components)} "
                                 f"(the components: {', '.join(components)})")
            chosen.add(name)
    if step_timeout is not None:
        if isinstance(step_timeout, bool) or not isinstance(step_timeout, (int, float)) or not step_timeout >= 0.0:
            raise InputError(f"--step-timeout must be a number of seconds >= 0 (0: no limit), got {step_timeout!r}")
        if not chosen:
            raise InputError("--step-timeout applies to isolated FMUs (a call in quadcosim's own process cannot be "
                             "stopped): add --isolate, or --isolate COMPONENT")
    plan = {}
    for name in components:  # in the system's order
        if name in chosen:
            timeout = step_timeout if step_timeout is not None else components[name].step_timeout
            timeout = DEFAULT_STEP_TIMEOUT_S if timeout is None else float(timeout)
            plan[name] = Isolation(timeout if timeout > 0.0 and timeout != float("inf") else None)
    return plan


def _headers() -> Path:
    return Path(fmpy.__file__).parent / "c-code"  # the standard FMI 2.0 and 3.0 headers, shipped with fmpy


def binaries() -> tuple[Path, Path]:
    """The proxy FMU binary and the child program, compiled now if they are not in the cache.

    Returns: (proxy library, child program). Raises: InputError on a platform without isolation or without a
    C compiler, FmuError when the compilation fails."""
    global _binaries
    with _lock:
        if _binaries is not None:
            return _binaries
        if not sys.platform.startswith("linux"):
            raise InputError(f"process isolation of FMUs needs Linux (memfd, pidfd); this is {sys.platform}")
        compiler = c_compiler()
        if compiler is None:
            raise InputError("process isolation of FMUs needs a C compiler (cc, gcc or $CC) to build its proxy")
        headers = _headers()
        inputs = (PROTOCOL_HEADER, *sorted(headers.glob("fmi[23]*.h")))
        common = ("-std=c11", "-O2", "-pipe", f"-I{_HERE}", f"-I{headers}")
        try:
            proxy = build_cached(compiler, [PROXY_SOURCE], "proxy.so",
                                 (*common, "-fPIC", "-shared", "-fvisibility=hidden"), inputs)
            child = build_cached(compiler, [CHILD_SOURCE], "proxy_child", (*common, "-ldl", "-lpthread"), inputs)
        except OSError as error:
            raise FmuError(f"cannot build the proxy of isolated FMUs: {error}") from None
        _binaries = (proxy, child)
        return _binaries


def _spin_us() -> float:
    text = os.environ.get(SPIN_VARIABLE)
    if not text:
        return DEFAULT_SPIN_US
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"${SPIN_VARIABLE}={text!r}: expected microseconds, e.g. 50 (0: no spinning)") from None
    return max(value, 0.0)


def _library(path: Path) -> ctypes.CDLL:
    """The proxy library's own entry points (the same handle fmpy loads: dlopen returns it once per process)."""
    key = str(path)
    if key not in _libraries:
        lib = ctypes.CDLL(key)
        lib.quadcosim_proxy_configure.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_double, ctypes.c_double]
        lib.quadcosim_proxy_configure.restype = ctypes.c_int
        lib.quadcosim_proxy_fault.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_int),
                                              ctypes.POINTER(ctypes.c_double), ctypes.c_char_p, ctypes.c_size_t]
        lib.quadcosim_proxy_fault.restype = ctypes.c_int
        lib.quadcosim_proxy_runs_python.argtypes = [ctypes.c_void_p]
        lib.quadcosim_proxy_pid.argtypes = [ctypes.c_void_p]
        lib.quadcosim_proxy_pid.restype = ctypes.c_long
        lib.quadcosim_proxy_prefetch.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_size_t,
                                                 ctypes.c_void_p, ctypes.c_size_t]
        lib.quadcosim_proxy_prefetch.restype = ctypes.c_int
        _libraries[key] = lib
    return _libraries[key]


def prepare(isolation: Isolation, real_library: Path) -> Path:
    """Set up the next instantiation on this thread to run `real_library` in a child process.

    Returns: the proxy library, for fmpy to load in place of the FMU's binary. Raises: InputError, FmuError
    (see `binaries`)."""
    proxy, child = binaries()
    timeout = isolation.step_timeout_s or 0.0
    if _library(proxy).quadcosim_proxy_configure(os.fsencode(child), os.fsencode(real_library), timeout,
                                                 _spin_us()) != 0:
        raise FmuError(f"cannot isolate {real_library}: its path is too long")
    return proxy


@dataclass(frozen=True)
class Fault:
    """How an isolated FMU's process ended during a call."""

    kind: str  # signal | exit | timeout | lost | start
    code: int  # the signal number, the exit status or errno
    seconds: float  # the timeout (kind timeout)
    function: str  # the FMI function it was running

    @property
    def cause(self) -> str:
        """'signal 11 (SIGSEGV)', 'exited with status 3', 'no answer within 2 s', ..."""
        if self.kind == "signal":
            try:
                name = signal.Signals(self.code).name
            except ValueError:
                name = "unknown signal"
            return f"signal {self.code} ({name})"
        if self.kind == "exit":
            return f"exited with status {self.code}"
        if self.kind == "timeout":
            return f"no answer within {self.seconds:g} s (the step timeout); its process was killed"
        if self.kind == "start":
            return f"its process could not start ({os.strerror(self.code) if self.code else 'unknown reason'})"
        return "its process ended and its exit status is unknown"

    def error(self, component: str, fmu: str, time: float | None) -> FmuError:
        """The error of the run: FmuTimeoutError for a timeout, else FmuCrashError."""
        kind = FmuTimeoutError if self.kind == "timeout" else FmuCrashError
        return kind(component, fmu, self.function, time, self.cause)


def fault_of(proxy: Path, instance: int | None) -> Fault | None:
    """What the proxy recorded about `instance` (None: the last failed instantiation on this thread), or None
    when its process did not end."""
    code, seconds, function = ctypes.c_int(), ctypes.c_double(), ctypes.create_string_buffer(64)
    kind = _library(proxy).quadcosim_proxy_fault(instance, ctypes.byref(code), ctypes.byref(seconds), function, 64)
    if kind == 0:
        return None
    return Fault(_FAULTS.get(kind, "lost"), code.value, seconds.value, function.value.decode("ascii", "replace"))


def runs_python(proxy: Path, instance: int) -> bool:
    """Whether the real binary behind `instance` is a pythonfmu one."""
    return bool(_library(proxy).quadcosim_proxy_runs_python(instance))


def prefetch(proxy: Path, instance: int, after_vrs: int | None, after_n: int, get_vrs: int | None,
             get_n: int) -> None:
    """Tell `instance`'s proxy that a getReal of `get_vrs` (an address of get_n value references) follows a
    doStep (after_vrs None) or the setReal of `after_vrs`, with no other call between; get_vrs None forgets
    every such rule."""
    _library(proxy).quadcosim_proxy_prefetch(instance, 1 if after_vrs is None else 0, after_vrs, after_n, get_vrs,
                                             get_n)


def prefetch_rules(instances: list, calls: list) -> list[tuple]:
    """The prefetch rules of one communication step: every instance's doStep in the order of `instances`,
    then the exchange `calls` (the step plan's Call tuples, in the order they are made). A Real getReal that
    follows an isolated instance's doStep, or its Real setReal, with no other call on that instance between,
    can be run by its child right after that call (one round trip less per FMU and step).
    Returns: (instance, vrs of the setReal or None for the doStep, their count, vrs of the getReal, count)."""
    per_instance: dict[int, list] = {id(inst): [(None, None, 0)] for inst in instances}  # (kind, vrs, n); None: doStep
    for kind, inst, _fn, vrs, n, *_rest in calls:
        per_instance.setdefault(id(inst), [(None, None, 0)]).append((kind, vrs, n))
    rules = []
    for inst in instances:
        if getattr(inst, "isolation", None) is None:
            continue
        sequence = per_instance[id(inst)]
        for (kind, vrs, n), (next_kind, next_vrs, next_n) in zip(sequence, sequence[1:]):
            if next_kind == 1 and kind in (None, 0):  # GET after doStep or SET, all of Real values
                rules.append((inst, None if kind is None else vrs, n, next_vrs, next_n))
    return rules


def follow_plan(instances: list, calls: list) -> None:
    """Give every isolated instance the prefetch rules of the step plan (`prefetch_rules`)."""
    for inst, after_vrs, after_n, get_vrs, get_n in prefetch_rules(instances, calls):
        inst.prefetch_after(after_vrs, after_n, get_vrs, get_n)


def forget_plan(instances) -> None:
    """Forget every isolated instance's prefetch rules (before calls that do not follow the step plan)."""
    for inst in instances:
        if getattr(inst, "isolation", None) is not None:
            inst.prefetch_after(None, 0, None, 0)


def child_pid(proxy: Path, instance: int) -> int:
    """The process id of `instance`'s child (0 once it has ended)."""
    return int(_library(proxy).quadcosim_proxy_pid(instance))
