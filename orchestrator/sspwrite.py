"""Writing SSP 1.0 files: parameter sets (.ssv) from a block's declarations, system structures (.ssd)
from a wiring list, and self-contained .ssp archives from any .ssd.

The files in ssp/ were produced by `python -m orchestrator.sspwrite` (see `write_project_files`) and are
plain data from then on: edit them, or copy one to make a variant.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

from lxml import etree

from .safety import parse_xml
from .ssd import NS, OSP_ANNOTATION, read_system

SSC, SSD, SSV, OSP = (f"{{{NS[p]}}}" for p in ("ssc", "ssd", "ssv", "osp"))
NSMAP_SSD = {"ssd": NS["ssd"], "ssc": NS["ssc"], "ssv": NS["ssv"], "osp": NS["osp"]}
NSMAP_SSV = {"ssv": NS["ssv"], "ssc": NS["ssc"]}


def _units_element(parent: etree._Element, tag: str, units: Iterable[str]) -> None:
    from fmus.fmi.variables import UNITS

    el = etree.SubElement(parent, tag)
    for name in sorted(set(units)):
        u = etree.SubElement(el, f"{SSC}Unit", name=name)
        etree.SubElement(u, f"{SSC}BaseUnit", {k: str(v) for k, v in UNITS[name].items()})


def _literal(value: object, kind: str) -> str:
    if kind == "Boolean":
        return "true" if value else "false"
    if kind == "Integer":
        return str(int(value))  # type: ignore[arg-type]
    return repr(float(value))  # type: ignore[arg-type]


def parameter_set(name: str, variables: Sequence, overrides: dict[str, object] | None = None,
                  description: str | None = None) -> bytes:
    """An .ssv with every parameter of a block (name, type, start value, unit)."""
    overrides = overrides or {}
    root = etree.Element(f"{SSV}ParameterSet", nsmap=NSMAP_SSV, version="1.0", name=name)
    if description:
        root.set("description", description)
    params = etree.SubElement(root, f"{SSV}Parameters")
    units = []
    for v in variables:
        if v.causality != "parameter":
            continue
        p = etree.SubElement(params, f"{SSV}Parameter", name=v.name)
        attrs = {"value": _literal(overrides.get(v.name, v.start), v.type)}
        if v.type == "Real":
            attrs["unit"] = v.unit
            units.append(v.unit)
        etree.SubElement(p, f"{SSV}{v.type}", attrs)
    if units:
        _units_element(root, f"{SSV}Units", units)
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


@dataclass(frozen=True)
class ComponentSpec:
    name: str
    block: type  # the Block class (for connector types and units)
    source: str  # FMU path relative to the .ssd
    parameters: str | None  # .ssv path relative to the .ssd
    inputs: tuple[str, ...]  # input connectors to declare


def system_structure(name: str, description: str, components: Sequence[ComponentSpec],
                     connections: Sequence[tuple[str, str, str, str]], stop_time: float, step: float) -> bytes:
    """An .ssd: components with typed connectors (declared inputs, every output), connections, units."""
    root = etree.Element(f"{SSD}SystemStructureDescription", nsmap=NSMAP_SSD, version="1.0", name=name)
    system = etree.SubElement(root, f"{SSD}System", name=name, description=description)
    elements = etree.SubElement(system, f"{SSD}Elements")
    units = []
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
                units.append(v.unit)
            else:
                etree.SubElement(c, f"{SSC}{v.type}")
        if spec.parameters:
            bindings = etree.SubElement(comp, f"{SSD}ParameterBindings")
            etree.SubElement(bindings, f"{SSD}ParameterBinding", source=spec.parameters)
    conns = etree.SubElement(system, f"{SSD}Connections")
    for se, sc, ee, ec in connections:
        etree.SubElement(conns, f"{SSD}Connection", startElement=se, startConnector=sc, endElement=ee, endConnector=ec)
    _units_element(root, f"{SSD}Units", units)
    ex = etree.SubElement(root, f"{SSD}DefaultExperiment", startTime="0.0", stopTime=repr(float(stop_time)))
    ann = etree.SubElement(etree.SubElement(ex, f"{SSD}Annotations"), f"{SSC}Annotation", type=OSP_ANNOTATION)
    etree.SubElement(etree.SubElement(ann, f"{OSP}Algorithm"), f"{OSP}FixedStepAlgorithm", baseStepSize=repr(float(step)))
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


# ---- packing ---------------------------------------------------------------------------------------
def pack(ssd_path: Path, out: Path, fmu_dir: Path | None = None) -> Path:
    """A self-contained .ssp: SystemStructure.ssd at the root, FMUs and .ssv files under resources/.

    The .ssd is checked first (every file it references must exist); sources are rewritten to the
    archive's layout; with `fmu_dir`, the FMUs are taken from there by file name. The archive is
    byte-reproducible (sorted entries, fixed time stamps).
    """
    from fmus.fmi.build import write_zip

    ssd_path = Path(ssd_path)
    tree = parse_xml(ssd_path)
    root = tree.getroot()
    base = ssd_path.parent
    files: dict[str, bytes] = {}

    def take(rel: str, fmu: bool = False) -> str:
        src = (Path(fmu_dir) / Path(rel).name) if (fmu and fmu_dir is not None) else (base / rel)
        if not src.exists():
            from .errors import SspError

            raise SspError(f"referenced file {rel!r} not found (run `quadcosim build` first?)", file=ssd_path)
        arc = f"resources/{src.name}"
        data = src.read_bytes()
        if arc in files and files[arc] != data:
            from .errors import SspError

            raise SspError(f"two different files are both named {src.name!r}", file=ssd_path)
        files[arc] = data
        return arc

    for comp in root.iter(f"{SSD}Component"):
        comp.set("source", take(comp.get("source"), fmu=True))
    for binding in root.iter(f"{SSD}ParameterBinding"):
        if binding.get("source"):
            binding.set("source", take(binding.get("source")))
    files["SystemStructure.ssd"] = etree.tostring(tree, pretty_print=True, xml_declaration=True, encoding="UTF-8")
    out = write_zip(Path(out), files)
    import tempfile

    with tempfile.TemporaryDirectory(prefix="quadcosim-pack-") as work:  # not left behind in TMPDIR
        read_system(out, Path(work))  # the packed archive must read back without problems
    return out


# ---- the project's own files -------------------------------------------------------------------------
FIG3_CONNECTIONS: tuple[tuple[str, str, str, str], ...] = (
    *(("Reference", f"{a}_d", "PositionController", f"{a}_d") for a in ("x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az")),
    ("Reference", "psi_d", "PositionController", "psi_d"),
    *(("Reference", n, "AttitudeController", n) for n in ("psi_d", "psi_d_dot", "psi_d_ddot")),
    *(("Plant", n, "PositionController", n) for n in ("x", "y", "z", "vx", "vy", "vz")),
    *(("Plant", n, "AttitudeController", n) for n in ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot", "Omega_d")),
    ("PositionController", "phi_d", "AttitudeController", "phi_d"),
    ("PositionController", "theta_d", "AttitudeController", "theta_d"),
    ("PositionController", "u1", "Plant", "u1"),
    *(("AttitudeController", n, "Plant", n) for n in ("u2", "u3", "u4")),
)

#: the Wind component drives the plant's disturbance inputs (force in the earth frame, torque in the body frame)
WIND_CONNECTIONS: tuple[tuple[str, str, str, str], ...] = tuple(
    ("Wind", n, "Plant", n) for n in ("Fx", "Fy", "Fz", "tau_x", "tau_y", "tau_z"))


def _inputs_of(connections, component: str) -> tuple[str, ...]:
    return tuple(ec for _, _, ee, ec in connections if ee == component)


def project_files() -> dict[str, bytes]:
    """ssp/ path -> content of the default system, its parameter sets and its variants."""
    from fmus.blocks import block_class

    plant, ismc, pd, ref, pid, wind = (block_class(n) for n in ("QuadrotorPlant", "IsmcAttitudeController",
                                                                "PdPositionController", "ReferenceTrajectory",
                                                                "PidAttitudeController", "WindDisturbance"))
    files = {
        "parameters/Plant.ssv": parameter_set("Plant", plant.VARIABLES, description="Table 1 (SPEC §2)"),
        "parameters/AttitudeController.ssv": parameter_set("AttitudeController", ismc.VARIABLES,
                                                           description="Table 2 (SPEC §2, §7, §8)"),
        "parameters/PositionController.ssv": parameter_set("PositionController", pd.VARIABLES,
                                                           description="Table 3 (SPEC §2, §8)"),
        "parameters/Reference.ssv": parameter_set("Reference", ref.VARIABLES, description="SPEC §10 helix"),
        "parameters/PidAttitudeController.ssv": parameter_set(
            "AttitudeController", pid.VARIABLES, description="computed-torque PID, swapped in for the ISMC"),
        "parameters/Wind.ssv": parameter_set(
            "Wind", wind.VARIABLES, description="a moderate gusty wind in +x: 0.5 N mean, 0.25 N RMS gusts in x and y"),
    }

    def spec(name, block, fmu, ssv, connections):
        return ComponentSpec(name, block, f"../build/fmus/{fmu}.fmu", f"parameters/{ssv}.ssv",
                             _inputs_of(connections, name))

    def fig3(attitude_block, attitude_fmu, attitude_ssv, connections=FIG3_CONNECTIONS, plant_inputs=None):
        comps = [spec("Reference", ref, "ReferenceTrajectory", "Reference", connections),
                 spec("PositionController", pd, "PdPositionController", "PositionController", connections),
                 spec("AttitudeController", attitude_block, attitude_fmu, attitude_ssv, connections),
                 spec("Plant", plant, "QuadrotorPlant", "Plant", connections)]
        return comps

    files["SystemStructure.ssd"] = system_structure(
        "QuadrotorIsmcLoop", "Fig. 3: reference, PD position loop with inversion, ISMC attitude loop, quadrotor",
        fig3(ismc, "IsmcAttitudeController", "AttitudeController"), FIG3_CONNECTIONS, 30.0, 1e-3)
    no_omega = tuple(c for c in FIG3_CONNECTIONS if c[3] != "Omega_d")  # the PID has no gyroscopic input
    with_wind = FIG3_CONNECTIONS + WIND_CONNECTIONS
    files["Wind.ssd"] = system_structure(
        "QuadrotorIsmcLoopInWind", "Fig. 3 with a wind/disturbance block driving the plant's disturbance inputs",
        [*fig3(ismc, "IsmcAttitudeController", "AttitudeController", with_wind),
         spec("Wind", wind, "WindDisturbance", "Wind", with_wind)], with_wind, 30.0, 1e-3)
    files["PidAttitude.ssd"] = system_structure(
        "QuadrotorPidLoop", "Fig. 3 with the ISMC swapped for a computed-torque PID attitude controller",
        fig3(pid, "PidAttitudeController", "PidAttitudeController", no_omega), no_omega, 30.0, 1e-3)
    from .sspwrite_realistic import realistic_files  # SPEC §20: Realistic.ssd, its variants and parameter sets

    files.update(realistic_files())
    return files


def write_project_files(ssp_dir: Path) -> list[Path]:
    written = []
    for rel, data in project_files().items():
        path = Path(ssp_dir) / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        written.append(path)
    return written


if __name__ == "__main__":  # python -m orchestrator.sspwrite [ssp_dir]
    for p in write_project_files(Path(sys.argv[1] if len(sys.argv) > 1 else "ssp")):
        print(p)
