"""results.csv written as the run goes: a `time` column, then one column per `Component.variable`.

The master hands over blocks of rows (a float64 array, time in column 0, Integer, Enumeration and
Boolean values exact as floats) and, when String outputs are recorded, their texts. Turning floats into
text costs more than a whole co-simulation step, so for long runs a small writer process does it on the
other core: the step loop only copies a row into a block. Blocks are flushed at least every
`flush_seconds`, and on close, so a failed or interrupted run keeps everything it computed; the writer
ignores Ctrl-C and finishes on end of input, so even a killed master leaves a valid file.

Cells: Reals with repr (shortest exact round trip), Integers and Enumerations as integers, Booleans as 1
or 0, Strings quoted ("" for a quote inside). A file without String columns is what fmpy.util.read_csv
reads (it parses every cell as a number); `read_results` reads every file. Memory stays flat.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import warnings
from operator import itemgetter
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import SimulationError

BACKGROUND_MIN_ROWS = 20_000  # below this, formatting in-process is cheaper than starting a writer
KIND = {"Real": "R", "Integer": "I", "Enumeration": "I", "Boolean": "B"}  # a number column's cell format


def _quote(text: str) -> str:
    return '"' + text.replace('"', '""') + '"'


#: below this share of cells that differ from the cell above, a block is formatted column by column
HELD_VALUES = 0.5


def format_rows(block: np.ndarray, kinds: str | None = None, texts: np.ndarray | None = None) -> str:
    """CSV lines (each ending in a newline) of a 2-D float array (time first), the number columns formatted
    by `kinds` (one of R, I, B per column after time; None: all R) and the `texts` columns appended.

    Formatting a float (repr) is most of the cost of a row. Sampled and discrete outputs hold their value over
    many rows, so where most cells repeat the cell above (bit for bit), a block is formatted column by column,
    each run of equal cells once; the text is the same either way."""
    if len(block) == 0:
        return ""
    kinds = kinds or "R" * (block.shape[1] - 1)
    bits = np.ascontiguousarray(block, dtype=np.float64).view(np.int64)
    changed = np.empty(bits.shape, dtype=bool)
    changed[0] = True
    np.not_equal(bits[1:], bits[:-1], out=changed[1:])
    if texts is None and set(kinds) <= {"R"} and changed.mean() > HELD_VALUES:
        return "\n".join(",".join(map(repr, row)) for row in block.tolist()) + "\n"
    columns = [_column(block[:, j], changed[:, j], j == 0 or kinds[j - 1] == "R") for j in range(block.shape[1])]
    if texts is not None:
        for j in range(texts.shape[1]):
            quoted = {text: _quote(str(text)) for text in set(texts[:, j].tolist())}
            columns.append([quoted[text] for text in texts[:, j].tolist()])
    return "\n".join(map(",".join, zip(*columns))) + "\n"


def _column(values: np.ndarray, changed: np.ndarray, real: bool) -> list[str]:
    """The cells of one number column: Reals with repr, Integers and Booleans as integers; each run of equal
    values (marked by `changed` at its first row) formatted once."""
    cell = repr if real else str
    if changed.all():
        return list(map(cell, values.tolist() if real else values.astype(np.int64).tolist()))
    first = values[changed]
    cells = np.array(list(map(cell, first.tolist() if real else first.astype(np.int64).tolist())), dtype=object)
    return cells[np.cumsum(changed) - 1].tolist()


def write_header(path: Path, columns: Sequence[str]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(_quote(c) for c in columns) + "\n")


class CsvRecorder:
    """Append rows to a CSV file, in-process or through a writer process (`background`, numbers only).

    `types` are the FMI types of the columns after time (default: all Real); String columns come last."""

    def __init__(self, path: Path, columns: Sequence[str], *, types: Sequence[str] | None = None,
                 background: bool = False) -> None:
        self.path = Path(path)
        self.columns = ["time", *columns]
        types = list(types) if types is not None else ["Real"] * len(columns)
        self.kinds = "".join(KIND[t] for t in types if t != "String")
        self.text_columns = sum(1 for t in types if t == "String")
        self.ncols = 1 + len(self.kinds)  # the number columns, time included
        write_header(self.path, self.columns)
        self.rows = 0
        self._proc: subprocess.Popen | None = None
        self._file = None
        if background and not self.text_columns:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "orchestrator.engine.recorder", str(self.path), str(self.ncols),
                 self.kinds or "-"], stdin=subprocess.PIPE, start_new_session=True)  # Ctrl-C reaches the master only
        else:
            self._file = open(self.path, "a", encoding="utf-8", newline="\n")

    def write_block(self, block: np.ndarray, texts: np.ndarray | None = None) -> None:
        """Append the rows of `block` (shape (n, number columns + 1), time first) and their `texts`."""
        if len(block) == 0:
            return
        self.rows += len(block)
        if self._proc is not None:
            try:
                stdin = self._proc.stdin
                assert stdin is not None  # Popen(stdin=PIPE)
                stdin.write(np.ascontiguousarray(block, dtype=np.float64).tobytes())
                stdin.flush()
            except BrokenPipeError:
                raise SimulationError(f"the results writer for {self.path} stopped "
                                      f"(exit code {self._proc.poll()})") from None
        else:
            assert self._file is not None, "write_block after close"
            self._file.write(format_rows(block, self.kinds, texts if self.text_columns else None))
            self._file.flush()

    def close(self) -> None:
        if self._proc is not None:
            proc, self._proc = self._proc, None
            try:
                if proc.stdin is not None:  # Popen(stdin=PIPE)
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


def _writer_main(path: str, ncols: int, kinds: str) -> int:
    """The writer process: float64 blocks on stdin -> CSV rows appended to `path`."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the master decides when to stop; we finish the input
    row_bytes = 8 * ncols
    stdin = sys.stdin.buffer
    kinds = "" if kinds == "-" else kinds
    with open(path, "a", encoding="utf-8", newline="\n") as out:
        carry = b""
        while True:
            chunk = stdin.read1(1 << 20) if hasattr(stdin, "read1") else os.read(0, 1 << 20)
            if not chunk:
                break
            data = carry + chunk
            whole = len(data) - len(data) % row_bytes
            carry = data[whole:]
            if whole:
                out.write(format_rows(np.frombuffer(data[:whole], dtype=np.float64).reshape(-1, ncols), kinds))
                out.flush()
    return 0


def read_results(path: Path, columns: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """results.csv as {column: array}: numbers as float arrays, String columns as object arrays of str.

    `columns`: read only these (and 'time'); names the file lacks are left out. Numbers are parsed by numpy
    (fast), texts by the csv module; tolerant to a missing last newline."""
    path = Path(path)
    with open(path, encoding="utf-8") as f:
        header = next(csv.reader([f.readline()]), [])
        first = f.readline()
    wanted = [i for i, name in enumerate(header) if columns is None or name == "time" or name in set(columns)]

    def numbers(usecols: list[int]) -> np.ndarray:
        with warnings.catch_warnings():  # a run that failed before its first row leaves only the header
            warnings.simplefilter("ignore", UserWarning)
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, dtype=float, encoding="utf-8",
                              usecols=usecols, quotechar='"')
        return data if data.size else np.empty((0, len(usecols)))

    if '"' not in first:
        data = numbers(wanted)
        return {header[i]: data[:, j] for j, i in enumerate(wanted)}
    with open(path, encoding="utf-8", newline="") as f:  # quoted cells are Strings, the others numbers
        reader = csv.reader(f, quoting=csv.QUOTE_NONNUMERIC)
        next(reader, None)
        row = next(reader, [])
    text = [i for i, cell in enumerate(row) if isinstance(cell, str)]
    out = {}
    number_columns = [i for i in wanted if i not in text]
    if number_columns:
        data = numbers(number_columns)
        out.update({header[i]: data[:, j] for j, i in enumerate(number_columns)})
    text_columns = [i for i in wanted if i in text]
    if text_columns:
        with open(path, encoding="utf-8", newline="") as f:
            rows = csv.reader(f)
            next(rows, None)
            cells = list(map(itemgetter(*text_columns), rows))
        if len(text_columns) == 1:
            out[header[text_columns[0]]] = np.array(cells, dtype=object)
        else:
            for j, i in enumerate(text_columns):
                out[header[i]] = np.array([row[j] for row in cells], dtype=object)
    return {header[i]: out[header[i]] for i in wanted}


if __name__ == "__main__":
    sys.exit(_writer_main(sys.argv[1], int(sys.argv[2]), sys.argv[3]))
