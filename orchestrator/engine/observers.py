"""Receivers of a run's rows, on one protocol: results.csv as the run goes, the rows in memory, a callback.

The master hands each observer blocks of rows (float64, shape (n, 1 + columns), time in column 0) after
checking them, so a failed or interrupted run has handed over every row computed before the fault.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Protocol, Sequence

import numpy as np

from .recorder import BACKGROUND_MIN_ROWS, CsvRecorder


class Observer(Protocol):
    """What a run calls: start once, rows for every block, close at the end (also after a fault)."""

    def start(self, columns: Sequence[str], expected_rows: int) -> None: ...

    def rows(self, block: np.ndarray) -> None: ...

    def close(self) -> None: ...


class CsvObserver:
    """results.csv: 'time', then one column per recorded output; long runs format it in a writer process."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.recorder: CsvRecorder | None = None

    def start(self, columns: Sequence[str], expected_rows: int) -> None:
        self.recorder = CsvRecorder(self.path, columns, background=expected_rows >= BACKGROUND_MIN_ROWS)

    def rows(self, block: np.ndarray) -> None:
        self.recorder.write_block(block)

    def close(self) -> None:
        if self.recorder is not None:
            recorder, self.recorder = self.recorder, None
            recorder.close()


class MemoryObserver:
    """The rows kept in memory (copied block by block)."""

    def __init__(self) -> None:
        self.blocks: list[np.ndarray] = []

    def start(self, columns: Sequence[str], expected_rows: int) -> None:
        self.blocks = []

    def rows(self, block: np.ndarray) -> None:
        self.blocks.append(block.copy())

    def close(self) -> None:
        pass

    def array(self, columns: int) -> np.ndarray:
        """Every kept row, shape (n, 1 + columns)."""
        return np.concatenate(self.blocks) if self.blocks else np.empty((0, 1 + columns))


class RowCallback:
    """Calls `on_row(t, values)` for every row."""

    def __init__(self, on_row: Callable[[float, list[float]], None]) -> None:
        self.on_row = on_row

    def start(self, columns: Sequence[str], expected_rows: int) -> None:
        pass

    def rows(self, block: np.ndarray) -> None:
        for r in block.tolist():
            self.on_row(r[0], r[1:])

    def close(self) -> None:
        pass
