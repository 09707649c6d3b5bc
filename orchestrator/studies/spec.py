"""Sweep files: the TOML that names a base system, the run settings, what to vary and what to measure.

A sweep file (TOML) names a base system, the run settings, the variables to vary and the metrics:

    title = "Boundary-layer width x switching gain"
    system = "../SystemStructure.ssd"     # .ssd or .ssp, relative to this file
    stop_time = 10.0                      # s (default: the system's)
    step = 1e-3                           # s, communication step (default: the system's)
    metrics = ["rmse_phi_rad", "u2_tv_rate"]   # names of orchestrator.metrics (default: all)
    isolate = true                        # every FMU in a process of its own (or ["Component", ...]): a case
                                          # whose FMU crashes or hangs is recorded as crashed or timed out
    step_timeout = 30.0                   # s, the longest one call into an isolated FMU may take (default 60)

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

    [map]                                 # a block of other names: the metrics read its output as ours
    "AttitudeController.Mx" = "u2"        # (a metric whose outputs no component has is refused before the run)

    [sample_periods]                      # the sample-period parameter of a block whose one is not named Tc
    AttitudeController = "Ts"             # (the step must divide it, checked before the run)

    [[figure]]                            # report figures (default: one per metric over the first axes)
    kind = "lines"                        # lines | heatmap | scatter
    metric = "rmse_phi_rad"
    x = "wind"                            # an axis (scatter: a random variable)
    series = "AttitudeController.switching"   # optional: one line per level (heatmap: y = ...)
    panels = "mismatch"                   # optional: one subplot per level
    where = { "outer loop" = "PD" }       # optional: only these levels; the rest is averaged

    [baseline]                            # optional: each case is also compared with the case that has this
    axis = "wind"                         # level of this axis (the rest the same): the difference metrics
    level = "calm"                        # (rms_*_difference_*) of orchestrator.studies.metrics
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from ..errors import InputError, did_you_mean
from ..ssp.literals import format_literal
from .metrics import metric_names
from .table import FIXED_COLUMNS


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
    #: FMUs each in a process of its own: True every one, names those (engine/isolation.py)
    isolate: bool | list[str] = False
    #: the longest one call into an isolated FMU may take [s] (None: the system file's, else 60; 0: no limit)
    step_timeout: float | None = None
    baseline: tuple[str, str] | None = None  # (axis, level): the case each one's differences are taken against
    #: 'Component.output' -> the interface's variable name the metrics read it as ([map])
    output_map: dict[str, str] = field(default_factory=dict)
    #: 'Component' -> its sample-period parameter ([sample_periods])
    sample_periods: dict[str, str] = field(default_factory=dict)

    @property
    def label_columns(self) -> list[str]:
        return [a.name for a in self.axes] + (list(self.random.distributions) if self.random else [])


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
             "random", "figure", "table_metrics", "isolate", "step_timeout", "baseline", "map", "sample_periods")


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
            axis_levels = [(format_literal(_check_value(v, where)), {name: v}) for v in value]
        elif isinstance(value, dict):
            if not value:
                raise fail(f"{name}: a named axis needs at least one level", "grid")
            axis_levels = [(label, _assignments(level, f"[grid.{name}] {label}")) for label, level in value.items()]
        else:
            raise fail(f"{name}: expected a list of values or a table of named levels", "grid")
        labels = [label for label, _ in axis_levels]
        if len(set(labels)) != len(labels):
            raise fail(f"{name}: the same level appears twice", "grid")
        axes.append(Axis(name, axis_levels))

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

    isolate = doc.get("isolate", False)
    if not (isinstance(isolate, bool) or isinstance(isolate, list) and all(isinstance(n, str) for n in isolate)):
        raise fail(f"must be true, false or a list of component names (got {isolate!r})", "isolate")
    step_timeout = doc.get("step_timeout")
    if step_timeout is not None and (isinstance(step_timeout, bool) or not isinstance(step_timeout, (int, float))
                                     or not step_timeout >= 0):
        raise fail(f"must be a number of seconds >= 0 (0: no limit), got {step_timeout!r}", "step_timeout")
    baseline = None
    if "baseline" in doc:
        b = doc["baseline"]
        if not isinstance(b, dict) or set(b) != {"axis", "level"}:
            raise fail('must be a table { axis = "an axis", level = "one of its levels" }', "baseline")
        if b["axis"] not in levels:
            raise fail(f"{b['axis']!r} is not an axis of the sweep (choose from {', '.join(levels) or 'none'})",
                       "baseline")
        if format_literal(b["level"]) not in levels[b["axis"]]:
            raise fail(f"{b['axis']} has no level {format_literal(b['level'])!r} (its levels: "
                       f"{', '.join(levels[b['axis']])})", "baseline")
        baseline = (str(b["axis"]), format_literal(b["level"]))
    output_map = _names(doc.get("map", {}), "map", dotted_keys=True, fail=fail)
    sample_periods = _names(doc.get("sample_periods", {}), "sample_periods", dotted_keys=False, fail=fail)
    spec = SweepSpec(path, str(doc.get("title", path.stem)), str(doc.get("description", "")).strip(), system,
                     number("stop_time"), number("step"), algorithm, metrics, fixed, axes, random_spec, figures,
                     metric_list("table_metrics", metrics[:6]), isolate,
                     None if step_timeout is None else float(step_timeout), baseline,
                     output_map, sample_periods)
    for m in spec.table_metrics:
        if m not in metrics:
            raise fail(f"{m!r} is not among the collected metrics", "table_metrics")
    return spec


def _names(table: Any, key: str, *, dotted_keys: bool, fail: Callable) -> dict[str, str]:
    """A table of names: [map] ("Component.output" = "variable") or [sample_periods] (Component = "parameter")."""
    if not isinstance(table, dict):
        raise fail("must be a table", key)
    out = {}
    for name, value in table.items():
        if dotted_keys != ("." in name):
            shape = '"Component.output" = "variable"' if dotted_keys else 'Component = "parameter"'
            raise fail(f"{name!r}: each entry is {shape}", key)
        if not isinstance(value, str) or not value or "." in value:
            raise fail(f"{name}: expected a variable's name (got {value!r})", key)
        out[name] = value
    return out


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
        if format_literal(level) not in levels[axis]:
            raise fail(f"where: {axis} has no level {format_literal(level)!r} (its levels: {', '.join(levels[axis])})")
    if "scale" in fig and not isinstance(fig["scale"], (int, float)):
        raise fail("scale must be a number")


