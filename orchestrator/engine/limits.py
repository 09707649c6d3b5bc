"""The one check of a run's rows: non-finite outputs and outputs out of their limits (a diverging run).

Used by our master on each block of rows and by the other engines (orchestrator.adapters) on theirs,
so that every engine stops a run with the same message at the same row.
"""

from __future__ import annotations

import math
from fnmatch import fnmatchcase
from typing import Iterable, Mapping, Sequence

import numpy as np

from ..errors import DivergedError

Limits = Mapping[str, tuple[float, float]]  # pattern -> (min, max)


def resolve_limits(outputs: Iterable[str], limits: Limits | None) -> list[tuple[str, float, float]]:
    """(output, min, max) for every output that a pattern of `limits` matches (None: no limits)."""
    if not limits:
        return []
    return [(name, lo, hi) for name in outputs for pattern, (lo, hi) in limits.items() if fnmatchcase(name, pattern)]


class LimitChecker:
    """Finds the first faulty row of a block: a non-finite value in any column, or a limit left.

    `columns` are the names of the block's value columns (column 0 of a block is time); `limits` are
    (name, min, max) of some of them; `units` gives each name's unit for the message.
    """

    def __init__(self, columns: Sequence[str], limits: Sequence[tuple[str, float, float]],
                 units: Mapping[str, str | None] | None = None) -> None:
        self.columns = list(columns)
        slot = {name: 1 + i for i, name in enumerate(self.columns)}
        self._slot = slot
        self.limits = [(slot[name], lo, hi, name) for name, lo, hi in limits]
        self.units = dict(units or {})

    def first_fault(self, rows: np.ndarray) -> tuple[int, DivergedError] | None:
        """(row index, error) of the first faulty row of `rows` (shape (n, 1 + columns)), or None.

        At one row a non-finite value wins over a limit; among non-finite values the first column (in
        propagation order: the source, not what it fed).
        """
        faults: list[tuple[int, str, tuple[float, float] | None]] = []  # (row, column, limits; None: not finite)
        bad = ~np.isfinite(rows[:, 1:])
        if bad.any():
            r = int(np.argmax(bad.any(axis=1)))
            faults.append((r, self.columns[int(np.argmax(bad[r]))], None))
        for col, lo, hi, name in self.limits:
            v = rows[:, col]
            out = ~((v >= lo) & (v <= hi))
            if out.any():
                faults.append((int(np.argmax(out)), name, (lo, hi)))
        if not faults:
            return None
        r, name, bounds = min(faults, key=lambda f: (f[0], f[2] is not None))
        return r, self.error(name, float(rows[r, self._slot[name]]), float(rows[r, 0]), bounds)

    def error(self, name: str, value: float, time: float, bounds: tuple[float, float] | None) -> DivergedError:
        comp, _, var = name.partition(".")
        if bounds is None or not math.isfinite(value):
            return DivergedError(f"is {value} (not finite)", component=comp, variable=var, time=time)
        unit = self.units.get(name) or ""
        degrees = f" = {math.degrees(value):.4g} deg" if unit == "rad" else ""
        return DivergedError(f"left its limits [{bounds[0]:g}, {bounds[1]:g}] {unit} with {value:.6g} {unit}"
                             f"{degrees} (diverging flight; see --limit)", component=comp, variable=var, time=time)
