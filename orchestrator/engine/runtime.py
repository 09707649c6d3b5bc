"""Release pythonfmu's runtime state in every FMU binary loaded into this process, before exit.

pythonfmu 0.7's binary keeps a global ``std::shared_ptr<PyState>`` (created by the first
fmi2Instantiate) and resets it in a library destructor (``__attribute__((destructor))``). Its C++
symbols are STB_GNU_UNIQUE, so glibc never unloads the library: both destructors run at process exit,
the shared_ptr's static destructor first (from the exit handlers, which frees its 128-byte control
block), then the library destructor, which assigns to the destroyed shared_ptr and decrements a count
inside the freed block. valgrind reports it in every Python process that instantiated one of these FMUs
("Invalid read of size 4 ... finalizePythonInterpreter"); with more than 7 loaded copies the freed blocks
are in glibc's unsorted bin, the decrement hits a list pointer, and the process aborts after its work is
done ("corrupted double-linked list" or "free(): corrupted unsorted chunks", measured: 3 in 7 runs of
the benchmark, which loads 24 copies).

The library exports the function its destructor calls, ``finalizePythonInterpreter`` (it resets the
shared_ptr). Calling it while the interpreter is alive leaves the shared_ptr empty, so both exit-time
destructors then do nothing. It is harmless with instances still alive (they do not hold the
PyState) and a later fmi2Instantiate creates a new one. In a Python host the PyState never owns the
interpreter (Python was initialised before the FMU), so destroying it only joins a finished thread.
"""

from __future__ import annotations

import atexit
import ctypes
import os
import re

# an FMU's binary, wherever a tool extracted it: .../binaries/<platform>/<modelIdentifier>.so
_FMU_BINARY = re.compile(r"(/\S.*/binaries/[^/]+/[^/]+\.so)(?: \(deleted\))?$")


def loaded_fmu_binaries() -> list[str]:
    """Paths of the FMU shared libraries mapped into this process (Linux; [] elsewhere)."""
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as maps:
            lines = maps.read().splitlines()
    except OSError:
        return []
    paths: dict[str, None] = {}
    for line in lines:
        match = _FMU_BINARY.search(line)
        if match:
            paths.setdefault(match.group(1))
    return list(paths)


def release_pythonfmu_runtimes() -> int:
    """Reset pythonfmu's PyState in every loaded FMU binary that has one; returns how many were reset.

    Only libraries already loaded are touched (RTLD_NOLOAD): nothing is opened or run otherwise.
    """
    noload = getattr(os, "RTLD_NOLOAD", None)
    if noload is None:  # not a glibc-like loader: the exit-order problem is Linux's
        return 0
    released = 0
    for path in loaded_fmu_binaries():
        try:
            library = ctypes.CDLL(path, mode=noload | os.RTLD_LAZY)
        except OSError:  # not loaded under that name (e.g. a mapped file that is not a library)
            continue
        finalize = getattr(library, "finalizePythonInterpreter", None)
        if finalize is None:  # not a pythonfmu binary
            continue
        finalize.restype = None
        finalize.argtypes = []
        finalize()
        released += 1
    return released


atexit.register(release_pythonfmu_runtimes)
