"""Writing SSP 1.0 files: parameter sets (.ssv) from a block's declarations, system structures (.ssd)
from a wiring list, and self-contained .ssp archives from any .ssd.

The project's own files in ssp/ are made from these by `orchestrator.project.files.write_project_files`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping, Protocol, Sequence

from lxml import etree

from ..archive import write_zip
from ..errors import SspError
from .literals import format_literal
from .model import NS, OMS_ANNOTATION, OSP_ANNOTATION
from .reader import exists, read_system
from .safety import parse_xml

SSC, SSD, SSV, OSP, OMS = (f"{{{NS[p]}}}" for p in ("ssc", "ssd", "ssv", "osp", "oms"))
NSMAP_SSD = {"ssd": NS["ssd"], "ssc": NS["ssc"], "ssv": NS["ssv"], "osp": NS["osp"], "oms": NS["oms"]}
NSMAP_SSV = {"ssv": NS["ssv"], "ssc": NS["ssc"]}


#: unit name -> its SI base-unit exponents, as SSP's BaseUnit attributes ({"kg": 1, "m": 2, "s": -2})
UnitTable = Mapping[str, Mapping[str, int]]


def _units_element(parent: etree._Element, tag: str, used: Iterable[str], units: UnitTable) -> None:
    el = etree.SubElement(parent, tag)
    for name in sorted(set(used)):
        if name not in units:
            raise SspError(f"unit {name!r} has no definition in the unit table the writer was given")
        u = etree.SubElement(el, f"{SSC}Unit", name=name)
        etree.SubElement(u, f"{SSC}BaseUnit", {k: str(v) for k, v in units[name].items()})


def parameter_set(name: str, variables: Sequence, overrides: Mapping[str, object] | None = None,
                  description: str | None = None, *, units: UnitTable) -> bytes:
    """An .ssv with every parameter of a block (name, type, start value, unit); an Enumeration's value is its
    item's name (SSP 1.0: ssv:Enumeration value="sat"), found in the variable's `items` ((name, value) pairs).

    Parameters:
        name: the parameter set's name.
        variables: the block's declarations (objects with name, causality, type, start and unit).
        units: the definition of every unit the parameters use (the block author's table).
        overrides: name -> value written instead of a declaration's start value.
        description: the set's description attribute.
    Returns: the .ssv file's bytes.
    Raises: SspError for a unit missing from `units`.
    """
    overrides = overrides or {}
    root = etree.Element(f"{SSV}ParameterSet", nsmap=NSMAP_SSV, version="1.0", name=name)
    if description:
        root.set("description", description)
    params = etree.SubElement(root, f"{SSV}Parameters")
    used = []
    for v in variables:
        if v.causality != "parameter":
            continue
        p = etree.SubElement(params, f"{SSV}Parameter", name=v.name)
        value = overrides.get(v.name, v.start)
        if v.type == "Enumeration":
            names = {int(item_value): item_name for item_name, item_value, *_ in v.items}
            attrs = {"value": value if isinstance(value, str) else names[int(value)]}  # type: ignore[call-overload]
        else:
            attrs = {"value": format_literal(value, v.type)}
        if v.type == "Real":
            attrs["unit"] = v.unit
            used.append(v.unit)
        etree.SubElement(p, f"{SSV}{v.type}", attrs)
    if used:
        _units_element(root, f"{SSV}Units", used, units)
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


class VariableDeclaration(Protocol):
    """What the writer reads of one declared variable (fmus.fmi.variables.Variable is one)."""

    @property
    def name(self) -> str: ...
    @property
    def causality(self) -> str: ...
    @property
    def type(self) -> str: ...
    @property
    def unit(self) -> str: ...


class BlockDeclarations(Protocol):
    """What the writer reads of a block class: its declared variables."""

    @property
    def VARIABLES(self) -> Sequence[VariableDeclaration]: ...


@dataclass(frozen=True)
class ComponentSpec:
    name: str
    block: BlockDeclarations  # the Block class (for connector types and units)
    source: str  # FMU path relative to the .ssd
    parameters: str | None  # .ssv path relative to the .ssd
    inputs: tuple[str, ...]  # input connectors to declare


def system_structure(name: str, description: str, components: Sequence[ComponentSpec],
                     connections: Sequence[tuple[str, str, str, str]], stop_time: float, step: float, *,
                     units: UnitTable) -> bytes:
    """An .ssd: components with typed connectors (declared inputs, every output), connections, units.

    Parameters:
        name, description: the system's.
        components: each component's name, block declarations, FMU and parameter-set paths.
        connections: (start element, start connector, end element, end connector).
        stop_time, step: the DefaultExperiment's stop time and the fixed step [s].
        units: the definition of every unit a connector uses.
    Returns: the .ssd file's bytes.
    Raises: SspError for a unit missing from `units`.
    """
    root = etree.Element(f"{SSD}SystemStructureDescription", nsmap=NSMAP_SSD, version="1.0", name=name)
    system = etree.SubElement(root, f"{SSD}System", name=name, description=description)
    elements = etree.SubElement(system, f"{SSD}Elements")
    used = []
    for spec in components:
        comp = etree.SubElement(elements, f"{SSD}Component", name=spec.name,
                                type="application/x-fmu-sharedlibrary", source=spec.source)
        connectors = etree.SubElement(comp, f"{SSD}Connectors")
        declared = {v.name: v for v in spec.block.VARIABLES}
        names = list(spec.inputs) + [v.name for v in spec.block.VARIABLES if v.causality == "output"]
        for cname in names:
            v = declared[cname]
            c = etree.SubElement(connectors, f"{SSD}Connector", name=cname, kind=v.causality)
            if v.type == "Real":
                etree.SubElement(c, f"{SSC}Real", unit=v.unit)
                used.append(v.unit)
            else:
                etree.SubElement(c, f"{SSC}{v.type}")
        if spec.parameters:
            bindings = etree.SubElement(comp, f"{SSD}ParameterBindings")
            etree.SubElement(bindings, f"{SSD}ParameterBinding", source=spec.parameters)
    conns = etree.SubElement(system, f"{SSD}Connections")
    for se, sc, ee, ec in connections:
        etree.SubElement(conns, f"{SSD}Connection", startElement=se, startConnector=sc, endElement=ee, endConnector=ec)
    _oms_annotation(system, step)
    _units_element(root, f"{SSD}Units", used, units)
    ex = etree.SubElement(root, f"{SSD}DefaultExperiment", startTime="0.0", stopTime=format_literal(stop_time, "Real"))
    ann = etree.SubElement(etree.SubElement(ex, f"{SSD}Annotations"), f"{SSC}Annotation", type=OSP_ANNOTATION)
    etree.SubElement(etree.SubElement(ann, f"{OSP}Algorithm"), f"{OSP}FixedStepAlgorithm", baseStepSize=format_literal(step, "Real"))
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def _oms_annotation(system: etree._Element, step: float) -> None:
    """OMSimulator's vendor annotation of a system: a fixed-step master ("oms-ma") at the system's step. OMSimulator
    takes a system's type only from it, and reads only the first ssc:Annotation of ssd:Annotations."""
    annotations = etree.SubElement(system, f"{SSD}Annotations")
    annotation = etree.SubElement(annotations, f"{SSC}Annotation", type=OMS_ANNOTATION)
    information = etree.SubElement(etree.SubElement(annotation, f"{OMS}Annotations"), f"{OMS}SimulationInformation")
    etree.SubElement(information, f"{OMS}FixedStepMaster", description="oms-ma", stepSize=format_literal(step, "Real"),
                     relativeTolerance="0.0001")


# ---- packing ---------------------------------------------------------------------------------------
def pack(ssd_path: Path, out: Path, fmu_dir: Path | None = None) -> Path:
    """A self-contained .ssp: SystemStructure.ssd at the root, FMUs and .ssv files under resources/.

    The .ssd is checked first (every file it references must exist); sources are rewritten to the
    archive's layout; with `fmu_dir`, the FMUs are taken from there by file name. The archive is
    byte-reproducible (sorted entries, fixed time stamps).
    """
    ssd_path = Path(ssd_path)
    tree = parse_xml(ssd_path)
    root = tree.getroot()
    base = ssd_path.parent
    files: dict[str, bytes] = {}

    def take(rel: str, fmu: bool = False) -> str:
        src = (Path(fmu_dir) / Path(rel).name) if (fmu and fmu_dir is not None) else (base / rel)
        if not exists(src):
            raise SspError(f"referenced file {rel!r} not found (run `quadcosim build` first?)", file=ssd_path)
        arc = f"resources/{src.name}"
        data = src.read_bytes()
        if arc in files and files[arc] != data:
            raise SspError(f"two different files are both named {src.name!r}", file=ssd_path)
        files[arc] = data
        return arc

    for comp in root.iter(f"{SSD}Component"):
        comp.set("source", take(comp.get("source", ""), fmu=True))
    for binding in root.iter(f"{SSD}ParameterBinding"):
        if source := binding.get("source"):
            binding.set("source", take(source))
    files["SystemStructure.ssd"] = etree.tostring(tree, pretty_print=True, xml_declaration=True, encoding="UTF-8")
    out = write_zip(Path(out), files)
    read_system(out)  # the packed archive must read back without problems (in a work folder it removes)
    return out
