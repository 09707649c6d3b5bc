"""A parameter sweep: every case of a sweep file (orchestrator.studies.spec) run by an executor, one row
per case appended to DIR/results.csv as it finishes.

Execution: by default on Dask, a LocalCluster of this machine's cores (processes with one thread each);
a scheduler address uses an existing cluster as it is; `serial` runs in this process and `processes` on a
local pool. The system is packed into one self-contained .ssp, sent to every worker once; each worker
process extracts and loads it once and keeps its FMU instances between cases (fmi2Reset, then
initialization with the case's values). Only case dicts go to the workers and only metric rows come back.
A case that fails (a bad name or value, an FMU error, a diverging flight) is recorded with its status and
message and the sweep goes on; with `isolate` (the sweep file's or the caller's) an FMU that crashes or hangs
takes only its own process down: the case is recorded as crashed or timed out, and the worker goes on with new
instances. Rows are flushed and synced per case; `resume` skips the cases already in
results.csv (a case is identified by a hash of its values and the run settings).
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..engine.progress import Progress
from ..engine.simulation import Simulation
from ..errors import InputError, did_you_mean
from ..project import load_system
from ..project import run_settings as project_settings
from .cases import cases_of, resolve_assignments, run_settings
from .executors import execute
from .metrics import check_metrics, interface_name
from .session import SystemArchive, pack_system
from .spec import SweepSpec, read_spec
from .table import FIXED_COLUMNS, ResultTable, typed_rows

log = logging.getLogger(__name__)


@dataclass
class SweepResult:
    """What a sweep did: its table (results.csv), counts, wall time, and every row with typed values
    (metrics and numeric labels as numbers; NaN where a failed case has no metric)."""

    spec: SweepSpec
    table: Path
    total: int
    skipped: int
    ran: int
    failed: int
    wall_seconds: float
    meta: dict[str, Any] = field(default_factory=dict)
    text_rows: list[dict[str, str]] = field(default_factory=list, repr=False)
    report: Path | None = None

    @property
    def rows(self) -> list[dict[str, Any]]:
        return typed_rows(self.text_rows)

    @property
    def ok(self) -> int:
        return sum(1 for r in self.text_rows if r["status"] == "ok")


def run_sweep(spec_path: Path, out_dir: Path, *, executor: str = "dask", scheduler: str | None = None,
              workers: int | None = None, resume: bool = False, retry_failed: bool = False,
              stop_time: float | None = None, step: float | None = None, progress: bool = False,
              command: str | None = None, isolate: bool | list[str] | None = None,
              step_timeout: float | None = None) -> SweepResult:
    """Run the cases of a sweep file not yet in out_dir/results.csv.

    Parameters: `executor` serial | processes | dask (a `scheduler` address implies dask); `workers` the size
    of the pool or local cluster; `resume` keep the rows already in results.csv (with `retry_failed`, run the
    failed ones again); `stop_time`, `step` override the sweep file's; `progress` a bar over cases on stderr;
    `command` the command line recorded in sweep.json; `isolate`, `step_timeout` override the sweep file's (FMUs
    each in a process of its own; they change no result, so they are not part of a case's id).
    Returns: the SweepResult. Raises: InputError for a bad sweep file or when no case can run.
    """
    spec = read_spec(spec_path)
    if stop_time is not None:
        spec.stop_time = stop_time
    if step is not None:
        spec.step = step
    if isolate is not None:
        spec.isolate = isolate
    if step_timeout is not None:
        spec.step_timeout = step_timeout
    if scheduler:
        executor = "dask"
    settings = run_settings(spec)
    cases = cases_of(spec)
    out_dir = Path(out_dir)
    columns = list(FIXED_COLUMNS) + spec.label_columns + spec.metrics + ["set"]
    table = ResultTable(out_dir / "results.csv", columns)
    keep: list[dict[str, str]] = []
    if resume:
        ids = {c["id"] for c in cases}
        keep = [r for r in table.read() if r["case_id"] in ids and (r["status"] == "ok" or not retry_failed)]
    done = {r["case_id"] for r in keep}
    todo = [c for c in cases if c["id"] not in done]

    archive = pack_system(spec.system)
    meta_path = out_dir / "sweep.json"
    meta = _read_meta(meta_path) if resume else {}
    if resume and meta.get("system_sha256") not in (None, archive.digest) and todo:
        log.warning("warning: %s has changed since the rows in %s were computed", spec.system, table.path)
    _precheck(spec, archive, todo)

    out_dir.mkdir(parents=True, exist_ok=True)
    copy = out_dir / "sweep.toml"
    if not (copy.exists() and copy.samefile(spec.path)):
        shutil.copyfile(spec.path, copy)  # what was run, next to its results
    by_case = {c["id"]: c for c in cases}
    worker_settings = dict(settings, metrics=spec.metrics, origin=spec.path.name, isolate=spec.isolate,
                           step_timeout=spec.step_timeout, map=spec.output_map, sample_periods=spec.sample_periods)
    meter = Progress(0, len(todo), "sweep", describe=lambda n: f"{int(n)}/{len(todo)} cases") if progress and todo else None
    counts = {"done": 0, "failed": 0}
    if resume and keep:
        log.info("resume: %d of %d cases are already in %s", len(keep), len(cases), table.path)
    table.start(keep)
    wall0 = time.perf_counter()

    def on_result(row: dict[str, Any]) -> None:
        case = by_case[row["case_id"]]
        table.append(dict(row, **case["labels"], set=json.dumps(case["assignments"], sort_keys=True)))
        counts["done"] += 1
        counts["failed"] += row["status"] != "ok"
        if meter is not None:
            meter(counts["done"], f", {counts['failed']} failed" if counts["failed"] else "")

    try:
        execute(archive, todo, worker_settings, on_result, executor=executor, workers=workers, scheduler=scheduler)
    finally:
        table.close()
        if meter is not None:
            meter.done()
        wall = time.perf_counter() - wall0
        runs = meta.get("runs", [])
        if todo:
            runs.append({"cases": len(todo), "wall_s": round(wall, 2), "serial": executor == "serial",
                         "executor": executor, "scheduler": scheduler,
                         "workers": None if (executor == "serial" or scheduler) else (workers or os.cpu_count()),
                         "command": command})
        meta.update(spec=_relative(spec.path), system=_relative(spec.system), system_sha256=archive.digest,
                    settings=settings, cases=len(cases), runs=runs)
        meta_path.write_text(json.dumps(meta, indent=2) + "\n")
    return SweepResult(spec, table.path, len(cases), len(keep), len(todo), counts["failed"], wall, meta,
                       text_rows=table.read())


def _isolate(value: bool | list[str] | tuple[str, ...]) -> bool | tuple[str, ...]:
    return value if isinstance(value, bool) else tuple(value)


def _relative(path: Path) -> str:
    try:
        return os.path.relpath(path)
    except ValueError:  # another drive (Windows)
        return str(path)


def _read_meta(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def _precheck(spec: SweepSpec, archive: SystemArchive, cases: list[dict]) -> None:
    """Check every case's names and values against the FMUs before anything runs, and that the system has the
    outputs of every metric (mapped ones under their interface names).

    A case with a bad name or value will be recorded as failed; if every case is bad, nothing is run. A metric
    that cannot be computed stops the sweep here (InputError naming the variable it misses).
    """
    if not cases:
        return
    with load_system(spec.system) as system:
        outputs = system.output_names()
        for output in spec.output_map:
            if output not in outputs:
                raise InputError(f"[map] {output}: no such output{did_you_mean(output, outputs)}", file=spec.path)
        check_metrics(spec.metrics, outputs + [interface_name(o, v) for o, v in spec.output_map.items()],
                      f"{spec.system.name}", file=spec.path)
        sim = Simulation(system, project_settings(stop_time=spec.stop_time, step=spec.step, algorithm=spec.algorithm,
                                                  isolate=_isolate(spec.isolate), step_timeout=spec.step_timeout,
                                                  sample_periods=dict(spec.sample_periods)))
        problems: dict[str, list[int]] = {}
        for case in cases:
            try:
                sim.set_overrides(resolve_assignments(system, case["assignments"]), what=spec.path.name)
            except InputError as error:
                problems.setdefault(error.describe(), []).append(case["index"])
    if problems:
        bad = sum(len(v) for v in problems.values())
        if bad == len(cases):
            raise InputError("no case can run:\n  " + "\n  ".join(problems), file=spec.path)
        for message, indices in problems.items():
            log.warning("warning: %d case%s will be recorded as failed: %s", len(indices),
                        "s" if len(indices) > 1 else "", message)


__all__ = ["SweepResult", "run_sweep"]
