"""The one progress report of long jobs (a run over simulated time, a sweep over cases).

On a terminal a bar redrawn at most five times a second; otherwise (a log file, CI) one line per 10 %.
It writes to the stream it is given (stderr by default) only when a caller asked for progress.
"""

from __future__ import annotations

import sys
import time
from typing import Callable, TextIO


def _time_position(t: float) -> str:
    return f"t = {t:.3f} s"


class Progress:
    """Progress from `start` to `stop` of a job labelled `label`; call it with the current position.

    `describe(position)` says where the job is ('t = 1.024 s', '6/12 cases'); `note` is appended to it
    (e.g. ', 1 failed').
    """

    def __init__(self, start: float, stop: float, label: str, stream: TextIO | None = None,
                 describe: Callable[[float], str] = _time_position) -> None:
        self.start, self.stop, self.label = start, stop, label
        self.stream = stream or sys.stderr
        self.describe = describe
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.wall0 = time.perf_counter()
        self.last_print = 0.0
        self.last_decile = -1

    def __call__(self, position: float, note: str = "") -> None:
        now = time.perf_counter()
        span = self.stop - self.start
        frac = min(1.0, (position - self.start) / span) if span > 0 else 1.0
        elapsed = now - self.wall0
        if self.tty:
            if now - self.last_print < 0.2 and frac < 1.0:
                return
            self.last_print = now
            eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
            bar = "#" * int(30 * frac)
            self.stream.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}%  {self.describe(position)}{note}  "
                              f"{elapsed:5.1f} s elapsed, ~{eta:4.0f} s left ")
        else:
            decile = int(10 * frac)
            if decile <= self.last_decile:
                return
            self.last_decile = decile
            self.stream.write(f"{self.label}: {100 * frac:3.0f}% ({self.describe(position)}{note}, "
                              f"{elapsed:.1f} s elapsed)\n")
        self.stream.flush()

    def done(self) -> None:
        """End the bar's line (on a terminal)."""
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
