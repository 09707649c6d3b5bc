"""A system structure bound to its FMUs: every name, kind, type and unit checked against the model
descriptions, and the execution order derived from the FMUs' declared output dependencies."""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from .errors import AlgebraicLoopError, ProblemList, QuadcosimError, SspError, a_or_an, did_you_mean
from .fmu import FmuModel, FmuVariable
from .ssd import BASE_UNITS, Component, Connection, SsdReader, SystemStructure

_KIND_TO_CAUSALITY = {"input": ("input",), "output": ("output",), "parameter": ("parameter",),
                      "calculatedParameter": ("calculatedParameter",), "inout": ("input", "output")}


@dataclass(frozen=True)
class Conversion:
    """dst = factor * src + offset, from the connection's transformation and the unit definitions."""

    factor: float = 1.0
    offset: float = 0.0

    @property
    def identity(self) -> bool:
        return self.factor == 1.0 and self.offset == 0.0


@dataclass
class BoundSystem:
    """An SSD whose components' FMUs are loaded and checked."""

    structure: SystemStructure
    models: dict[str, FmuModel]  # component name -> model
    conversions: dict[Connection, Conversion] = field(default_factory=dict)
    work_dir: Path | None = None
    owns_work_dir: bool = False

    @property
    def components(self) -> dict[str, Component]:
        return self.structure.components

    def variable(self, component: str, name: str) -> FmuVariable:
        model = self.models[component]
        if name not in model.variables:
            raise SspError(f"component {component!r} ({model.path.name}) has no variable {name!r}"
                           f"{did_you_mean(name, model.variables)}", file=self.structure.origin)
        return model.variables[name]

    def outputs(self, component: str) -> list[str]:
        return [v.name for v in self.models[component].variables.values() if v.causality == "output"]

    def close(self) -> None:
        if self.owns_work_dir and self.work_dir is not None:
            shutil.rmtree(self.work_dir, ignore_errors=True)
            self.work_dir = None

    def __enter__(self) -> "BoundSystem":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _unit_of(system: SystemStructure, model: FmuModel, unit: str | None):
    """(exponents, factor, offset) of a unit name, from the SSD's Units or else the FMU's."""
    if unit is None:
        return None
    if unit in system.units:
        u = system.units[unit]
        return u.exponents, u.factor, u.offset
    dim = model.unit_dimension(unit)
    return (dim, 1.0, 0.0) if dim is not None else None


def _check_value_type(var: FmuVariable, value, type_: str) -> str | None:
    fmu_type = "Integer" if var.type == "Enumeration" else var.type
    given = "Integer" if type_ == "Enumeration" else type_
    if fmu_type != given:
        return f"is {given} in the parameter set but {var.type} in the FMU"
    return None


def bind(structure: SystemStructure, work_dir: Path, problems: ProblemList) -> BoundSystem:
    """Load every component's FMU (once per file) and check the system against them, collecting problems."""
    models: dict[str, FmuModel] = {}
    loaded: dict[Path, FmuModel] = {}
    for i, comp in enumerate(structure.components.values()):
        key = comp.fmu_path.resolve()
        if key not in loaded:
            try:
                loaded[key] = FmuModel.load(comp.fmu_path, work_dir / f"fmu{i}_{comp.fmu_path.stem}")
            except QuadcosimError as error:
                problems.add(SspError(f"component {comp.name!r}: {error.describe()}", file=structure.origin,
                                      line=comp.line))
                continue
        models[comp.name] = loaded[key]
    bound = BoundSystem(structure, models, work_dir=work_dir)
    label = str(structure.file if structure.origin.suffix.lower() != ".ssp" else structure.origin)

    for comp in structure.components.values():
        model = models.get(comp.name)
        if model is None:
            continue
        for conn in comp.connectors.values():
            var = model.variables.get(conn.name)
            where = f"component {comp.name!r}, connector {conn.name!r}"
            if var is None:
                problems.add(SspError(f"{where}: {model.path.name} has no variable of that name"
                                      f"{did_you_mean(conn.name, model.variables)}", file=label, line=conn.line))
                continue
            if conn.kind not in _KIND_TO_CAUSALITY:
                problems.add(SspError(f"{where}: kind {conn.kind!r} is not one of {', '.join(_KIND_TO_CAUSALITY)} "
                                      f"(the FMU variable is {a_or_an(var.causality)})", file=label, line=conn.line))
            elif var.causality not in _KIND_TO_CAUSALITY[conn.kind]:
                problems.add(SspError(f"{where}: kind {conn.kind!r} but the FMU variable is {a_or_an(var.causality)}",
                                      file=label, line=conn.line))
            fmu_type = "Integer" if var.type == "Enumeration" else var.type
            if conn.type is not None and conn.type not in (fmu_type, var.type):
                problems.add(SspError(f"{where}: type {conn.type} but the FMU variable is {var.type}",
                                      file=label, line=conn.line))
            if conn.unit is not None and var.unit is not None and conn.unit != var.unit:
                a, b = _unit_of(structure, model, conn.unit), _unit_of(structure, model, var.unit)
                if a is None or b is None or a != b:
                    problems.add(SspError(f"{where}: unit {conn.unit!r} but the FMU variable is in {var.unit!r}",
                                          file=label, line=conn.line))
        for p in comp.parameters:
            var = model.variables.get(p.name)
            where = f"component {comp.name!r}, parameter {p.name!r}"
            if var is None:
                problems.add(SspError(f"{where}: {model.path.name} has no variable of that name"
                                      f"{did_you_mean(p.name, model.variables)}", file=p.file, line=p.line))
                continue
            if var.causality not in ("parameter", "input"):
                problems.add(SspError(f"{where}: the FMU variable is {a_or_an(var.causality)}; only parameters and inputs "
                                      "take start values", file=p.file, line=p.line))
            mismatch = _check_value_type(var, p.value, p.type)
            if mismatch:
                problems.add(SspError(f"{where}: {mismatch}", file=p.file, line=p.line))
            if p.unit is not None and var.unit is not None and p.unit != var.unit:
                problems.add(SspError(f"{where}: value in {p.unit!r} but the FMU variable is in {var.unit!r}",
                                      file=p.file, line=p.line))

    seen_inputs: dict[str, Connection] = {}
    for c in structure.connections:
        where = f"connection {c.start} -> {c.end}"
        start = structure.components[c.start_element].connectors[c.start_connector]
        end = structure.components[c.end_element].connectors[c.end_connector]
        # a connector of no valid kind is reported where it is declared
        if start.kind in _KIND_TO_CAUSALITY and start.kind not in ("output", "inout", "calculatedParameter", "parameter"):
            problems.add(SspError(f"{where}: starts at {c.start}, which is {a_or_an(start.kind)}, not an output",
                                  file=label, line=c.line))
        if end.kind in _KIND_TO_CAUSALITY and end.kind not in ("input", "inout", "parameter"):
            problems.add(SspError(f"{where}: ends at {c.end}, which is {a_or_an(end.kind)}, not an input",
                                  file=label, line=c.line))
        if c.end in seen_inputs:
            problems.add(SspError(f"{where}: {c.end} already has a connection (from {seen_inputs[c.end].start})",
                                  file=label, line=c.line))
        seen_inputs[c.end] = c
        ms, me = models.get(c.start_element), models.get(c.end_element)
        vs = ms.variables.get(c.start_connector) if ms else None
        ve = me.variables.get(c.end_connector) if me else None
        ts = start.type or (vs.type if vs else None)
        te = end.type or (ve.type if ve else None)
        if ts and te and ts != te:
            problems.add(SspError(f"{where}: type mismatch, {ts} to {te}", file=label, line=c.line))
        if (c.factor != 1.0 or c.offset != 0.0) and ts not in (None, "Real"):
            problems.add(SspError(f"{where}: a LinearTransformation needs Real connectors", file=label, line=c.line))
        us = start.unit or (vs.unit if vs else None)
        ue = end.unit or (ve.unit if ve else None)
        conv = Conversion(c.factor, c.offset)
        if us and ue and us != ue and ms and me:
            a, b = _unit_of(structure, ms, us), _unit_of(structure, me, ue)
            if a is None or b is None:
                problems.add(SspError(f"{where}: unit mismatch, {us!r} to {ue!r} (define both in ssd:Units to convert)",
                                      file=label, line=c.line))
            elif a[0] != b[0]:
                problems.add(SspError(f"{where}: unit mismatch, {us!r} to {ue!r} (different dimensions)",
                                      file=label, line=c.line))
            else:  # same dimension: convert through SI (SSP 1.0 §5.3.3)
                si_factor, si_offset = a[1], a[2]
                f = conv.factor * si_factor / b[1]
                o = (conv.offset * si_factor + si_offset - b[2]) / b[1]
                conv = Conversion(f, o)
        bound.conversions[c] = conv
    return bound


def load(path: Path, work_dir: Path | None = None) -> BoundSystem:
    """Read an .ssd/.ssp and its FMUs; raise SspError with every problem found."""
    own = work_dir is None
    work = Path(tempfile.mkdtemp(prefix="quadcosim-")) if own else Path(work_dir)
    problems = ProblemList()
    try:
        reader = SsdReader(Path(path), work)
        structure = reader.read()
        problems.extend(reader.problems)
        if structure is None or problems:
            raise SspError(_join(problems))
        bound = bind(structure, work, problems)
        if problems:
            raise SspError(_join(problems))
    except BaseException:
        if own:
            shutil.rmtree(work, ignore_errors=True)
        raise
    bound.owns_work_dir = own
    return bound


def _join(problems: ProblemList) -> str:
    items = list(problems)
    return items[0] if len(items) == 1 else f"{len(items)} problems:\n  " + "\n  ".join(items)


# ---- execution order ---------------------------------------------------------------------------
@dataclass
class Stage:
    """At one stage, set `inputs` of `component` from their sources, then read `outputs`."""

    component: str
    inputs: list[Connection]
    outputs: list[str]


def _tarjan(nodes: list[tuple], edges: dict[tuple, list[tuple]]) -> list[list[tuple]]:
    index: dict[tuple, int] = {}
    low: dict[tuple, int] = {}
    on_stack: set[tuple] = set()
    stack: list[tuple] = []
    sccs: list[list[tuple]] = []
    counter = [0]

    def visit(v: tuple) -> None:  # recursion depth is bounded by the number of variables
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                scc.append(w)
                if w == v:
                    break
            sccs.append(scc)

    for v in nodes:
        if v not in index:
            visit(v)
    return sccs


def schedule(bound: BoundSystem, needed_outputs: dict[str, list[str]]) -> list[Stage]:
    """Stages that propagate outputs to inputs in the order of the direct-feedthrough graph.

    Nodes are output variables (those connected or `needed`) and connected inputs; edges run from an
    output to the inputs it feeds and from an input to the outputs of the same FMU that depend on it.
    A cycle is an algebraic loop and is reported with its variables.
    """
    structure = bound.structure
    incoming: dict[tuple[str, str], Connection] = {(c.end_element, c.end_connector): c for c in structure.connections}
    wanted: dict[str, set[str]] = {name: set(needed_outputs.get(name, ())) for name in structure.components}
    for c in structure.connections:
        wanted[c.start_element].add(c.start_connector)
    nodes: list[tuple] = []
    edges: dict[tuple, list[tuple]] = {}
    for comp in structure.components:
        deps = bound.models[comp].output_dependencies
        for out in sorted(wanted[comp]):
            node = ("out", comp, out)
            nodes.append(node)
            for inp in deps.get(out, ()):
                if (comp, inp) in incoming:
                    edges.setdefault(("in", comp, inp), []).append(node)
    for (comp, inp), c in incoming.items():
        node = ("in", comp, inp)
        nodes.append(node)
        edges.setdefault(("out", c.start_element, c.start_connector), []).append(node)

    loops = [scc for scc in _tarjan(nodes, edges) if len(scc) > 1 or scc[0] in edges.get(scc[0], ())]
    if loops:
        described = []
        for scc in loops:
            names = sorted(f"{comp}.{var}" for _, comp, var in scc)
            comps = sorted({comp for _, comp, _ in scc})
            described.append(f"components {', '.join(comps)} through {', '.join(names)}")
        raise AlgebraicLoopError("algebraic loop (outputs that depend on themselves through direct feedthrough): "
                                 + "; ".join(described), file=structure.origin)

    # Kahn's algorithm, taking all ready nodes of one component at a time to batch FMI calls
    indegree = {n: 0 for n in nodes}
    for src, dsts in edges.items():
        for d in dsts:
            indegree[d] += 1
    ready = [n for n in nodes if indegree[n] == 0]
    stages: list[Stage] = []
    order = list(structure.components)
    while ready:
        comp = min((n[1] for n in ready), key=order.index)
        stage = Stage(comp, [], [])
        read_here: set[str] = set()
        taken = True
        while taken:  # all inputs of a stage are set before any of its outputs is read
            taken = False
            for n in sorted(n for n in ready if n[1] == comp):
                if n[0] == "in":
                    c = incoming[(comp, n[2])]
                    if c.start_element == comp and c.start_connector in read_here:
                        continue  # fed by an output read in this very stage: next stage
                    stage.inputs.append(c)
                else:
                    stage.outputs.append(n[2])
                    read_here.add(n[2])
                ready.remove(n)
                taken = True
                for d in edges.get(n, ()):
                    indegree[d] -= 1
                    if indegree[d] == 0:
                        ready.append(d)
        stages.append(stage)
    return _defer_inputs(stages)


def _defer_inputs(stages: list[Stage]) -> list[Stage]:
    """Set inputs as late as possible: with the next read of the same component, else once at the end.

    Valid because an input only affects its own component's outputs, and every source value is
    final once read. This turns one setReal per ready source into one per component and stage.
    """
    pending: dict[str, list[Connection]] = {}
    result: list[Stage] = []
    for stage in stages:
        pending.setdefault(stage.component, []).extend(stage.inputs)
        if stage.outputs:
            result.append(Stage(stage.component, pending.pop(stage.component), list(stage.outputs)))
    for comp, inputs in pending.items():
        if inputs:
            result.append(Stage(comp, inputs, []))
    return result
