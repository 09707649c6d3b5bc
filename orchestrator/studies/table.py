"""results.csv of a study: one row per finished case, appended, flushed and synced as each case ends.

A row keeps a case's labels, status (ok | diverged | failed), message, wall time and metrics. Reading
gives the rows as text (`read`, what resume compares) or typed (`typed_rows`: numbers as floats).
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..ssp.literals import format_literal

FIXED_COLUMNS = ("case", "case_id", "status", "message", "wall_s")


class ResultTable:
    """results.csv: one row per finished case, appended, flushed and synced as each case ends."""

    def __init__(self, path: Path, columns: list[str]) -> None:
        self.path = Path(path)
        self.columns = columns

    def read(self) -> list[dict[str, str]]:
        """The complete rows on disk (a row cut short by a crash is dropped)."""
        if not self.path.exists():
            return []
        with open(self.path, newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header is None:
                return []
            if header != self.columns:
                raise InputError("was written by a different sweep (its columns differ): use another --out, "
                                 "or run without --resume to start again", file=self.path)
            return [dict(zip(header, r)) for r in reader if len(r) == len(header)]

    def start(self, keep: list[dict[str, str]]) -> None:
        """Begin the file with `keep` (rewritten atomically, so a half-written row disappears)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".csv.part")
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(self.columns)
            for row in keep:
                w.writerow([row.get(c, "") for c in self.columns])
        tmp.replace(self.path)
        self._file = open(self.path, "a", newline="", encoding="utf-8")
        self._writer = csv.writer(self._file)

    def append(self, row: dict[str, Any]) -> None:
        self._writer.writerow([_cell(row.get(c, "")) for c in self.columns])
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        f = getattr(self, "_file", None)
        if f is not None and not f.closed:
            f.close()


def _cell(value: Any) -> str:
    return format_literal(value)  # floats with repr: they round-trip exactly




def typed(value: str) -> Any:
    """A cell of results.csv as a number where it is one (int, float or NaN for an empty metric), else text."""
    if value == "":
        return math.nan
    try:
        return int(value)
    except ValueError:
        pass
    try:
        return float(value)
    except ValueError:
        return value


def typed_rows(rows: list[dict[str, str]], text_columns: tuple[str, ...] = ("case_id", "status", "message", "set")
               ) -> list[dict[str, Any]]:
    """The rows with every cell but `text_columns` (and labels that are names) as numbers."""
    out = []
    for r in rows:
        out.append({k: (v if k in text_columns else typed(v)) for k, v in r.items()})
    return out
