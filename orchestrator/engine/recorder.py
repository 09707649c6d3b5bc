"""results.csv written as the run goes: a `time` column, then one column per `Component.variable`.

The master hands over blocks of rows (a float64 array, time in column 0). Turning floats into text
costs more than a whole co-simulation step, so for long runs a small writer process does it on the
other core: the step loop only copies a row into a block. Blocks are flushed at least every
`flush_seconds`, and on close, so a failed or interrupted run keeps everything it computed; the
writer ignores Ctrl-C and finishes on end of input, so even a killed master leaves a valid file.
Numbers are written with repr (shortest exact round trip); the file is what fmpy.util.read_csv reads.
Memory stays flat: one block in the master, one in the writer.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import SimulationError

BACKGROUND_MIN_ROWS = 20_000  # below this, formatting in-process is cheaper than starting a writer


def format_rows(block: np.ndarray) -> str:
    """CSV lines (each ending in a newline) of a 2-D float array."""
    if len(block) == 0:
        return ""
    return "\n".join(",".join(map(repr, row)) for row in block.tolist()) + "\n"


def write_header(path: Path, columns: Sequence[str]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="ascii", newline="\n") as f:
        f.write(",".join(f'"{c}"' for c in columns) + "\n")


class CsvRecorder:
    """Append rows to a CSV file, in-process or through a writer process (`background`)."""

    def __init__(self, path: Path, columns: Sequence[str], *, background: bool = False,
                 flush_rows: int = 2000) -> None:
        self.path = Path(path)
        self.columns = ["time", *columns]
        self.ncols = len(self.columns)
        write_header(self.path, self.columns)
        self.rows = 0
        self._pending: list[list[float]] = []
        self._flush_rows = flush_rows
        self._proc: subprocess.Popen | None = None
        self._file = None
        if background:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "orchestrator.engine.recorder", str(self.path), str(self.ncols)],
                stdin=subprocess.PIPE, start_new_session=True)  # Ctrl-C reaches the master only
        else:
            self._file = open(self.path, "a", encoding="ascii", newline="\n")

    def write_block(self, block: np.ndarray) -> None:
        """Append the rows of `block` (shape (n, ncols), time first)."""
        self.rows += len(block)
        self._emit(block)

    def write(self, t: float, values: Sequence[float]) -> None:
        """Append one row (for callers that produce rows one at a time); rows go out in blocks."""
        self._pending.append([t, *values])
        self.rows += 1
        if len(self._pending) >= self._flush_rows:
            self._flush_pending()

    def _flush_pending(self) -> None:
        if self._pending:
            pending, self._pending = self._pending, []  # taken first: an interrupt cannot write rows twice
            self._emit(np.array(pending, dtype=np.float64))

    def _emit(self, block: np.ndarray) -> None:
        if len(block) == 0:
            return
        if self._proc is not None:
            try:
                self._proc.stdin.write(np.ascontiguousarray(block, dtype=np.float64).tobytes())
                self._proc.stdin.flush()
            except BrokenPipeError:
                raise SimulationError(f"the results writer for {self.path} stopped "
                                      f"(exit code {self._proc.poll()})") from None
        else:
            self._file.write(format_rows(block))
            self._file.flush()

    def close(self) -> None:
        self._flush_pending()
        if self._proc is not None:
            proc, self._proc = self._proc, None
            try:
                proc.stdin.close()
            except BrokenPipeError:
                pass
            if proc.wait() != 0:
                raise SimulationError(f"the results writer for {self.path} failed (exit code {proc.returncode})")
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> "CsvRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _writer_main(path: str, ncols: int) -> int:
    """The writer process: float64 blocks on stdin -> CSV rows appended to `path`."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the master decides when to stop; we finish the input
    row_bytes = 8 * ncols
    stdin = sys.stdin.buffer
    with open(path, "a", encoding="ascii", newline="\n") as out:
        carry = b""
        while True:
            chunk = stdin.read1(1 << 20) if hasattr(stdin, "read1") else os.read(0, 1 << 20)
            if not chunk:
                break
            data = carry + chunk
            whole = len(data) - len(data) % row_bytes
            carry = data[whole:]
            if whole:
                out.write(format_rows(np.frombuffer(data[:whole], dtype=np.float64).reshape(-1, ncols)))
                out.flush()
    return 0


def read_results(path: Path) -> dict[str, np.ndarray]:
    """results.csv as {column: array}; fast (numpy) and tolerant to a missing last newline."""
    path = Path(path)
    with open(path, encoding="ascii") as f:
        header = [h.strip().strip('"') for h in f.readline().rstrip("\n").split(",")]
    with warnings.catch_warnings():  # a run that failed before its first row leaves only the header
        warnings.simplefilter("ignore", UserWarning)
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, dtype=float)
    if data.size == 0:
        data = np.empty((0, len(header)))
    return {name: data[:, i] for i, name in enumerate(header)}


if __name__ == "__main__":
    sys.exit(_writer_main(sys.argv[1], int(sys.argv[2])))
