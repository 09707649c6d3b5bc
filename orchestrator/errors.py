"""The project's own error types. The CLI prints them as one clear message (no traceback), exit code 2
for bad input, 1 for a failed run.

What happened is decided by the type, never by the message text: `InputError` (and its SSP kinds) for
input that cannot be used, `SimulationError` for a run that stopped, with `FmuError` (an FMU returned
Discard/Error/Fatal or raised; `FmuCrashError` and `FmuTimeoutError` when an isolated FMU's process crashed or
hung, exit codes 4 and 5) and `DivergedError` (a non-finite output, a flight out of its limits).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Any, Iterable


class QuadcosimError(Exception):
    """Base of every error the CLI reports as a message. `exit_code` is what the CLI returns."""

    exit_code = 2

    def __init__(self, message: str, *, file: object | None = None, element: str | None = None,
                 line: int | None = None) -> None:
        self.message = message
        self.file = None if file is None else str(file)
        self.element = element
        self.line = line
        super().__init__(self.describe())

    def describe(self) -> str:
        where = []
        if self.file:
            where.append(self.file + (f":{self.line}" if self.line else ""))
        if self.element:
            where.append(self.element)
        return (": ".join(where) + ": " if where else "") + self.message


class InputError(QuadcosimError):
    """Bad input: a file, an element or a command-line value that cannot be used."""


class SspError(InputError):
    """A problem in an .ssd/.ssp/.ssv file or in what it references."""


class UnsafeArchiveError(InputError):
    """An archive or XML document that tries to escape, explode or pull in external content."""


class SchemaError(SspError):
    """A violation of an SSP XSD. Listed unless a clearer message of the project names the same line."""


class AlgebraicLoopError(SspError):
    """Outputs that depend on themselves through direct feedthrough."""


class SimulationError(QuadcosimError):
    """A failure during a run: an FMU status, a non-finite output, a flight out of bounds."""

    exit_code = 1
    #: with check=True, the run's SimulationResult up to the fault, set by the engine that raised this (an
    #: annotation only: Any, since the result's class is in a layer above)
    result: Any

    def __init__(self, message: str, *, component: str | None = None, variable: str | None = None,
                 time: float | None = None, **kw) -> None:
        self.component, self.variable, self.time = component, variable, time
        self.reason = message  # without the time and the variable
        where = ".".join(p for p in (component, variable) if p)
        prefix = " ".join(p for p in ((f"t = {time:.6g} s" if time is not None else ""), where) if p)
        super().__init__(f"{prefix}: {message}" if prefix else message, **kw)


class FmuError(SimulationError):
    """An FMU returned Discard, Error or Fatal, could not be instantiated, or left a Python exception."""


class FmuProcessError(FmuError):
    """An isolated FMU's process failed during a call (`quadcosim run --isolate`): only that process ended."""

    verb = "failed"

    def __init__(self, component: str, fmu: str, call: str, time: float | None, cause: str) -> None:
        at = f" at t = {time:.6g} s" if time is not None else ""
        QuadcosimError.__init__(self, f"component {component} ({fmu}) {self.verb} in {call}{at}: {cause}")
        self.component, self.variable, self.time = component, None, time
        self.call, self.cause = call, cause
        self.reason = f"{self.verb} in {call}: {cause}"  # without the component and the time


class FmuCrashError(FmuProcessError):
    """An isolated FMU's process ended during a call: a signal (a segmentation fault, an abort()), an exit(),
    or a process lost."""

    exit_code = 4
    verb = "crashed"


class FmuTimeoutError(FmuProcessError):
    """A call into an isolated FMU did not return within the step timeout; its process was killed."""

    exit_code = 5
    verb = "timed out"


class DivergedError(SimulationError):
    """A non-finite output, or an output out of the run's limits (a diverging flight)."""


@dataclass
class ProblemList:
    """Collects problems so that `validate` can report all of them at once.

    Iterating gives the messages in the order found, without an XSD message for a line that also
    has one of the project's own messages (which says the same thing more clearly)."""

    items: list[QuadcosimError | str] = field(default_factory=list)

    def add(self, error: QuadcosimError | str) -> None:
        self.items.append(error)

    def extend(self, other: "ProblemList") -> None:
        self.items.extend(other.items)

    @property
    def problems(self) -> list[str]:
        explained = {(e.file, e.line) for e in self.items
                     if isinstance(e, QuadcosimError) and not isinstance(e, SchemaError) and e.line}
        return [e.describe() if isinstance(e, QuadcosimError) else str(e) for e in self.items
                if not (isinstance(e, SchemaError) and (e.file, e.line) in explained)]

    def joined(self) -> str:
        """All problems as one message: the problem itself when there is one, else a count and a list."""
        items = self.problems
        return items[0] if len(items) == 1 else f"{len(items)} problems:\n  " + "\n  ".join(items)

    def __bool__(self) -> bool:
        return bool(self.items)

    def __iter__(self):
        return iter(self.problems)


def a_or_an(word: str | None) -> str:
    """'an output', 'a parameter': the article for a kind or causality in a message."""
    word = str(word)
    return ("an " if word[:1] and word[:1].lower() in "aeiou" else "a ") + word


def did_you_mean(name: str, candidates: Iterable[str]) -> str:
    """' (did you mean "x"?)' for the closest candidate, or '' when nothing is close."""
    if not isinstance(name, str):
        return ""
    close = difflib.get_close_matches(name, [c for c in candidates if isinstance(c, str)], n=3, cutoff=0.6)
    if not close:
        return ""
    return " (did you mean " + " or ".join(f'"{c}"' for c in close) + "?)"
