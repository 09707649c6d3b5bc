"""`quadcosim sweep SPEC.toml`: run every case of a parameter sweep on Dask, a table row per case, and a report.

A sweep file (TOML) names a base system, the run settings, the variables to vary and the metrics:

    title = "Boundary-layer width x switching gain"
    system = "../SystemStructure.ssd"     # .ssd or .ssp, relative to this file
    stop_time = 10.0                      # s (default: the system's)
    step = 1e-3                           # s, communication step (default: the system's)
    metrics = ["rmse_phi_rad", "u2_tv_rate"]   # names of orchestrator.metrics (default: all)

    [set]                                 # values for every case
    "Plant.internal_step" = 1e-3

    [grid]                                # one axis per entry; cases are the product of all axes
    "AttitudeController.width" = [0.001, 0.01, 0.1]
    "AttitudeController.lambda1_*" = [0.5, 1.0, 2.0]   # a pattern sets every matching parameter
    "AttitudeController.switching" = ["sign", "sat"]   # switching functions by name or code

    [grid.wind]                           # a named axis whose levels set several variables together
    calm = {}
    steady = { "Wind.Fx_level" = 0.5 }

    [random]                              # seeded random samples, combined with every grid point
    samples = 20
    seed = 1
    "Plant.m" = { uniform = [0.52, 0.78] }         # also normal = [mean, std], loguniform = [lo, hi],
    "Wind.seed" = { integers = [0, 1000] }         # integers = [lo, hi] (inclusive), choice = [...]

    [[figure]]                            # report figures (default: one per metric over the first axes)
    kind = "lines"                        # lines | heatmap | scatter
    metric = "rmse_phi_rad"
    x = "wind"                            # an axis (scatter: a random variable)
    series = "AttitudeController.switching"   # optional: one line per level (heatmap: y = ...)
    panels = "mismatch"                   # optional: one subplot per level
    where = { "outer loop" = "PD" }       # optional: only these levels; the rest is averaged

Execution: the cases go to a Dask cluster, by default a LocalCluster of this machine's cores
(processes with one thread each); `--scheduler tcp://HOST:PORT` uses an existing cluster as it is.
The system is packed into one self-contained .ssp, sent to every worker once; each worker process
extracts and loads it once and keeps its FMU instances between cases (fmi2Reset, then initialization
with the case's values). Only case dicts go to the workers and only metric rows come back; FMU objects
never leave their process. A case that fails (a bad name or value, an FMU error, a diverging flight) is
recorded with its message and the sweep goes on. Rows are appended to DIR/results.csv as cases finish
(flushed and synced per case); `--resume` skips the cases already in it (a case is identified by a
hash of its values and the run settings).
"""

from __future__ import annotations

import argparse
import atexit
import csv
import dataclasses
import hashlib
import itertools
import json
import math
import os
import shutil
import sys
import tempfile
import textwrap
import threading
import time
import tomllib
from collections import OrderedDict
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from .errors import InputError, QuadcosimError, did_you_mean

# ---- metrics -------------------------------------------------------------------------------------


def metric_names() -> list[str]:
    """Every metric a sweep can collect: the columns of LoopMetrics.as_row() plus the SWEEP_METRICS."""
    from .metrics import TORQUES, Chattering, LoopMetrics

    names = [f.name for f in dataclasses.fields(LoopMetrics) if f.name != "chattering"]
    names += [f"{u}_{f.name}" for u in TORQUES for f in dataclasses.fields(Chattering)]
    return names + list(SWEEP_METRICS)


#: metrics a sweep adds to LoopMetrics: norms over the three axes, and the error once transients are over
SWEEP_METRICS: dict[str, str] = {
    "rmse_position_m": "RMS over the run of the position error vector, sqrt(rmse_x^2 + rmse_y^2 + rmse_z^2)",
    "rmse_attitude_rad": "RMS over the run of the attitude error vector (phi, theta, psi)",
    "rmse_position_last_quarter_m": "RMS of the position error vector over the last quarter of the run (steady state)",
    "rmse_z_last_quarter_m": "RMS of the height error over the last quarter of the run (steady state)",
}

#: output variables the metrics read (recording only these keeps the workers fast)
_METRIC_VARIABLES = {"x", "y", "z", "x_d", "y_d", "z_d", "phi", "theta", "psi", "phi_d", "theta_d", "psi_d",
                     "u2", "u3", "u4", "u2_realised", "u3_realised", "u4_realised"}


def metrics_row(results: dict) -> dict[str, float]:
    """LoopMetrics.as_row() and the SWEEP_METRICS of one run's results ({column: array} with 'time')."""
    import numpy as np

    from .metrics import column, loop_metrics

    row = loop_metrics(results).as_row()
    row["rmse_position_m"] = math.sqrt(row["rmse_x_m"] ** 2 + row["rmse_y_m"] ** 2 + row["rmse_z_m"] ** 2)
    row["rmse_attitude_rad"] = math.sqrt(row["rmse_phi_rad"] ** 2 + row["rmse_theta_rad"] ** 2
                                         + row["rmse_psi_rad"] ** 2)
    t = results["time"]
    late = t >= t[0] + 0.75 * (t[-1] - t[0]) if len(t) else np.zeros(0, bool)
    errors = []
    for axis in ("x", "y", "z"):
        actual, desired = column(results, axis, ("Plant",)), column(results, axis + "_d", ("Reference",))
        errors.append(None if actual is None or desired is None else (actual - desired)[late])
    known = all(e is not None for e in errors) and late.any()
    row["rmse_position_last_quarter_m"] = (float(np.sqrt(np.mean(sum(e * e for e in errors)))) if known
                                           else float("nan"))
    row["rmse_z_last_quarter_m"] = float(np.sqrt(np.mean(errors[2] ** 2))) if known else float("nan")
    return row


# ---- the sweep file ------------------------------------------------------------------------------
@dataclass
class Axis:
    """One dimension of the grid: labelled levels, each a set of 'Component.variable' -> value."""

    name: str
    levels: list[tuple[str, dict[str, Any]]]


@dataclass
class RandomSpec:
    samples: int
    seed: int
    distributions: dict[str, tuple[str, list]]  # 'Component.variable' -> (kind, arguments)


DISTRIBUTIONS = ("uniform", "normal", "loguniform", "integers", "choice")


@dataclass
class SweepSpec:
    path: Path
    title: str
    description: str
    system: Path
    stop_time: float | None
    step: float | None
    algorithm: str
    metrics: list[str]
    fixed: dict[str, Any]
    axes: list[Axis]
    random: RandomSpec | None
    figures: list[dict[str, Any]]
    table_metrics: list[str]

    @property
    def label_columns(self) -> list[str]:
        return [a.name for a in self.axes] + (list(self.random.distributions) if self.random else [])


def _literal(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _check_value(value: Any, where: str) -> Any:
    if isinstance(value, bool) or isinstance(value, (int, str)):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise InputError(f"{where}: {value!r} is not a finite number")
        return value
    raise InputError(f"{where}: {value!r} is not a number, Boolean or name")


def _assignments(table: Any, where: str) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise InputError(f"{where}: expected a table of \"Component.variable\" = value")
    out = {}
    for key, value in table.items():
        if "." not in key:
            raise InputError(f"{where}: {key!r} must be \"Component.variable\" (quote it in TOML)")
        out[key] = _check_value(value, f"{where}, {key}")
    return out


_TOP_KEYS = ("title", "description", "system", "stop_time", "step", "algorithm", "metrics", "set", "grid",
             "random", "figure", "table_metrics")


def read_spec(path: Path) -> SweepSpec:
    """Parse and check a sweep file; every problem is an InputError naming the file and the key."""
    path = Path(path)
    if not path.exists():
        raise InputError("sweep file not found", file=path)
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except tomllib.TOMLDecodeError as error:
        raise InputError(f"not valid TOML: {error}", file=path) from None
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"cannot read the sweep file: {error}", file=path) from None

    def fail(message: str, key: str | None = None) -> InputError:
        return InputError(message, file=path, element=key)

    for key in doc:
        if key not in _TOP_KEYS:
            raise fail(f"unknown key{did_you_mean(key, _TOP_KEYS)}; the keys are {', '.join(_TOP_KEYS)}", key)
    if "system" not in doc or not isinstance(doc["system"], str):
        raise fail("missing the base system: system = \"path/to/file.ssd\" (relative to the sweep file)", "system")
    system = (path.parent / doc["system"]).resolve()
    if not system.exists():
        raise fail(f"the system file {system} does not exist", "system")

    def number(key: str) -> float | None:
        value = doc.get(key)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise fail(f"must be a positive number of seconds (got {value!r})", key)
        return float(value)

    algorithm = doc.get("algorithm", "ordered")
    if algorithm not in ("ordered", "jacobi"):
        raise fail(f"must be \"ordered\" or \"jacobi\" (got {algorithm!r})", "algorithm")

    known = metric_names()

    def metric_list(key: str, default: list[str]) -> list[str]:
        value = doc.get(key, default)
        if not isinstance(value, list) or not all(isinstance(m, str) for m in value) or not value:
            raise fail("must be a list of metric names", key)
        for m in value:
            if m not in known:
                raise fail(f"unknown metric {m!r}{did_you_mean(m, known)}; known metrics: {', '.join(known)}", key)
        return list(dict.fromkeys(value))

    metrics = metric_list("metrics", known)
    fixed = _assignments(doc.get("set", {}), "[set]")

    axes: list[Axis] = []
    grid = doc.get("grid", {})
    if not isinstance(grid, dict):
        raise fail("must be a table", "grid")
    for name, value in grid.items():
        where = f"[grid] {name}"
        if isinstance(value, list):
            if "." not in name:
                raise fail(f"{name!r}: a list axis is keyed by \"Component.variable\" (a named axis is a table)", "grid")
            if not value:
                raise fail(f"{name}: no values", "grid")
            levels = [(_literal(_check_value(v, where)), {name: v}) for v in value]
        elif isinstance(value, dict):
            if not value:
                raise fail(f"{name}: a named axis needs at least one level", "grid")
            levels = [(label, _assignments(level, f"[grid.{name}] {label}")) for label, level in value.items()]
        else:
            raise fail(f"{name}: expected a list of values or a table of named levels", "grid")
        labels = [label for label, _ in levels]
        if len(set(labels)) != len(labels):
            raise fail(f"{name}: the same level appears twice", "grid")
        axes.append(Axis(name, levels))

    reserved = set(FIXED_COLUMNS) | {"set"} | set(known)
    for axis in axes:
        if axis.name in reserved:
            raise fail(f"{axis.name!r} is a column of results.csv: give the axis another name", "grid")

    random_spec = None
    if "random" in doc:
        r = dict(doc["random"])
        samples, seed = r.pop("samples", None), r.pop("seed", 0)
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise fail(f"samples must be a positive integer (got {samples!r})", "random")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise fail(f"seed must be a non-negative integer (got {seed!r})", "random")
        dists: dict[str, tuple[str, list]] = {}
        for key, d in r.items():
            where = f"[random] {key}"
            if "." not in key:
                raise fail(f"{key!r} must be \"Component.variable\" (or samples, seed)", "random")
            if not isinstance(d, dict) or len(d) != 1:
                raise fail(f"{where}: expected one of {{ {' | '.join(f'{k} = [...]' for k in DISTRIBUTIONS)} }}")
            (kind, args), = d.items()
            if kind not in DISTRIBUTIONS:
                raise fail(f"{where}: unknown distribution {kind!r}{did_you_mean(kind, DISTRIBUTIONS)}")
            if not isinstance(args, list) or not args:
                raise fail(f"{where}: {kind} takes a list of arguments")
            if kind != "choice":
                if len(args) != 2 or not all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in args):
                    raise fail(f"{where}: {kind} takes two numbers")
                if kind in ("uniform", "loguniform", "integers") and not args[0] <= args[1]:
                    raise fail(f"{where}: the lower bound must not exceed the upper")
                if kind == "loguniform" and args[0] <= 0:
                    raise fail(f"{where}: loguniform needs positive bounds")
                if kind == "normal" and args[1] < 0:
                    raise fail(f"{where}: the standard deviation must be >= 0")
                if kind == "integers" and not all(isinstance(a, int) for a in args):
                    raise fail(f"{where}: integers takes two integers")
            else:
                for a in args:
                    _check_value(a, where)
            dists[key] = (kind, args)
        if not dists:
            raise fail("no variable to sample", "random")
        random_spec = RandomSpec(samples, seed, dists)

    figures = doc.get("figure", [])
    if not isinstance(figures, list) or not all(isinstance(f, dict) for f in figures):
        raise fail("use [[figure]] tables", "figure")
    owners: dict[str, str] = {}  # variable -> the axis that sets it (two axes may not set the same one)
    sources = [(a.name, {k for _, level in a.levels for k in level}) for a in axes]
    sources.append(("[random]", set(random_spec.distributions) if random_spec else set()))
    for name, keys in sources:
        for key in keys:
            if key in owners:
                raise fail(f"{key} is set by both {owners[key]} and {name}: one axis per variable", "grid")
            owners[key] = name
    levels = {a.name: [label for label, _ in a.levels] for a in axes}
    random_names = list(random_spec.distributions) if random_spec else []
    for i, fig in enumerate(figures, 1):
        check_figure(fig, levels, random_names, metrics, lambda m, i=i: fail(m, f"[[figure]] {i}"))

    spec = SweepSpec(path, str(doc.get("title", path.stem)), str(doc.get("description", "")).strip(), system,
                     number("stop_time"), number("step"), algorithm, metrics, fixed, axes, random_spec, figures,
                     metric_list("table_metrics", metrics[:6]))
    for m in spec.table_metrics:
        if m not in metrics:
            raise fail(f"{m!r} is not among the collected metrics", "table_metrics")
    return spec


FIGURE_KINDS = ("lines", "heatmap", "scatter")


def check_figure(fig: dict, levels: dict[str, list[str]], randoms: list[str], metrics: list[str],
                 fail: Callable) -> None:
    axes = list(levels)
    known = ("kind", "metric", "x", "series", "y", "panels", "where", "title", "file", "scale", "unit", "log")
    for key in fig:
        if key not in known:
            raise fail(f"unknown key {key!r}{did_you_mean(key, known)}")
    kind = fig.get("kind", "lines")
    if kind not in FIGURE_KINDS:
        raise fail(f"kind must be one of {', '.join(FIGURE_KINDS)} (got {kind!r})")
    if fig.get("metric") not in metrics:
        raise fail(f"metric {fig.get('metric')!r} is not among the collected metrics"
                   f"{did_you_mean(str(fig.get('metric')), metrics)}")
    x_choices = randoms if kind == "scatter" else axes
    if fig.get("x") not in x_choices:
        raise fail(f"x = {fig.get('x')!r} is not {'a random variable' if kind == 'scatter' else 'an axis'}"
                   f" of the sweep (choose from {', '.join(x_choices) or 'none'})")
    if kind == "heatmap" and fig.get("y") not in axes:
        raise fail(f"a heatmap needs y = one of the axes {', '.join(axes)}")
    for key in ("series", "panels"):
        if key in fig and fig[key] not in axes:
            raise fail(f"{key} = {fig[key]!r} is not an axis of the sweep (choose from {', '.join(axes)})")
    where = fig.get("where", {})
    if not isinstance(where, dict):
        raise fail("where must be a table of axis = level")
    for axis, level in where.items():
        if axis not in axes:
            raise fail(f"where: {axis!r} is not an axis of the sweep (choose from {', '.join(axes)})")
        if _literal(level) not in levels[axis]:
            raise fail(f"where: {axis} has no level {_literal(level)!r} (its levels: {', '.join(levels[axis])})")
    if "scale" in fig and not isinstance(fig["scale"], (int, float)):
        raise fail("scale must be a number")


# ---- cases ---------------------------------------------------------------------------------------
def case_id(assignments: dict[str, Any], settings: dict[str, Any]) -> str:
    """A stable id from a case's values and the run settings (the same case gets the same id in any run)."""
    text = json.dumps({"set": assignments, "settings": settings}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def run_settings(spec: SweepSpec) -> dict[str, Any]:
    return {"stop_time": spec.stop_time, "step": spec.step, "algorithm": spec.algorithm}


def _draw(rng, kind: str, args: list) -> Any:
    if kind == "uniform":
        return float(rng.uniform(args[0], args[1]))
    if kind == "normal":
        return float(rng.normal(args[0], args[1]))
    if kind == "loguniform":
        return float(math.exp(rng.uniform(math.log(args[0]), math.log(args[1]))))
    if kind == "integers":
        return int(rng.integers(args[0], args[1], endpoint=True))
    choice = args[int(rng.integers(0, len(args)))]
    return choice


def random_samples(spec: RandomSpec) -> list[dict[str, Any]]:
    """The samples, drawn once from numpy's PCG64 with the sweep's seed (the same for every grid point)."""
    import numpy as np

    rng = np.random.default_rng(spec.seed)
    return [{key: _draw(rng, kind, args) for key, (kind, args) in spec.distributions.items()}
            for _ in range(spec.samples)]


def cases_of(spec: SweepSpec) -> list[dict[str, Any]]:
    """Every case: index, id, labels (axis -> level, random variable -> value) and its assignments."""
    settings = run_settings(spec)
    samples = random_samples(spec.random) if spec.random else [{}]
    cases, seen = [], {}
    for levels in itertools.product(*(axis.levels for axis in spec.axes)):
        for sample in samples:
            assignments = dict(spec.fixed)
            labels: dict[str, Any] = {}
            for axis, (label, values) in zip(spec.axes, levels):
                assignments.update(values)
                labels[axis.name] = label
            assignments.update(sample)
            labels.update(sample)
            cid = case_id(assignments, settings)
            if cid in seen:
                raise InputError(f"cases {seen[cid]} and {len(cases)} set the same values: "
                                 f"{json.dumps(assignments)}", file=spec.path)
            seen[cid] = len(cases)
            cases.append({"index": len(cases), "id": cid, "labels": labels, "assignments": assignments})
    return cases


# ---- the worker side -----------------------------------------------------------------------------
@dataclass(frozen=True)
class SystemArchive:
    """A system packed into one self-contained .ssp, as bytes: what every worker receives once."""

    name: str
    digest: str
    data: bytes


def pack_system(path: Path) -> SystemArchive:
    """The .ssp of an .ssd (packed with everything it references) or the bytes of an .ssp."""
    from .sspwrite import pack

    path = Path(path)
    if path.suffix.lower() == ".ssp":
        data = path.read_bytes()
    else:
        with tempfile.TemporaryDirectory(prefix="quadcosim-pack-") as tmp:
            data = pack(path, Path(tmp) / "system.ssp").read_bytes()
    return SystemArchive(path.name, hashlib.sha256(data).hexdigest(), data)


def resolve_assignments(bound, assignments: dict[str, Any]) -> dict[str, Any]:
    """'Component.pattern' -> value expanded to every matching parameter or input ('Comp.var' -> value).

    Switching functions may be given by name. Names without a wildcard are passed through (the
    master checks them, with a suggestion for a typo).
    """
    from fmus.core.switching import code_of

    out: dict[str, Any] = {}
    for key, value in assignments.items():
        comp, _, pattern = key.partition(".")
        if comp not in bound.components:
            raise InputError(f"{key}: no component {comp!r}{did_you_mean(comp, bound.components)}")
        model = bound.models[comp]
        if any(ch in pattern for ch in "*?["):
            names = [n for n, v in model.variables.items()
                     if v.causality in ("parameter", "input") and fnmatchcase(n, pattern)]
            if not names:
                raise InputError(f"{key}: no parameter or input of {comp!r} ({model.path.name}) matches {pattern!r}")
        else:
            names = [pattern]
        for name in names:
            var = model.variables.get(name)
            v = value
            if var is not None and var.type == "Integer" and name == "switching" and isinstance(value, str):
                try:
                    v = code_of(value)
                except ValueError as error:
                    raise InputError(f"{key}: {error}") from None
            out[f"{comp}.{name}"] = v
    return out


class WorkerSession:
    """One loaded system in one process, with its FMU instances kept between cases."""

    def __init__(self, archive: SystemArchive) -> None:
        from .system import load

        self.work_dir = Path(tempfile.mkdtemp(prefix="quadcosim-worker-"))
        ssp = self.work_dir / "system.ssp"
        ssp.write_bytes(archive.data)
        self.bound = load(ssp, self.work_dir / "fmus")
        self.sims: dict[tuple, Any] = {}  # run settings -> CoSimulation (instantiated)
        self.used: set[tuple] = set()  # settings whose instances have run a case (reset before the next)
        self.lock = threading.Lock()  # the instances serve one case at a time
        self.record = [f"{c}.{v}" for c in self.bound.components for v in self.bound.outputs(c)
                       if v in _METRIC_VARIABLES]

    def _sim(self, settings: dict[str, Any]):
        from .master import CoSimulation, RunSettings

        key = (settings["stop_time"], settings["step"], settings["algorithm"])
        if key not in self.sims:
            sim = CoSimulation(self.bound, RunSettings(stop_time=settings["stop_time"], step=settings["step"],
                                                       algorithm=settings["algorithm"], record=self.record or None))
            sim.instantiate()
            self.sims[key] = sim
        return key, self.sims[key]

    def _discard(self, key: tuple) -> None:
        sim = self.sims.pop(key, None)
        self.used.discard(key)
        if sim is not None:
            sim.close()

    def simulate(self, assignments: dict[str, Any], settings: dict[str, Any], origin: str = "sweep") -> dict:
        """Run one case on the kept instances; {column: array} with 'time'. Raises QuadcosimError."""
        import numpy as np

        with self.lock:
            key, sim = self._sim(settings)
            sim.set_overrides(resolve_assignments(self.bound, assignments), what=origin)  # instances untouched
            times: list[float] = []
            rows: list[list[float]] = []
            try:
                if key in self.used:
                    sim.reset()  # back to the instantiated state; run() initialises with this case's values
                self.used.add(key)
                sim.run(None, on_row=lambda t, row: (times.append(t), rows.append(row)))
            except BaseException:
                self._discard(key)  # the instances may be in an error state: fresh ones for the next case
                raise
            data = np.array(rows, dtype=float).reshape(len(rows), len(sim.recorded))
            results = {"time": np.array(times)}
            results.update({name: data[:, i] for i, name in enumerate(sim.recorded)})
            return results

    def close(self) -> None:
        for key in list(self.sims):
            try:
                self._discard(key)
            except Exception:  # closing is best effort: the process is going away
                pass
        self.bound.close()
        shutil.rmtree(self.work_dir, ignore_errors=True)


_SESSIONS: "OrderedDict[str, WorkerSession]" = OrderedDict()
_SESSIONS_LOCK = threading.Lock()
_MAX_SESSIONS = 4  # systems kept per process (a long-lived cluster may serve several sweeps)


def session_for(archive: SystemArchive) -> WorkerSession:
    """This process's session of `archive`, loaded on first use (the FMUs are extracted once per process)."""
    with _SESSIONS_LOCK:
        if archive.digest in _SESSIONS:
            _SESSIONS.move_to_end(archive.digest)
            return _SESSIONS[archive.digest]
        session = WorkerSession(archive)
        _SESSIONS[archive.digest] = session
        while len(_SESSIONS) > _MAX_SESSIONS:
            _, old = _SESSIONS.popitem(last=False)
            old.close()
        return session


def close_sessions() -> None:
    with _SESSIONS_LOCK:
        while _SESSIONS:
            _, session = _SESSIONS.popitem()
            session.close()


atexit.register(close_sessions)


def run_case(archive: SystemArchive, case: dict[str, Any], settings: dict[str, Any]) -> dict[str, Any]:
    """Run one case where this function executes (a Dask worker or this process): a row of metrics.

    Never raises for a failing case: the row then has status 'failed' and the message.
    """
    wall0 = time.perf_counter()
    row: dict[str, Any] = {"case": case["index"], "case_id": case["id"]}
    try:
        results = session_for(archive).simulate(case["assignments"], settings, settings.get("origin", "sweep"))
        metrics = metrics_row(results)
        row.update(status="ok", message="", **{m: metrics[m] for m in settings["metrics"]})
    except QuadcosimError as error:
        row.update(status="failed", message=error.describe())
    except Exception as error:  # an FMU or library error: recorded, not fatal to the sweep
        row.update(status="failed", message=f"{type(error).__name__}: {error}")
    row["wall_s"] = time.perf_counter() - wall0
    return row


# ---- the results table -----------------------------------------------------------------------------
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
    if isinstance(value, float):
        return repr(value)  # round-trips exactly
    return _literal(value) if isinstance(value, bool) else str(value)


# ---- progress ------------------------------------------------------------------------------------
class CaseProgress:
    """A bar over cases on stderr (one line per 10 % when stderr is not a terminal)."""

    def __init__(self, total: int, stream=None) -> None:
        self.total, self.done, self.failed = total, 0, 0
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.wall0 = time.perf_counter()
        self.last_decile = -1

    def update(self, failed: bool) -> None:
        self.done += 1
        self.failed += failed
        elapsed = time.perf_counter() - self.wall0
        frac = self.done / self.total if self.total else 1.0
        left = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        failed_text = f", {self.failed} failed" if self.failed else ""
        if self.tty:
            bar = "#" * int(30 * frac)
            self.stream.write(f"\rsweep [{bar:<30}] {self.done}/{self.total} cases{failed_text}  "
                              f"{elapsed:5.0f} s elapsed, ~{left:4.0f} s left ")
            if self.done == self.total:
                self.stream.write("\n")
        else:
            decile = int(10 * frac)
            if decile > self.last_decile:
                self.last_decile = decile
                self.stream.write(f"sweep: {self.done}/{self.total} cases{failed_text} ({elapsed:.0f} s elapsed)\n")
        self.stream.flush()


# ---- execution -----------------------------------------------------------------------------------
def execute_serial(archive: SystemArchive, cases: Iterable[dict], settings: dict, on_result: Callable[[dict], None]) -> None:
    """Every case in this process, one after the other, on the same kept instances."""
    for case in cases:
        on_result(run_case(archive, case, settings))


@dataclass
class SweepOutcome:
    table: Path
    total: int
    skipped: int
    ran: int
    failed: int
    wall_seconds: float
    report: Path | None = None
    rows: list[dict[str, str]] = field(default_factory=list)


def run_sweep(spec_path: Path, out_dir: Path, *, scheduler: str | None = None, workers: int | None = None,
              serial: bool = False, resume: bool = False, retry_failed: bool = False, stop_time: float | None = None,
              step: float | None = None, report: bool = True, progress: bool = True,
              log: Callable[[str], None] = print, command: str | None = None) -> SweepOutcome:
    """Run the cases of a sweep file not yet in out_dir/results.csv, then write the report."""
    spec = read_spec(spec_path)
    if stop_time is not None:
        spec.stop_time = stop_time
    if step is not None:
        spec.step = step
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
        log(f"warning: {spec.system} has changed since the rows in {table.path} were computed")
    _precheck(spec, archive, todo, log)

    out_dir.mkdir(parents=True, exist_ok=True)
    copy = out_dir / "sweep.toml"
    if not (copy.exists() and copy.samefile(spec.path)):
        shutil.copyfile(spec.path, copy)  # what was run, next to its results
    by_case = {c["id"]: c for c in cases}
    worker_settings = dict(settings, metrics=spec.metrics, origin=spec.path.name)
    meter = CaseProgress(len(todo)) if progress and todo else None
    failed = 0
    if resume and keep:
        log(f"resume: {len(keep)} of {len(cases)} cases are already in {table.path}")
    table.start(keep)
    wall0 = time.perf_counter()

    def on_result(row: dict[str, Any]) -> None:
        nonlocal failed
        case = by_case[row["case_id"]]
        full = dict(row, **case["labels"], set=json.dumps(case["assignments"], sort_keys=True))
        table.append(full)
        failed += row["status"] != "ok"
        if meter is not None:
            meter.update(row["status"] != "ok")

    try:
        if todo:
            if serial:
                execute_serial(archive, todo, worker_settings, on_result)
            else:
                from .sweepdask import execute_dask

                execute_dask(archive, todo, worker_settings, on_result, scheduler=scheduler, workers=workers,
                             log=log)
    finally:
        table.close()
        wall = time.perf_counter() - wall0
        runs = meta.get("runs", [])
        if todo:
            runs.append({"cases": len(todo), "wall_s": round(wall, 2), "serial": serial, "scheduler": scheduler,
                         "workers": None if (serial or scheduler) else (workers or os.cpu_count()),
                         "command": command})
        meta.update(spec=_relative(spec.path), system=_relative(spec.system), system_sha256=archive.digest,
                    settings=settings, cases=len(cases), runs=runs)
        meta_path.write_text(json.dumps(meta, indent=2) + "\n")
    if serial:
        close_sessions()
    rows = table.read()
    outcome = SweepOutcome(table.path, len(cases), len(keep), len(todo), failed, wall, rows=rows)
    if report:
        from .sweepreport import write_report

        outcome.report = write_report(spec, rows, out_dir, meta)
    return outcome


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


def _precheck(spec: SweepSpec, archive: SystemArchive, cases: list[dict], log: Callable[[str], None]) -> None:
    """Check every case's names and values against the FMUs before anything runs.

    A case with a bad name or value will be recorded as failed; if every case is bad, nothing is run.
    """
    if not cases:
        return
    from .master import CoSimulation, RunSettings
    from .system import load

    with load(spec.system) as bound:
        sim = CoSimulation(bound, RunSettings(stop_time=spec.stop_time, step=spec.step, algorithm=spec.algorithm))
        problems: dict[str, list[int]] = {}
        for case in cases:
            try:
                sim.set_overrides(resolve_assignments(bound, case["assignments"]), what=spec.path.name)
            except InputError as error:
                problems.setdefault(error.describe(), []).append(case["index"])
    if problems:
        bad = sum(len(v) for v in problems.values())
        if bad == len(cases):
            raise InputError("no case can run:\n  " + "\n  ".join(problems), file=spec.path)
        for message, indices in problems.items():
            log(f"warning: {len(indices)} case{'s' if len(indices) > 1 else ''} will be recorded as failed: {message}")


# ---- command line --------------------------------------------------------------------------------
EXAMPLES = """examples:
  quadcosim sweep ssp/sweeps/quick.toml --out results/quick
  quadcosim sweep ssp/sweeps/robustness.toml --out results/robustness        # 200 cases, minutes
  quadcosim sweep ssp/sweeps/robustness.toml --out results/robustness --resume   # continue after a crash
  quadcosim sweep my.toml --scheduler tcp://10.0.0.5:8786 --out results/my   # an existing Dask cluster

the sweep file format is described in orchestrator/sweep.py and in the README; the metrics are:
  """


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", help="run every case of a parameter sweep file on Dask and write results.csv and a report",
        description=textwrap.fill(
            "Run every case of a sweep file (a base .ssd/.ssp, a grid and/or seeded random samples over any "
            "Component.variable, the metrics to collect) on a Dask cluster: by default a local one on this "
            "machine's cores. One row per case is appended to DIR/results.csv as cases finish (a failed case "
            "with its message); then DIR/report.md is written with its figures.", 100),
        epilog=EXAMPLES + textwrap.fill(", ".join(metric_names()), 98, subsequent_indent="  "),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep file (examples in ssp/sweeps/)")
    p.add_argument("--out", metavar="DIR", help="folder for results.csv, report.md and the figures "
                                                "(default: results/<name of the sweep file>)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run on this existing Dask cluster (its workers need quadcosim installed); "
                        "default: a local cluster on this machine's cores")
    p.add_argument("--workers", type=int, metavar="N",
                   help=f"worker processes of the local cluster (default: the number of cores, {os.cpu_count()})")
    p.add_argument("--serial", action="store_true", help="run the cases one by one in this process (no Dask)")
    p.add_argument("--resume", action="store_true", help="keep the cases already in DIR/results.csv and run the rest")
    p.add_argument("--retry-failed", action="store_true", help="with --resume: run the failed cases again too")
    p.add_argument("--stop-time", type=float, metavar="S", help="simulated time of every case (default: the sweep file's)")
    p.add_argument("--step", type=float, metavar="S", help="communication step (default: the sweep file's)")
    p.add_argument("--list", action="store_true", help="print the cases and their ids, run nothing")
    p.add_argument("--no-report", action="store_true", help="skip report.md and the figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    spec_path = Path(args.spec)
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1 (got {args.workers})")
    if args.workers is not None and (args.scheduler or args.serial):
        raise InputError("--workers sizes the local cluster: it does not go with --scheduler or --serial")
    if args.scheduler and args.serial:
        raise InputError("--scheduler and --serial exclude each other")
    if args.retry_failed and not args.resume:
        raise InputError("--retry-failed goes with --resume")
    for name in ("stop_time", "step"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise InputError(f"--{name.replace('_', '-')} must be a positive number of seconds (got {value!r})")
    if args.list:
        spec = read_spec(spec_path)
        if args.stop_time is not None:
            spec.stop_time = args.stop_time
        if args.step is not None:
            spec.step = args.step
        cases = cases_of(spec)
        for case in cases:
            labels = ", ".join(f"{k} = {_literal(v)}" for k, v in case["labels"].items())
            print(f"{case['index']:4d}  {case['id']}  {labels}")
        print(f"{len(cases)} cases")
        return 0
    out = Path(args.out) if args.out else Path("results") / spec_path.stem
    command = " ".join(["quadcosim sweep", str(spec_path), "--out", str(out)]
                       + ([f"--scheduler {args.scheduler}"] if args.scheduler else [])
                       + ([f"--workers {args.workers}"] if args.workers else [])
                       + (["--serial"] if args.serial else [])
                       + ([f"--stop-time {args.stop_time:g}"] if args.stop_time else [])
                       + ([f"--step {args.step:g}"] if args.step else []))

    def log(message: str) -> None:
        print(message, file=sys.stderr)

    try:
        outcome = run_sweep(spec_path, out, scheduler=args.scheduler, workers=args.workers, serial=args.serial,
                            resume=args.resume, retry_failed=args.retry_failed, stop_time=args.stop_time,
                            step=args.step, report=not args.no_report, progress=not args.quiet, log=log,
                            command=command)
    except KeyboardInterrupt:
        table = out / "results.csv"
        rows = max(0, sum(1 for _ in open(table)) - 1) if table.exists() else 0
        print(f"quadcosim: interrupted; {rows} cases are in {table}: add --resume to continue", file=sys.stderr)
        return 130
    ok = sum(1 for r in outcome.rows if r["status"] == "ok")
    failed = len(outcome.rows) - ok
    print(f"{spec_path}: {outcome.total} cases, {outcome.ran} run now ({outcome.skipped} already done) in "
          f"{outcome.wall_seconds:.1f} s; {ok} ok, {failed} failed")
    print(f"wrote {outcome.table}" + (f" and {outcome.report}" if outcome.report else ""))
    if failed and ok == 0:
        return 1
    return 0
