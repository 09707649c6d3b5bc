"""The project's own error types. The CLI prints them as one clear message (no traceback), exit code 2
for bad input, 1 for a failed run."""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Iterable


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


class AlgebraicLoopError(SspError):
    """Outputs that depend on themselves through direct feedthrough."""


class SimulationError(QuadcosimError):
    """A failure during a run: an FMU status, a non-finite output, a flight out of bounds."""

    exit_code = 1

    def __init__(self, message: str, *, component: str | None = None, variable: str | None = None,
                 time: float | None = None, **kw) -> None:
        self.component, self.variable, self.time = component, variable, time
        self.reason = message  # without the time and the variable
        where = ".".join(p for p in (component, variable) if p)
        prefix = " ".join(p for p in ((f"t = {time:.6g} s" if time is not None else ""), where) if p)
        super().__init__(f"{prefix}: {message}" if prefix else message, **kw)


@dataclass
class ProblemList:
    """Collects problems so that `validate` can report all of them at once."""

    problems: list[str] = field(default_factory=list)

    def add(self, error: QuadcosimError | str) -> None:
        self.problems.append(error.describe() if isinstance(error, QuadcosimError) else str(error))

    def __bool__(self) -> bool:
        return bool(self.problems)

    def __iter__(self):
        return iter(self.problems)


def did_you_mean(name: str, candidates: Iterable[str]) -> str:
    """' (did you mean "x"?)' for the closest candidate, or '' when nothing is close."""
    close = difflib.get_close_matches(name, list(candidates), n=3, cutoff=0.6)
    if not close:
        return ""
    return " (did you mean " + " or ".join(f'"{c}"' for c in close) + "?)"
