"""Ctrl-C during a run: stop at the next communication point with results.csv complete so far.

The first SIGINT only sets a flag, which the run looks at between two steps (call `check` from the
run's `progress` callback). So the interrupt never lands inside an FMU (pythonfmu turns a
KeyboardInterrupt raised in an FMU's Python code into fmi2Fatal, and the FMU is then lost) nor half
way through a line of results.csv; the rows computed so far are written when the run unwinds. A
second SIGINT interrupts at once, for an FMU that hangs.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType
from typing import Any, Callable


class DeferredInterrupt:
    """A context manager that defers the first Ctrl-C to the next `check()`."""

    def __init__(self) -> None:
        self.requested = False
        self.time: float | None = None  # the last communication point checked
        self._previous: Callable[[int, FrameType | None], Any] | int | None = None  # as signal.signal returns
        self._installed = False

    def __enter__(self) -> "DeferredInterrupt":
        if threading.current_thread() is threading.main_thread():  # signals only reach the main thread
            self._previous = signal.signal(signal.SIGINT, self._handle)
            self._installed = True
        return self

    def __exit__(self, *exc) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, self._previous if self._previous is not None else signal.default_int_handler)
            self._installed = False

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def check(self, t: float, row=None) -> None:
        """Raise KeyboardInterrupt if Ctrl-C was pressed (called between steps, at time t)."""
        self.time = t
        if self.requested:
            raise KeyboardInterrupt
