"""A system of FMUs as one FMI 2.0 (or FMI 3.0) co-simulation FMU: fmu-manipulation-toolbox's FMU container around
the system's FMUs, wired as the .ssd says, with the .ssv values as start values, every output and parameter
(and every unconnected input) exposed as ``Component.variable``. The container steps its FMUs Jacobi-type
("parallel" mode, one thread) on the .ssd's step. Its inner FMUs are pythonfmu FMUs: the importing process
must provide Python (see docs/interop.md).
"""

from __future__ import annotations

import hashlib
import logging
import re
import shutil
import uuid
import zipfile
from pathlib import Path

from lxml import etree

from ..archive import write_zip
from ..engine.schedule import schedule
from ..engine.system import load_system
from ..errors import InputError, SspError
from ..ssp.literals import format_literal
from ..ssp.model import BASE_UNITS
from ..workfolder import WorkFolder

log = logging.getLogger(__name__)


class _Collect(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


def build_container(ssp: Path, out: Path, *, step: float | None = None, fmi_version: int = 2) -> Path:
    """The system of an .ssd/.ssp as one FMI 2.0 co-simulation FMU (fmu-manipulation-toolbox's container), or
    as an FMI 3.0 one (`fmi_version=3`; the toolbox embeds FMUs of the container's FMI version).

    Components are embedded in feedthrough order (so the container initializes each FMU after the
    ones it depends on), connections become the container's links, the .ssv values its start values;
    every output, every parameter and every unconnected input of a component is exposed as
    'Component.variable'. The container steps its FMUs Jacobi-type on the .ssd's step (or `step`).
    The file is byte-reproducible: the toolbox's random GUID, time stamp and user name are replaced.
    """
    try:
        from fmu_manipulation_toolbox.container import FMUContainer, FMUContainerError
    except ModuleNotFoundError:
        raise InputError("the container FMU needs fmu-manipulation-toolbox, in quadcosim's 'interop' extra: "
                         "pip install 'quadcosim[interop]'") from None

    out = Path(out)
    identifier = out.stem
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", identifier):
        raise InputError(f"{out}: the container's file name must be a C identifier (it names its binary)")
    with load_system(Path(ssp)) as bound:
        structure = bound.structure
        for c in structure.connections:
            if not bound.conversions[c].identity:
                raise InputError(f"{ssp}: connection {c.start} -> {c.end} has a LinearTransformation or a unit "
                                 "conversion, which the container's links cannot apply")
        h = step if step is not None else (structure.step_size or 1e-3)
        order: list[str] = []
        for stage in schedule(bound, {}):
            if stage.component not in order and stage.outputs:
                order.append(stage.component)
        order += [c for c in structure.components if c not in order]
        connected = {(c.end_element, c.end_connector) for c in structure.connections}

        folder = WorkFolder("container")
        work = folder.path
        toolbox_log = logging.getLogger("fmu_manipulation_toolbox")
        collect = _Collect()
        saved = (toolbox_log.level, toolbox_log.propagate)
        toolbox_log.addHandler(collect)
        toolbox_log.setLevel(logging.INFO)
        toolbox_log.propagate = False  # its INFO lines are for its own CLI; errors are raised below
        try:
            for comp in order:
                shutil.copyfile(structure.components[comp].fmu_path, work / f"{comp}.fmu")
            container = FMUContainer(identifier, work, fmi_version=fmi_version)
            container.start_time = structure.start_time
            container.stop_time = structure.stop_time
            for comp in order:
                container.get_fmu(f"{comp}.fmu")
            for c in structure.connections:
                container.add_link(f"{c.start_element}.fmu", c.start_connector, f"{c.end_element}.fmu", c.end_connector)
            for comp in order:
                model = bound.models[comp]
                for p in structure.components[comp].parameters:
                    container.add_start_value(f"{comp}.fmu", p.name, format_literal(p.value))
                for v in model.variables.values():
                    name = f"{comp}.{v.name}"
                    if v.causality == "output":
                        container.add_output(f"{comp}.fmu", v.name, name)
                    elif v.causality == "parameter" or (v.causality == "input" and (comp, v.name) not in connected):
                        container.add_input(name, f"{comp}.fmu", v.name)
            container.make_fmu(out.name, step_size=h, sequential=False, mt=False)
        except FMUContainerError as error:
            raise SspError(f"fmu-manipulation-toolbox refused the container: {error}", file=ssp) from None
        finally:
            toolbox_log.removeHandler(collect)
            toolbox_log.setLevel(saved[0])
            toolbox_log.propagate = saved[1]
        try:
            errors = [r.getMessage() for r in collect.records if r.levelno >= logging.ERROR]
            if errors:
                raise SspError("fmu-manipulation-toolbox: " + "; ".join(errors), file=ssp)
            path = _finish_container(work / out.name, out, bound, order, structure.system_name)
        finally:
            folder.close()
    return path


def _base_units(md) -> dict[str, dict[str, str]]:
    """unit name -> the attributes of its BaseUnit in an FMU's own UnitDefinitions (fmpy's model description):
    the nonzero exponents, and factor and offset where they are not 1 and 0."""
    out: dict[str, dict[str, str]] = {}
    for unit in md.unitDefinitions:
        base = unit.baseUnit
        if base is None:
            continue
        attrs = {k: str(int(getattr(base, k))) for k in BASE_UNITS if int(getattr(base, k, 0) or 0)}
        factor, offset = float(getattr(base, "factor", 1.0) or 1.0), float(getattr(base, "offset", 0.0) or 0.0)
        if factor != 1.0:
            attrs["factor"] = format_literal(factor, "Real")
        if offset != 0.0:
            attrs["offset"] = format_literal(offset, "Real")
        out[unit.name] = attrs
    return out


def _finish_container(built: Path, out: Path, bound, order: list[str], system_name: str) -> Path:
    """Units and output dependencies from the inner FMUs, a content-derived GUID (FMI 3.0: instantiation token),
    fixed time stamps."""
    with zipfile.ZipFile(built) as zf:
        files = {info.filename: zf.read(info) for info in zf.infolist() if not info.is_dir()}
    root = etree.fromstring(files["modelDescription.xml"])
    fmi3 = root.get("fmiVersion", "").startswith("3.")
    variables = root.find("ModelVariables")
    assert variables is not None  # the toolbox writes every element read here, and each variable's attributes
    index = {sv.get("name"): i for i, sv in enumerate(variables, start=1)}
    vr_of = {sv.get("name"): sv.get("valueReference", "") for sv in variables}
    units: dict[str, dict[str, str]] = {}  # unit name -> its BaseUnit attributes, as the inner FMU defines it
    enumerations: dict[str, tuple[tuple[str, int], ...]] = {}  # declared type -> items
    for sv in variables:
        comp, sep, var = sv.get("name", "").partition(".")
        model = bound.models.get(comp)
        if not sep or model is None or var not in model.variables:
            continue  # the container's own variables (time, links)
        inner = model.variables[var]
        # the toolbox exposes an Enumeration as the type it travels as (fmi2Integer, fmi3Int64): named again here
        typed = sv if fmi3 and sv.tag == "Int64" else sv.find("Integer")
        if inner.type == "Enumeration" and inner.items and inner.declared_type and typed is not None:
            typed.tag = "Enumeration"
            typed.set("declaredType", inner.declared_type)
            enumerations.setdefault(inner.declared_type, inner.items)
        unit = inner.unit
        definition = _base_units(model.md).get(unit) if unit else None
        real = sv if fmi3 and sv.tag == "Float64" else sv.find("Real")
        if real is None or definition is None:
            continue
        if units.setdefault(unit, definition) != definition:
            log.warning("%s defines unit %r unlike an FMU before it: the container keeps the first definition",
                        model.path.name, unit)
            continue
        real.set("unit", unit)
    after = root.find("CoSimulation")
    assert after is not None
    if units:  # UnitDefinitions come right after CoSimulation (fmi2ModelDescription.xsd, fmi3ModelDescription.xsd)
        definitions = etree.Element("UnitDefinitions")
        for name in sorted(units):
            u = etree.SubElement(definitions, "Unit", name=name)
            etree.SubElement(u, "BaseUnit", units[name])
        after.addnext(definitions)
        after = definitions
    if enumerations:  # then TypeDefinitions
        types = etree.Element("TypeDefinitions")
        for type_name, items in sorted(enumerations.items()):
            parent = (etree.SubElement(types, "EnumerationType", name=type_name) if fmi3 else
                      etree.SubElement(etree.SubElement(types, "SimpleType", name=type_name), "Enumeration"))
            for item_name, value in items:
                etree.SubElement(parent, "Item", name=item_name, value=str(value))
        after.addnext(types)
    # an output depends directly on a container input only through its own FMU's declared feedthrough
    if fmi3:
        by_vr = {sv.get("valueReference"): sv.get("name", "") for sv in variables}
        for unknown in root.findall("ModelStructure/Output"):
            comp, _, var = by_vr[unknown.get("valueReference")].partition(".")
            deps = bound.models[comp].output_dependencies.get(var, ())
            unknown.set("dependencies", " ".join(vr_of[f"{comp}.{d}"] for d in deps if f"{comp}.{d}" in vr_of))
    outputs = root.find("ModelStructure/Outputs")
    if outputs is not None:
        for unknown in outputs:
            comp, _, var = variables[int(unknown.get("index", "")) - 1].get("name", "").partition(".")
            deps = bound.models[comp].output_dependencies.get(var, ())
            unknown.set("dependencies", " ".join(str(index[f"{comp}.{d}"]) for d in deps if f"{comp}.{d}" in index))
    root.set("author", "quadcosim")
    root.set("description", f"{system_name} as one FMU: {', '.join(order)} (fmu-manipulation-toolbox container; "
                            "the inner FMUs are pythonfmu FMUs and need Python in the host process)")
    if "generationDateAndTime" in root.attrib:
        del root.attrib["generationDateAndTime"]
    token = "instantiationToken" if fmi3 else "guid"
    root.set(token, "")
    digest = hashlib.sha256()
    for name in sorted(files):
        if name != "modelDescription.xml":
            digest.update(name.encode() + b"\0" + files[name] + b"\0")
    digest.update(etree.tostring(root))
    root.set(token, "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "quadcosim:" + digest.hexdigest())) + "}")
    files["modelDescription.xml"] = etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
    return write_zip(out, files)
