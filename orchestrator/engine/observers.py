"""Receivers of a run's rows, on one protocol: results.csv as the run goes, the rows in memory, a callback.

The master hands each observer blocks of rows after checking them: `block` (float64, shape (n, 1 + number
columns), time in column 0; Integer, Enumeration and Boolean values are exact in it) and, when String
outputs are recorded, `texts` (object array, shape (n, string columns)). A failed or interrupted run has
handed over every row computed before the fault.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Callable, Protocol, Sequence

import numpy as np

from ..errors import InputError
from .recorder import BACKGROUND_MIN_ROWS, CsvRecorder

if TYPE_CHECKING:
    import pyarrow.parquet as pq


#: numpy dtypes of the recorded columns in a structured array (fmpy's own choice for Real, Integer, Boolean)
DTYPE = {"Real": np.float64, "Integer": np.int32, "Enumeration": np.int32, "Boolean": np.bool_, "String": object}


class Observer(Protocol):
    """What a run calls: start once, rows for every block, close at the end (also after a fault).

    `columns` are the recorded outputs (numbers first, then strings) and `types` their FMI types."""

    def start(self, columns: Sequence[str], expected_rows: int, types: Sequence[str]) -> None: ...

    def rows(self, block: np.ndarray, texts: np.ndarray | None = None) -> None: ...

    def close(self) -> None: ...


def structured(block: np.ndarray, texts: np.ndarray | None, columns: Sequence[str],
               types: Sequence[str]) -> np.ndarray:
    """Rows as the structured array fmpy uses: 'time', then each column with the dtype of its FMI type."""
    dtype = np.dtype([("time", np.float64)] + [(name, DTYPE[t]) for name, t in zip(columns, types)])
    out = np.zeros(len(block), dtype=dtype)  # np.empty fills object fields one by one: 40x slower
    out["time"] = block[:, 0]
    numbers = [(name, t) for name, t in zip(columns, types) if t != "String"]
    for j, (name, _) in enumerate(numbers):
        out[name] = block[:, 1 + j]
    strings = [name for name, t in zip(columns, types) if t == "String"]
    for j, name in enumerate(strings):
        out[name] = texts[:, j] if texts is not None else ""
    return out


class CsvObserver:
    """results.csv: 'time', then one column per recorded output; long runs format it in a writer process."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.recorder: CsvRecorder | None = None

    def start(self, columns: Sequence[str], expected_rows: int, types: Sequence[str]) -> None:
        self.recorder = CsvRecorder(self.path, columns, types=types,
                                    background=expected_rows >= BACKGROUND_MIN_ROWS)

    def rows(self, block: np.ndarray, texts: np.ndarray | None = None) -> None:
        assert self.recorder is not None, "rows before start"
        self.recorder.write_block(block, texts)

    def close(self) -> None:
        if self.recorder is not None:
            recorder, self.recorder = self.recorder, None
            recorder.close()


class MemoryObserver:
    """The rows kept in memory: one array of the expected size, filled block by block (grown if a run hands
    over more), so that the structured result of an all-Real run is a view of it, not a copy.

    Parameters: `columns` keep only these recorded columns (and the time), e.g. those a run's metrics and
    figures read, so that a long run keeps a fraction of its rows in memory; None keeps every column."""

    def __init__(self, columns: Sequence[str] | None = None) -> None:
        self.wanted = None if columns is None else set(columns)
        self.kept = np.empty((0, 1))
        self.kept_texts: np.ndarray | None = None  # the String columns' cells, when there are any
        self.count = 0
        self.columns: list[str] = []  # the kept columns, numbers first as the block has them, then Strings
        self.types: list[str] = []
        self._numbers: np.ndarray | None = None  # the block's columns kept (None: all)
        self._texts: np.ndarray | None = None

    def start(self, columns: Sequence[str], expected_rows: int, types: Sequence[str]) -> None:
        rows = max(expected_rows, 1)
        numbers = [(c, t) for c, t in zip(columns, types) if t != "String"]
        strings = [(c, t) for c, t in zip(columns, types) if t == "String"]
        if self.wanted is None:
            kept_numbers, kept_strings = numbers, strings
            self._numbers = self._texts = None
        else:
            kept_numbers = [(c, t) for c, t in numbers if c in self.wanted]
            kept_strings = [(c, t) for c, t in strings if c in self.wanted]
            self._numbers = np.array([0] + [1 + i for i, (c, _) in enumerate(numbers) if c in self.wanted],
                                     dtype=np.intp)
            self._texts = np.array([i for i, (c, _) in enumerate(strings) if c in self.wanted], dtype=np.intp)
        self.columns = [c for c, _ in kept_numbers + kept_strings]
        self.types = [t for _, t in kept_numbers + kept_strings]
        self.kept = np.empty((rows, 1 + len(kept_numbers)))
        self.kept_texts = np.empty((rows, len(kept_strings)), dtype=object) if kept_strings else None
        self.count = 0

    def rows(self, block: np.ndarray, texts: np.ndarray | None = None) -> None:
        end = self.count + len(block)
        if end > len(self.kept):
            size = max(end, 2 * len(self.kept))
            self.kept = _grown(self.kept, self.count, size)
            if self.kept_texts is not None:
                self.kept_texts = _grown(self.kept_texts, self.count, size)
        self.kept[self.count:end] = block if self._numbers is None else block[:, self._numbers]
        if texts is not None and self.kept_texts is not None:
            self.kept_texts[self.count:end] = texts if self._texts is None else texts[:, self._texts]
        self.count = end

    def close(self) -> None:
        pass

    def structured(self, columns: Sequence[str] | None = None, types: Sequence[str] | None = None) -> np.ndarray:
        """Every kept row as a structured array (see `structured`); a view of the kept rows when every column
        is Real. `columns` and `types` default to the kept ones (those given to `start`, or the subset)."""
        columns = self.columns if columns is None or self.wanted is not None else columns
        types = self.types if types is None or self.wanted is not None else types
        block = self.kept[:self.count]
        if all(t == "Real" for t in types):
            dtype = np.dtype([("time", np.float64)] + [(name, np.float64) for name in columns])
            return np.ascontiguousarray(block).view(dtype).reshape(len(block))
        texts = None if self.kept_texts is None else self.kept_texts[:self.count]
        return structured(block, texts, columns, types)


def _grown(kept: np.ndarray, count: int, size: int) -> np.ndarray:
    """`kept` with room for `size` rows, its first `count` rows kept."""
    grown = np.empty((size,) + kept.shape[1:], dtype=kept.dtype)
    grown[:count] = kept[:count]
    return grown


class RowCallback:
    """Calls `on_row(t, values)` for every row (the numbers, then the strings)."""

    def __init__(self, on_row: Callable[[float, list], None]) -> None:
        self.on_row = on_row

    def start(self, columns: Sequence[str], expected_rows: int, types: Sequence[str]) -> None:
        pass

    def rows(self, block: np.ndarray, texts: np.ndarray | None = None) -> None:
        for i, r in enumerate(block.tolist()):
            self.on_row(r[0], r[1:] if texts is None else r[1:] + list(texts[i]))

    def close(self) -> None:
        pass


class ParquetObserver:
    """results.parquet: the same columns with their FMI types (float64, int32, bool, string), a row group per
    block, and a provenance block in the file's metadata (key b"quadcosim"): what was run, with which files
    and packages. Needs pyarrow (the `parquet` extra)."""

    ARROW = {"Real": "float64", "Integer": "int32", "Enumeration": "int32", "Boolean": "bool_", "String": "string"}

    def __init__(self, path: Path, provenance: dict | None = None) -> None:
        try:
            import pyarrow  # noqa: F401
        except ModuleNotFoundError:
            raise InputError(f"{path}: writing Parquet needs pyarrow, in quadcosim's 'parquet' extra: "
                             "pip install 'quadcosim[parquet]'") from None
        self.path = Path(path)
        self.provenance = provenance or {}
        self.writer: pq.ParquetWriter | None = None

    def start(self, columns: Sequence[str], expected_rows: int, types: Sequence[str]) -> None:
        import json

        import pyarrow as pa
        import pyarrow.parquet as pq

        self.columns, self.types = list(columns), list(types)
        fields = [pa.field("time", pa.float64())] + [pa.field(n, getattr(pa, self.ARROW[t])()) for n, t in
                                                     zip(columns, types)]
        meta: dict[bytes | str, bytes | str] = {b"quadcosim": json.dumps(self.provenance, sort_keys=True, default=str).encode()}
        self.schema = pa.schema(fields, metadata=meta)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.writer = pq.ParquetWriter(str(self.path), self.schema)

    def rows(self, block: np.ndarray, texts: np.ndarray | None = None) -> None:
        import pyarrow as pa

        table = structured(block, texts, self.columns, self.types)
        arrays = [pa.array(table[name], type=self.schema.field(name).type) for name in table.dtype.names or ()]
        assert self.writer is not None, "rows before start"
        self.writer.write_table(pa.Table.from_arrays(arrays, schema=self.schema))

    def close(self) -> None:
        if self.writer is not None:
            writer, self.writer = self.writer, None
            writer.close()


def observer_for(path: Path, provenance: dict | None = None) -> CsvObserver | ParquetObserver:
    """The file observer for `path`: Parquet for a .parquet name, CSV otherwise."""
    return ParquetObserver(path, provenance) if Path(path).suffix.lower() == ".parquet" else CsvObserver(path)


def read_parquet(path: Path, columns: Sequence[str] | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """A results.parquet as ({column: array}, provenance); `columns` as read_results'."""
    import json

    import pyarrow.parquet as pq

    names = None
    if columns is not None:
        present = pq.read_schema(str(path)).names
        names = [n for n in present if n == "time" or n in set(columns)]
    table = pq.read_table(str(path), columns=names)
    meta = table.schema.metadata or {}
    provenance = json.loads(meta[b"quadcosim"]) if b"quadcosim" in meta else {}
    return {name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names}, provenance
