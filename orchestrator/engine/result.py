"""What a run returns: its rows as a structured numpy array, its status and error, and its settings."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import DivergedError, FmuCrashError, FmuTimeoutError, SimulationError
from .schedule import Stage

STATUSES = ("ok", "diverged", "failed", "crashed", "timed out")


def status_of(error: BaseException | None) -> str:
    """'ok', 'diverged' (a DivergedError: non-finite or out of limits), 'crashed' or 'timed out' (an isolated
    FMU's process ended, or a call into it passed the step timeout) or 'failed' (any other error)."""
    if error is None:
        return "ok"
    if isinstance(error, DivergedError):
        return "diverged"
    if isinstance(error, FmuCrashError):
        return "crashed"
    return "timed out" if isinstance(error, FmuTimeoutError) else "failed"


@dataclass
class SimulationResult:
    """One run: `values` ('time', then 'Component.variable'; what fmpy.util.plot_result and write_csv take,
    None when the rows were not kept), `status` ok | diverged | failed | crashed | timed out with its `error`
    (component, variable, time), the effective settings, wall time, and `metrics()`.

    A failed run still carries every row computed before the fault (the faulty row is the last one).
    """

    values: np.ndarray | None
    columns: list[str]
    rows: int
    final_time: float
    wall_seconds: float
    status: str
    error: SimulationError | None
    settings: dict[str, Any]
    stages: list[Stage] = field(default_factory=list, repr=False)
    csv: Path | None = None
    metrics_function: Callable[["SimulationResult"], Any] | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def algorithm(self) -> str:
        return self.settings["algorithm"]

    @property
    def step(self) -> float:
        return self.settings["step"]

    @property
    def stop_time(self) -> float:
        return self.settings["stop_time"]

    @property
    def data(self) -> dict[str, np.ndarray]:
        """The kept rows as {'time': array, 'Component.variable': array, ...} (views, no copy)."""
        if self.values is None:
            raise ValueError("the rows of this run were not kept (run with keep=True)")
        return {name: self.values[name] for name in self.values.dtype.names or ()}

    def __getitem__(self, name: str) -> np.ndarray:
        if self.values is None:
            raise KeyError(f"{name!r}: the rows of this run were not kept")
        return self.values[name]

    def metrics(self) -> Any:
        """The run's metrics: the project's (e.g. tracking and chattering) where a metrics function was
        given; raises ValueError when the rows were not kept or no metrics function applies."""
        if self.metrics_function is None:
            raise ValueError("no metrics function was given to this run")
        return self.metrics_function(self)
