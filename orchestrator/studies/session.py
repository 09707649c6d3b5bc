"""The worker side of every study: a system packed once, loaded once per process, its FMU instances kept
between cases; one case in, one row of metrics out.

The same `WorkerSession` serves the serial executor (this process), process pools and Dask workers. Only
case dicts go to the workers and only rows come back; FMU objects never leave their process. A case that
fails (a bad name or value, an FMU error, a diverging flight) is a row with its status and message.
"""

from __future__ import annotations

import atexit
import hashlib
import json
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..engine.result import SimulationResult, status_of
from ..engine.simulation import Simulation
from ..errors import QuadcosimError, SimulationError
from ..project import load_system, run_settings
from ..ssp.writer import pack
from ..workfolder import WorkFolder
from .cases import case_id, resolve_assignments
from .command import OuterLoop, outer_loop_of
from .metrics import METRIC_VARIABLES, clean_attitude_errors, metrics_row, result_metrics, with_interface_names


@dataclass(frozen=True)
class SystemArchive:
    """A system packed into one self-contained .ssp, as bytes: what every worker receives once."""

    name: str
    digest: str
    data: bytes


def pack_system(path: Path) -> SystemArchive:
    """The .ssp of an .ssd (packed with everything it references) or the bytes of an .ssp."""
    path = Path(path)
    if path.suffix.lower() == ".ssp":
        data = path.read_bytes()
    else:
        with WorkFolder("pack") as work:
            data = pack(path, work.path / "system.ssp").read_bytes()
    return SystemArchive(path.name, hashlib.sha256(data).hexdigest(), data)


class WorkerSession:
    """One loaded system in one process, with its FMU instances kept between cases (one Simulation per
    distinct run settings)."""

    def __init__(self, archive: SystemArchive, parent: Path | None = None) -> None:
        self.folder = WorkFolder("worker", parent)
        ssp = self.folder.path / "system.ssp"
        ssp.write_bytes(archive.data)
        self.system = load_system(ssp, self.folder.path / "fmus")
        self.sims: dict[tuple, Simulation] = {}
        self.lock = threading.Lock()  # the instances serve one case at a time
        self.baselines: OrderedDict[str, Any] = OrderedDict()  # baseline id -> its clean attitude errors (or None)
        self.metric_record = [name for name in self.system.output_names() if name.split(".", 1)[1] in METRIC_VARIABLES]

    def simulation(self, settings: dict[str, Any], overrides: dict[str, Any] | None = None) -> Simulation:
        """The kept Simulation for these settings (stop time, step, algorithm, record, limits); a new one starts
        with `overrides` (its sample periods are checked against the step with them)."""
        record = settings.get("record", "metrics")
        mapped = [o for o in settings.get("map", {}) if o not in self.metric_record]  # a block of other names
        patterns = ((self.metric_record + mapped) or None) if record == "metrics" else record
        limits = settings.get("limits")
        isolate = settings.get("isolate", False)
        isolate = isolate if isinstance(isolate, bool) else tuple(isolate)
        periods = dict(settings.get("sample_periods", {}))
        key = (settings["stop_time"], settings["step"], settings["algorithm"],
               None if patterns is None else tuple(patterns),
               None if limits is None else tuple(sorted((k, tuple(v)) for k, v in limits.items())),
               isolate, settings.get("step_timeout"), tuple(sorted(periods.items())))
        if key not in self.sims:
            self.sims[key] = Simulation(self.system, run_settings(
                stop_time=settings["stop_time"], step=settings["step"], algorithm=settings["algorithm"],
                record=None if patterns is None else list(patterns), limits=limits, overrides=dict(overrides or {}),
                isolate=isolate, step_timeout=settings.get("step_timeout"), sample_periods=periods),
                metrics=result_metrics)
        return self.sims[key]

    def simulate(self, assignments: dict[str, Any], settings: dict[str, Any], origin: str = "sweep",
                 output: Path | None = None) -> SimulationResult:
        """Run one case on the kept instances (reset first when they ran before); a run that fails or
        diverges is a result with that status. Raises InputError for a bad name or value."""
        with self.lock:
            overrides = resolve_assignments(self.system, assignments)
            sim = self.simulation(settings, overrides)
            sim.set_overrides(overrides, what=origin)  # instances untouched
            return sim.run(output=output, check=False)

    def outer_loop(self, assignments: dict[str, Any]) -> OuterLoop | None:
        """The position loop of a case (orchestrator.studies.command), for its noise-free command."""
        return outer_loop_of(self.system, resolve_assignments(self.system, assignments))

    def baseline_errors(self, assignments: dict[str, Any], settings: dict[str, Any]) -> Any:
        """The clean attitude errors of the baseline run with `assignments`, flown once per process and kept (the
        cases of a sweep share few baselines: one per seed and controller); None when it failed."""
        key = case_id(assignments, {k: settings[k] for k in ("stop_time", "step", "algorithm")})
        if key in self.baselines:
            self.baselines.move_to_end(key)
            return self.baselines[key]
        result = self.simulate(assignments, settings, settings.get("origin", "sweep"))
        errors = clean_attitude_errors(result.data, self.outer_loop(assignments)) if result.error is None else None
        self.remember_baseline(assignments, settings, errors)
        return errors

    def remember_baseline(self, assignments: dict[str, Any], settings: dict[str, Any], errors: Any) -> None:
        """Keep a baseline run's clean attitude errors (a case that is itself the baseline of others)."""
        self.baselines[case_id(assignments, {k: settings[k] for k in ("stop_time", "step", "algorithm")})] = errors
        while len(self.baselines) > _MAX_BASELINES:
            self.baselines.popitem(last=False)

    def close(self) -> None:
        self.baselines.clear()
        for sim in self.sims.values():
            try:
                sim.close()
            except Exception:  # closing is best effort: the process is going away
                pass
        self.sims.clear()
        self.system.close()
        self.folder.close()


_SESSIONS: "OrderedDict[str, WorkerSession]" = OrderedDict()
_SESSIONS_LOCK = threading.Lock()
_MAX_SESSIONS = 4  # systems kept per process (a long-lived cluster may serve several sweeps)
_MAX_BASELINES = 64  # baseline runs kept per system (3 x 10001 floats each)


def session_for(archive: SystemArchive, parent: Path | None = None) -> WorkerSession:
    """This process's session of `archive`, loaded on first use (the FMUs are extracted once per process)."""
    with _SESSIONS_LOCK:
        if archive.digest in _SESSIONS:
            _SESSIONS.move_to_end(archive.digest)
            return _SESSIONS[archive.digest]
        session = WorkerSession(archive, parent)
        _SESSIONS[archive.digest] = session
        while len(_SESSIONS) > _MAX_SESSIONS:
            _, old = _SESSIONS.popitem(last=False)
            old.close()
        return session


def close_sessions() -> None:
    """Close every session of this process (its instances, FMUs and work folder)."""
    with _SESSIONS_LOCK:
        while _SESSIONS:
            _, session = _SESSIONS.popitem()
            session.close()


atexit.register(close_sessions)  # a worker process that ends normally leaves no folder behind


def run_case(archive: SystemArchive, case: dict[str, Any], settings: dict[str, Any],
             parent: Path | None = None) -> dict[str, Any]:
    """Run one case where this function executes (a worker or this process): a row of metrics.

    `case` has 'index', 'id', 'assignments' and optionally 'output' (write results.csv there, and
    metrics.json beside it, labelled with case['label']), 'settings' (its own, e.g. its step) and 'baseline'
    (the assignments of the run it is compared with: the difference metrics, orchestrator.studies.metrics). `settings` has 'stop_time', 'step', 'algorithm',
    'metrics' (names to return), and optionally 'record' ('metrics' | None for every output | patterns),
    'limits' (None: the project's), 'origin' (names the values in messages), 'isolate' and 'step_timeout'
    (FMUs each in a process of its own, engine/isolation.py), 'map' ('Component.output' -> the interface's
    variable the metrics read it as) and 'sample_periods' ('Component' -> its sample-period parameter).
    Never raises for a failing case: the row then has status 'diverged', 'failed', 'crashed' or 'timed out' (an
    isolated FMU's process ended or hung: its instances are replaced before the next case) and the message.
    """
    wall0 = time.perf_counter()
    settings = {**settings, **case.get("settings", {})}  # a case may have its own step
    row: dict[str, Any] = {"case": case["index"], "case_id": case["id"]}
    output = Path(case["output"]) if case.get("output") else None
    if output is not None:
        output.parent.mkdir(parents=True, exist_ok=True)
    metrics: dict[str, float] = {}
    try:
        session = session_for(archive, parent)
        baseline = case.get("baseline")
        reference = session.baseline_errors(baseline, settings) if baseline is not None else None
        result = session.simulate(case["assignments"], settings, settings.get("origin", "sweep"), output)
        error = result.error
        row.update(status=result.status, rows=result.rows)
        if error is None:
            data = with_interface_names(result.data, settings.get("map", {}))  # a block of other names
            outer = session.outer_loop(case["assignments"])
            if baseline is None and case.get("is_baseline"):  # the baseline itself: a difference of 0
                reference = clean_attitude_errors(data, outer)
                session.remember_baseline(case["assignments"], settings, reference)
            metrics = metrics_row(data, outer, reference)
            row.update(message="", **{m: metrics[m] for m in settings["metrics"]})
        else:
            row.update(message=error.describe(), reason=_where(error), failed_at_s=error.time)
    except QuadcosimError as error:
        row.update(status=status_of(error) if isinstance(error, SimulationError) else "failed",
                   message=error.describe(), reason=_where(error),
                   failed_at_s=getattr(error, "time", None))
    except Exception as error:  # an FMU or library error: recorded, not fatal to the study
        row.update(status="failed", message=f"{type(error).__name__}: {error}", reason=f"{type(error).__name__}: {error}")
    row["wall_s"] = time.perf_counter() - wall0
    if output is not None and output.exists():
        (output.parent / "metrics.json").write_text(json.dumps(
            {"case": case.get("label", case["index"]), "status": row["status"], "message": row.get("reason", ""),
             "failed_at_s": row.get("failed_at_s"), **metrics}, indent=2) + "\n")
    return row


def _where(error: QuadcosimError) -> str:
    """'Component.variable reason' of a run's error (its time is reported on its own)."""
    if isinstance(error, SimulationError):
        return f"{'.'.join(p for p in (error.component, error.variable) if p)} {error.reason}".strip()
    return error.describe()
