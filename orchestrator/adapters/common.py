"""What every other engine shares: the run checked by our own reader and master first (names, types,
units, steps), and its rows handled as ours are (the same limit checks, results.csv, rows kept in memory).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from lxml import etree

from ..engine.fmu import FmuVariable
from ..engine.limits import LimitChecker
from ..engine.observers import MemoryObserver, Observer, observer_for
from ..engine.result import SimulationResult, status_of
from ..engine.settings import RunSettings
from ..engine.simulation import Simulation
from ..engine.system import load_system
from ..errors import InputError, SimulationError
from ..ssp.model import NS, ParameterValue
from ..ssp.safety import parse_xml, safe_extract
from ..ssp.writer import pack


@dataclass
class EnginePlan:
    """Everything a run on another engine needs, resolved and checked by our reader against the FMUs."""

    path: Path
    settings: RunSettings
    start: float
    stop: float
    step: float
    steps: int
    step_from_file: bool  # the step is the .ssd's (libcosim reads it itself)
    columns: list[str]  # recorded outputs, in our master's order
    types: list[str]  # their FMI types
    observed: list[str]  # columns + outputs only needed for the limit checks
    observed_types: list[str]
    limits: list[tuple[str, float, float]]
    units: dict[str, str | None]
    parameters: dict[str, list[tuple[str, str, ParameterValue]]]  # component -> (name, type, value) from .ssv files
    overrides: dict[str, list[tuple[str, int, str, object]]]  # component -> (name, vr, type, value) from --set
    scaled: list[str]  # connections with a LinearTransformation or a unit conversion
    unit_scaled: list[str]  # ... of which the unit conversion part (SSP §5.3.3)
    component_names: list[str]
    every: int = 1  # record every n-th communication point
    connector_types: set[str] = field(default_factory=set)  # the types the .ssd's connectors declare
    #: component -> its FMU's Enumeration variables by name (what libcosim and ecos do not see)
    enumerations: dict[str, dict[str, FmuVariable]] = field(default_factory=dict)


def plan_run(path: Path, settings: RunSettings) -> EnginePlan:
    """Check a run of `path` with `settings` as our master would (Jacobi-type), before another engine runs it.

    Raises: InputError/SspError for anything our master would refuse, and for a run that is not a whole
    number of steps (the other engines step on a fixed grid).
    """
    with load_system(path) as system:
        sim = Simulation(system, dataclasses.replace(settings, algorithm="jacobi"))
        n = int(round((sim.stop_time - sim.start_time) / sim.step))
        if n < 1 or abs(n * sim.step - (sim.stop_time - sim.start_time)) > 1e-9 * sim.step:
            raise InputError(f"the run from {sim.start_time:g} s to {sim.stop_time:g} s is not a whole number of "
                             f"{sim.step:g} s steps: other engines step on a fixed grid (change --stop-time)")
        columns = list(sim.recorded)
        observed = columns + [name for name, _, _ in sim.limits if name not in columns]
        types = [system.variable(*name.split(".", 1)).type for name in observed]
        units = {name: system.variable(*name.split(".", 1)).unit for name in observed}
        parameters = {c: [(p.name, p.type, p.value) for p in comp.parameters]
                      for c, comp in system.components.items()}
        resolved = {c: [(var.name, var.vr, var.type, value) for var, value in items]
                    for c, items in sim.overrides.items()}
        scaled, unit_scaled = [], []
        for c in system.structure.connections:
            conv = system.conversions[c]
            if not conv.identity:
                scaled.append(f"{c.start} -> {c.end}")
                if (conv.factor, conv.offset) != (c.factor, c.offset):
                    unit_scaled.append(f"{c.start} -> {c.end}")
        return EnginePlan(Path(path), settings, sim.start_time, sim.stop_time, sim.step, n,
                          settings.step is None and system.structure.step_size is not None, columns,
                          types[:len(columns)], observed, types,
                          list(sim.limits), units, parameters, resolved, scaled, unit_scaled, list(system.components),
                          sim.output_every, {c.type for comp in system.components.values() for c in comp.connectors.values() if c.type},
                          {c: {n: v for n, v in system.models[c].variables.items() if v.type == "Enumeration"}
                           for c in system.components})


def refuse_set_enumerations(plan: EnginePlan, engine: str) -> None:
    """For an engine that does not see FMI Enumeration variables (libcosim 0.11 and ecos leave them out of the
    model, so they run with the FMU's start value): raise InputError when the run's parameter sets or --set give
    one another value than that start."""
    given: list[tuple[str, str, object, str]] = [(c, name, value, "its parameter set") for c, items in plan.parameters.items() for name, _, value in items]
    given += [(c, name, value, "the run's values (--set)") for c, items in plan.overrides.items() for name, _, _, value in items]
    for component, name, value, where in given:
        var = plan.enumerations.get(component, {}).get(name)
        if var is None or not var.items or var.start is None:
            continue
        start = var.enumeration_value(var.start)
        if var.enumeration_value(value) != start:
            raise InputError(f"{plan.path}: {engine} does not see FMI Enumeration variables (it leaves them out of "
                             f"the model), so {component}.{name} = {var.enumeration_name(value)} from {where} would "
                             f"not be applied (it would run with the FMU's {var.enumeration_name(start)}): use "
                             "--engine quadcosim or fmpy-ssp")


def without_enumeration_parameters(path: Path, out_dir: Path) -> Path:
    """A self-contained copy of the system at `path` (.ssd or .ssp) in the new folder `out_dir`, without the
    parameters its parameter sets give as ssv:Enumeration, for libcosim and ecos: neither parses one (libcosim 0.11
    aborts the process, ecos refuses the file), and neither would apply it (they leave FMI Enumeration variables
    out of the model; refuse_set_enumerations checks that each is the FMU's start value). Returns the copy's
    SystemStructure.ssd; its .ssv files and FMUs are beside it, as in an .ssp."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    archive = Path(path) if Path(path).suffix.lower() == ".ssp" else pack(Path(path), out_dir / "system.ssp")
    folder = safe_extract(archive, out_dir / "system")
    ssv = f"{{{NS['ssv']}}}"
    for file in [folder / "SystemStructure.ssd", *sorted(folder.rglob("*.ssv"))]:
        tree = parse_xml(file)
        parameters = [parent for e in tree.getroot().iter(f"{ssv}Enumeration")
                      if (parent := e.getparent()) is not None and parent.tag == f"{ssv}Parameter"]
        for parameter in parameters:
            if (holder := parameter.getparent()) is not None:  # ssv:Parameters
                holder.remove(parameter)
        if parameters:
            file.write_bytes(etree.tostring(tree, pretty_print=True, xml_declaration=True, encoding="UTF-8"))
    return folder / "SystemStructure.ssd"


@dataclass
class Rows:
    """An engine's rows handled as our master handles its own: checked, written, kept, reported."""

    plan: EnginePlan
    csv: Path | None = None
    keep: bool = True
    progress: Callable[[float], None] | None = None
    observers: Sequence[Observer] = ()
    count: int = 0
    last_time: float | None = None
    sinks: list = field(default_factory=list)

    def __post_init__(self) -> None:
        self.checker = LimitChecker(self.plan.observed, self.plan.limits, self.plan.units)
        self.memory = MemoryObserver() if self.keep else None
        self.every = self.plan.every
        self.index = 0  # the step index of the next row handed to write()
        self.sinks = ([observer_for(self.csv)] if self.csv is not None else []) + (
            [self.memory] if self.memory is not None else []) + list(self.observers)
        for sink in self.sinks:
            sink.start(self.plan.columns, self.plan.steps + 1, self.plan.types)

    def write(self, times: Sequence[float] | np.ndarray, values: np.ndarray) -> None:
        """Rows at `times` with `values` (shape (n, observed)); raises DivergedError after writing the faulty row."""
        if len(times) == 0:
            return
        block = np.column_stack([np.asarray(times, dtype=np.float64), np.asarray(values, dtype=np.float64)])
        fault = self.checker.first_fault(block)
        if fault is not None:
            block = block[:fault[0] + 1]
        first, self.index = self.index, self.index + len(times)
        if self.every > 1:  # every n-th communication point from the start (and a faulty row), as our master
            keep = (np.arange(first, first + len(block)) % self.every) == 0
            if fault is not None:
                keep[-1] = True
            block = block[keep]
        out = np.ascontiguousarray(block[:, :1 + len(self.plan.columns)])
        if len(out):
            for sink in self.sinks:
                sink.rows(out)
            self.count += len(out)
            self.last_time = float(out[-1, 0])
        if fault is not None:
            raise fault[1]
        if self.progress is not None and self.last_time is not None:
            self.progress(self.last_time)

    def close(self) -> None:
        for sink in self.sinks:
            sink.close()

    def result(self, engine: str, wall0: float, error: SimulationError | None, notes: list[str]) -> SimulationResult:
        values = self.memory.structured(self.plan.columns, self.plan.types) if self.memory else None
        s = self.plan.settings
        return SimulationResult(
            values=values, columns=list(self.plan.columns), rows=self.count,
            final_time=self.last_time if self.last_time is not None else self.plan.start,
            wall_seconds=time.perf_counter() - wall0, status=status_of(error), error=error,
            settings={**s.describe(), "start_time": self.plan.start, "stop_time": self.plan.stop,
                      "step": self.plan.step, "algorithm": "jacobi", "engine": engine, "notes": notes},
            csv=self.csv)
