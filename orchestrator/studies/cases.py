"""The cases of a study: every combination of the grid's levels and the random samples, each with a stable
id, and a case's assignments expanded against the system ('Comp.pattern' -> every matching variable)."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from fnmatch import fnmatchcase
from typing import Any

import numpy as np

from ..engine.system import System
from ..errors import InputError, did_you_mean
from .spec import RandomSpec, SweepSpec


def case_id(assignments: dict[str, Any], settings: dict[str, Any]) -> str:
    """A stable id from a case's values and the run settings (the same case gets the same id in any run)."""
    text = json.dumps({"set": assignments, "settings": settings}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def run_settings(spec: SweepSpec) -> dict[str, Any]:
    """The settings that every case of the sweep shares (part of each case's id)."""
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
    rng = np.random.default_rng(spec.seed)
    return [{key: _draw(rng, kind, args) for key, (kind, args) in spec.distributions.items()}
            for _ in range(spec.samples)]


def cases_of(spec: SweepSpec) -> list[dict[str, Any]]:
    """Every case: index, id, labels (axis -> level, random variable -> value) and its assignments."""
    settings = run_settings(spec)
    samples = random_samples(spec.random) if spec.random else [{}]
    baseline_axis, baseline_level = spec.baseline or (None, None)

    def assignments_of(levels, sample: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
        assignments = dict(spec.fixed)
        labels: dict[str, Any] = {}
        for axis, (label, values) in zip(spec.axes, levels):
            assignments.update(values)
            labels[axis.name] = label
        assignments.update(sample)
        labels.update(sample)
        return assignments, labels

    cases: list[dict[str, Any]] = []
    seen: dict[str, int] = {}  # case id -> the index of the case that has it
    for levels in itertools.product(*(axis.levels for axis in spec.axes)):
        for sample in samples:
            assignments, labels = assignments_of(levels, sample)
            cid = case_id(assignments, settings)
            if cid in seen:
                raise InputError(f"cases {seen[cid]} and {len(cases)} set the same values: "
                                 f"{json.dumps(assignments)}", file=spec.path)
            seen[cid] = len(cases)
            case = {"index": len(cases), "id": cid, "labels": labels, "assignments": assignments}
            if baseline_axis is not None:
                if labels[baseline_axis] == baseline_level:
                    case["is_baseline"] = True
                else:
                    swapped = [next(lv for lv in axis.levels if lv[0] == baseline_level) if axis.name == baseline_axis
                               else level for axis, level in zip(spec.axes, levels)]
                    case["baseline"] = assignments_of(swapped, sample)[0]
            cases.append(case)
    return cases



def resolve_assignments(bound: System, assignments: dict[str, Any]) -> dict[str, Any]:
    """'Component.pattern' -> value expanded to every matching parameter or input ('Comp.var' -> value).

    Values are passed as they are (the master types them against the FMUs: an Enumeration's item by its name
    or number). Names without a wildcard are passed through (the master checks them, with a suggestion for a
    typo).
    """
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
            out[f"{comp}.{name}"] = value
    return out
