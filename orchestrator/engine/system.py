"""A system structure bound to its FMUs: every name, kind, type and unit checked against the model
descriptions. `load_system` reads an .ssd/.ssp, loads its FMUs and owns the one work folder they are
extracted into."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ProblemList, QuadcosimError, SspError, a_or_an, did_you_mean
from ..ssp.model import Component, Connection, SystemStructure
from ..ssp.reader import SsdReader
from ..workfolder import WorkFolder
from .fmu import FmuModel, FmuVariable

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
class System:
    """An SSD whose components' FMUs are loaded and checked (what `load_system` returns).

    A context manager: closing it removes the work folder the FMUs were extracted into (when it owns one).
    """

    structure: SystemStructure
    models: dict[str, FmuModel]  # component name -> model
    conversions: dict[Connection, Conversion] = field(default_factory=dict)
    work_dir: Path | None = None
    work_folder: WorkFolder | None = None  # owned: removed by close()
    #: model name -> {old variable name: new name}: what the caller knows of renamed variables (for messages)
    renamed: Mapping[str, Mapping[str, str]] = field(default_factory=dict)

    @property
    def components(self) -> dict[str, Component]:
        return self.structure.components

    def variable(self, component: str, name: str) -> FmuVariable:
        model = self.models[component]
        if name not in model.variables:
            raise SspError(f"component {component!r} ({model.path.name}) has no variable {name!r}"
                           f"{missing_variable_hint(model, name, self.renamed)}", file=self.structure.origin)
        return model.variables[name]

    def outputs(self, component: str) -> list[str]:
        """The outputs the master reads (an FMI 3.0 output of a type it does not carry is left out)."""
        return [v.name for v in self.models[component].variables.values() if v.causality == "output" and v.supported]

    @property
    def origin(self) -> Path:
        """The file the system was read from (.ssd or .ssp), as the user gave it."""
        return self.structure.origin

    def output_names(self) -> list[str]:
        """Every output as 'Component.variable', in component order."""
        return [f"{c}.{v}" for c in self.components for v in self.outputs(c)]

    def without(self, component: str) -> "System":
        """This system with one component taken out, and every connection to or from it: the inputs it fed are
        then unconnected, for a caller to set (orchestrator.rl's agent takes its place this way).

        Returns: a System sharing this one's loaded FMUs and work folder, which stay this system's (closing the
            copy removes nothing).
        Raises: SspError naming an unknown component.
        """
        self.structure.component(component)
        kept = [c for c in self.structure.connections if component not in (c.start_element, c.end_element)]
        structure = dataclasses.replace(self.structure, connections=kept,
                                        components={n: c for n, c in self.components.items() if n != component})
        return System(structure, {n: m for n, m in self.models.items() if n != component},
                      {c: self.conversions[c] for c in kept if c in self.conversions}, self.work_dir)

    def close(self) -> None:
        if self.work_folder is not None:
            self.work_folder.close()
            self.work_folder = None

    def __enter__(self) -> "System":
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


def missing_variable_hint(model: FmuModel, name: str, renamed: Mapping[str, Mapping[str, str]]) -> str:
    """The end of a message about a variable `name` that `model` lacks: the name it was renamed to, when
    `renamed` (model name -> {old: new}) says so and the FMU has the new name; else a close name, or ''."""
    new = renamed.get(model.name, {}).get(name)
    if new is not None and new in model.variables:
        return f" (renamed: it is now {new!r})"
    return did_you_mean(name, model.variables)


def _check_value_type(var: FmuVariable, value, type_: str) -> str | None:
    fmu_type = "Integer" if var.type == "Enumeration" else var.type
    given = "Integer" if type_ == "Enumeration" else type_
    if fmu_type != given:
        return f"is {given} in the parameter set but {var.type} in the FMU"
    return None


def bind(structure: SystemStructure, work_dir: Path, problems: ProblemList,
         renamed: Mapping[str, Mapping[str, str]] | None = None) -> System:
    """Load every component's FMU (once per file) and check the system against them, collecting problems;
    `renamed` as for `load_system`."""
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
    bound = System(structure, models, work_dir=work_dir, renamed=dict(renamed or {}))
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
                                      f"{missing_variable_hint(model, conn.name, bound.renamed)}", file=label,
                                      line=conn.line))
                continue
            if not var.supported:
                problems.add(SspError(f"{where}: {var.unsupported_reason()}", file=label, line=conn.line))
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
        for index, p in enumerate(comp.parameters):
            var = model.variables.get(p.name)
            where = f"component {comp.name!r}, parameter {p.name!r}"
            if var is None:
                problems.add(SspError(f"{where}: {model.path.name} has no variable of that name"
                                      f"{missing_variable_hint(model, p.name, bound.renamed)}", file=p.file,
                                      line=p.line))
                continue
            if not var.supported:
                problems.add(SspError(f"{where}: {var.unsupported_reason()}", file=p.file, line=p.line))
                continue
            if var.causality not in ("parameter", "input"):
                problems.add(SspError(f"{where}: the FMU variable is {a_or_an(var.causality)}; only parameters and inputs "
                                      "take start values", file=p.file, line=p.line))
            mismatch = _check_value_type(var, p.value, p.type)
            if mismatch:
                problems.add(SspError(f"{where}: {mismatch}", file=p.file, line=p.line))
            elif var.type == "Enumeration" and var.items is not None:
                try:  # an item name (SSP 1.0) or number, checked against the FMU's items
                    comp.parameters[index] = dataclasses.replace(p, value=var.enumeration_value(p.value))
                except ValueError as error:
                    problems.add(SspError(f"{where}: {error}", file=p.file, line=p.line))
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
        if ts and te and ts != te:  # no conversion between types (SSP 1.0 §5.3.2 has none either)
            problems.add(SspError(f"{where}: type mismatch, {ts} to {te}", file=label, line=c.line))
        elif vs is not None and ve is not None and vs.type == ve.type == "Enumeration" and vs.items != ve.items:
            problems.add(SspError(f"{where}: the enumerations differ ({vs.declared_type}: "
                                  f"{', '.join(f'{n} = {v}' for n, v in vs.items or ())}; {ve.declared_type}: "
                                  f"{', '.join(f'{n} = {v}' for n, v in ve.items or ())})", file=label, line=c.line))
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


def load_system(path: Path, work_dir: Path | None = None,
                renamed: Mapping[str, Mapping[str, str]] | None = None) -> System:
    """Read an .ssd/.ssp and load its FMUs, every name, type and unit checked against them.

    Parameters: `path` an .ssd, an .ssp or a folder with a SystemStructure.ssd; `work_dir` a folder to
    extract into (kept), else a work folder that the returned System owns and removes when closed;
    `renamed` model name -> {old variable name: new name}, so that a message about an old name names the new
    one (the System keeps it for the messages of --set and the like).
    Returns: the System (use it in a `with` block).
    Raises: SspError listing every problem found (nothing is left in the temporary directory).
    """
    folder: WorkFolder | None = None
    if work_dir is None:
        folder = WorkFolder("system")
        work = folder.path
    else:
        work = Path(work_dir)
    problems = ProblemList()
    try:
        reader = SsdReader(Path(path), work)
        structure = reader.read()
        problems.extend(reader.problems)
        if structure is None or problems:
            raise SspError(problems.joined())
        bound = bind(structure, work, problems, renamed)
        if problems:
            raise SspError(problems.joined())
    except BaseException:
        if folder is not None:
            folder.close()
        raise
    bound.work_folder = folder
    return bound
