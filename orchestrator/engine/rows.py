"""A run's rows on their way from the step loop to the observers.

A row is the time, then every number slot of the step plan (the Real slots, then the int slots as exact
doubles) and, when String outputs are read, their texts. Either step loop fills rows into a block: the Python
loop one at a time from the plan's slots (`add`), the C loop many at once in place (`added`). `drain` checks
the rows (engine/limits.py), keeps every n-th communication point of the output interval (and a faulty row),
and hands the recorded columns to the observers; it runs when the block is full and at least every
`flush_seconds`, so that a failed or interrupted run hands over every row it computed.
"""

from __future__ import annotations

import time
from typing import Callable, Sequence

import numpy as np

from .limits import LimitChecker
from .observers import Observer
from .plan import Layout, StepPlan


class Rows:
    """The block of rows of one run, and what is handed over of it.

    Parameters:
        sinks: the observers, started here with `recorded`, `types` and `expected_rows`.
        checker: the check of every number column of a row (limits, non-finite values).
        layout: the plan's layout (the number columns of a row, then its texts).
        recorded: the recorded outputs (numbers first, then strings), a subset of the layout's.
        every: hand over every n-th communication point from step index 0.
        progress: called with the time of the latest row handed over (it may raise KeyboardInterrupt).
    """

    def __init__(self, sinks: Sequence[Observer], checker: LimitChecker, layout: Layout, recorded: Sequence[str],
                 types: Sequence[str], expected_rows: int, *, every: int = 1, block_rows: int = 256,
                 flush_seconds: float = 0.5, progress: Callable[[float], None] | None = None) -> None:
        self.sinks, self.checker, self.every, self.progress = list(sinks), checker, every, progress
        slot = {name: 1 + i for i, name in enumerate(layout.numbers)}  # column 0 is time
        self._out_cols = np.array([0] + [slot[n] for n in recorded if n in slot], dtype=np.intp)
        self._text_cols = np.array([layout.text_slot[n] for n in recorded if n not in slot], dtype=np.intp)
        self._n_reals, self.width = len(layout.reals), 1 + len(layout.numbers)
        self.block = np.empty((block_rows, self.width))
        self.texts = np.empty((block_rows, len(layout.texts)), dtype=object) if len(self._text_cols) else None
        self.pending = 0  # rows filled in the block and not yet drained
        self.first_step = 0  # the step index of the block's first row
        self.count = 0  # rows handed over
        self.last_time: float | None = None  # the time of the last row handed over
        self._flush_seconds = flush_seconds
        self._next_flush = time.perf_counter() + flush_seconds
        for sink in self.sinks:
            sink.start(recorded, expected_rows, types)

    @property
    def room(self) -> int:
        """Rows the block can take before it must be drained."""
        return len(self.block) - self.pending

    def add(self, k: int, t: float, plan: StepPlan) -> None:
        """The row of step index k at time t, from the plan's slots."""
        i = self.pending
        if i == 0:
            self.first_step = k
        row = self.block[i]
        row[0] = t
        nr = self._n_reals
        row[1:nr + 1] = plan.reals_np[:nr]
        if self.width > nr + 1:
            row[nr + 1:] = plan.ints_np[:self.width - nr - 1]
        if self.texts is not None:
            self.texts[i] = plan.text_values
        self.pending = i + 1

    def added(self, k: int, n: int, plan: StepPlan) -> None:
        """n rows that the C loop wrote at the block's pending position, from step index k on, with the plan's
        texts as they are now."""
        i = self.pending
        if i == 0:
            self.first_step = k
        if self.texts is not None and n:
            self.texts[i:i + n] = plan.text_values
        self.pending = i + n

    def due(self, k: int) -> bool:
        """Whether to drain now, before step index k: the block is full, or (every 64 steps) the flush time is
        past."""
        if self.pending == len(self.block) or ((k & 63) == 0 and time.perf_counter() >= self._next_flush):
            self._next_flush = time.perf_counter() + self._flush_seconds
            return True
        return False

    def drain(self) -> None:
        """Check and hand over the pending rows. Raises the first faulty row's error (DivergedError) after
        handing over every row up to and including it."""
        n = self.pending
        if n == 0:
            return
        self.pending = 0  # these rows are handled once, even if handling them raises
        block = self.block
        fault = self.checker.first_fault(block[:n])
        last = n if fault is None else fault[0] + 1
        rows, text_rows = block[:last], None if self.texts is None else self.texts[:last]
        if self.every > 1:  # every n-th communication point from the start, and a faulty row
            keep = (np.arange(self.first_step, self.first_step + last) % self.every) == 0
            if fault is not None:
                keep[-1] = True
            rows = rows[keep]
            text_rows = None if text_rows is None else text_rows[keep]
        out = rows[:, self._out_cols]
        text = None if text_rows is None else text_rows[:, self._text_cols]
        if len(out):
            for sink in self.sinks:
                sink.rows(out, text)
            self.count += len(out)
            self.last_time = float(out[-1, 0])
        if fault is not None:
            raise fault[1]
        if self.progress is not None:
            self.progress(float(block[last - 1, 0]))

    def close(self) -> None:
        """Close every observer (after a fault too)."""
        for sink in self.sinks:
            sink.close()
