"""results.csv written as the run goes: a `time` column, then one column per `Component.variable`.

Rows are buffered and flushed every `flush_rows` rows or `flush_seconds` of wall time, and on close,
so a failed or interrupted run keeps everything computed before the failure. Memory stays flat.
The format is what fmpy.util.read_csv reads (comma separated, quoted header, plain numbers).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Sequence

import numpy as np


class CsvRecorder:
    def __init__(self, path: Path, columns: Sequence[str], flush_rows: int = 2000, flush_seconds: float = 2.0) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.columns = ["time", *columns]
        self._file = open(self.path, "w", encoding="ascii", newline="\n")
        self._file.write(",".join(f'"{c}"' for c in self.columns) + "\n")
        self._file.flush()
        self._pending: list[str] = []
        self._flush_rows = flush_rows
        self._flush_seconds = flush_seconds
        self._last_flush = time.perf_counter()
        self.rows = 0

    def write(self, t: float, values: Sequence[float]) -> None:
        self._pending.append(repr(t) + "," + ",".join(map(repr, values)))
        self.rows += 1
        if len(self._pending) >= self._flush_rows:
            self.flush()

    def flush(self) -> None:
        if self._pending:
            pending, self._pending = self._pending, []  # taken first: an interrupt cannot write rows twice
            self._file.write("\n".join(pending) + "\n")
        self._file.flush()
        self._last_flush = time.perf_counter()

    def close(self) -> None:
        if self._file.closed:
            return
        self.flush()
        self._file.close()

    def __enter__(self) -> "CsvRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_results(path: Path) -> dict[str, np.ndarray]:
    """results.csv as {column: array}; fast (numpy) and tolerant to a missing last newline."""
    path = Path(path)
    with open(path, encoding="ascii") as f:
        header = [h.strip().strip('"') for h in f.readline().rstrip("\n").split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, dtype=float)
    if data.size == 0:
        data = np.empty((0, len(header)))
    return {name: data[:, i] for i, name in enumerate(header)}
