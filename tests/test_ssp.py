"""The SSP files: valid against the SSP 1.0 XSDs, checked against the FMUs, packed into a self-contained .ssp."""

from __future__ import annotations

import hashlib
import zipfile
from pathlib import Path

import pytest

from orchestrator.ssp.safety import parse_xml
from orchestrator.ssp.reader import read_system
from orchestrator.ssp.schema import xsd_problems
from orchestrator.project.files import project_files
from orchestrator.ssp.writer import pack
from orchestrator.engine.validate import problems_of

from .conftest import REPO

SSD_FILES = sorted((REPO / "ssp").glob("*.ssd"))
SSV_FILES = sorted((REPO / "ssp" / "parameters").glob("*.ssv"))


@pytest.mark.parametrize("path", SSD_FILES, ids=lambda p: p.name)
def test_every_ssd_is_valid_against_the_xsd(path):
    assert xsd_problems(parse_xml(path), "SystemStructureDescription.xsd", str(path)) == []


@pytest.mark.parametrize("path", SSV_FILES, ids=lambda p: p.name)
def test_every_ssv_is_valid_against_the_xsd(path):
    assert xsd_problems(parse_xml(path), "SystemStructureParameterValues.xsd", str(path)) == []


@pytest.mark.parametrize("path", SSD_FILES, ids=lambda p: p.name)
def test_every_ssd_validates_against_its_fmus(built, path):
    assert problems_of(path) == []


def test_the_committed_files_are_what_the_generator_writes():
    """ssp/ was written by orchestrator.project (python -m orchestrator.project); a stale file would mean the interfaces drifted."""
    for rel, data in project_files().items():
        assert (REPO / "ssp" / rel).read_bytes() == data, rel


def test_default_system_has_the_wiring_of_fig_3():
    system = read_system(REPO / "ssp" / "SystemStructure.ssd")
    assert list(system.components) == ["Reference", "PositionController", "AttitudeController", "Plant"]
    pairs = {(c.start_element, c.end_element) for c in system.connections}
    assert pairs == {("Reference", "PositionController"), ("Reference", "AttitudeController"),
                     ("Plant", "PositionController"), ("Plant", "AttitudeController"),
                     ("PositionController", "AttitudeController"), ("PositionController", "Plant"),
                     ("AttitudeController", "Plant")}
    assert system.stop_time == 30.0 and system.step_size == 1e-3
    plant = system.components["Plant"]
    assert {p.name: p.value for p in plant.parameters}["m"] == 0.65  # Table 1 through the .ssv
    switching = {p.name: p for p in system.components["AttitudeController"].parameters}["switching"]
    assert (switching.type, switching.value) == ("Enumeration", "sat")  # an item's name, the FMU's items give 1


def test_packed_ssp_is_self_contained_and_round_trips(built, tmp_path):
    ssp = built / "quadrotor.ssp"
    with zipfile.ZipFile(ssp) as zf:
        names = set(zf.namelist())
    assert "SystemStructure.ssd" in names
    assert {n for n in names if n.endswith(".fmu")} == {f"resources/{n}.fmu" for n in
                                                        ("QuadrotorPlant", "IsmcAttitudeController",
                                                         "PdPositionController", "ReferenceTrajectory")}
    original = read_system(REPO / "ssp" / "SystemStructure.ssd")
    packed = read_system(ssp, tmp_path / "work")
    assert [c.name for c in packed.components.values()] == list(original.components)
    assert packed.connections == original.connections
    for name, comp in packed.components.items():
        assert comp.parameters and [(p.name, p.value) for p in comp.parameters] == \
            [(p.name, p.value) for p in original.components[name].parameters]
        assert comp.fmu_path.read_bytes() == (built / "fmus" / Path(original.components[name].source).name).read_bytes()
    again = pack(REPO / "ssp" / "SystemStructure.ssd", tmp_path / "again.ssp", fmu_dir=built / "fmus")
    assert hashlib.sha256(again.read_bytes()).digest() == hashlib.sha256(ssp.read_bytes()).digest()
    assert problems_of(ssp) == []


def test_fmpy_reads_our_ssp(built):
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(built / "quadrotor.ssp"))
    assert [c.name for c in ssd.system.elements] == ["Reference", "PositionController", "AttitudeController", "Plant"]
    assert len(ssd.system.connections) == 32
    plant = ssd.system.elements[3]
    assert plant.parameterBindings[0].parameterValues[0].parameters[0].name == "m"


@pytest.mark.parametrize("path", SSD_FILES, ids=lambda p: p.name)
def test_every_system_carries_omsimulators_annotation_in_the_form_it_reads(path):
    """OMSimulator (OMSimulatorLib/Model.cpp, SystemWC.cpp) takes a system's type from the first ssc:Annotation of
    the System's ssd:Annotations when its type is org.openmodelica, matching the qualified names literally:
    oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster with description "oms-ma" and the stepSize."""
    from orchestrator.ssp.model import NS

    root = parse_xml(path).getroot()
    system = root.find(f"{{{NS['ssd']}}}System")
    first = system.find(f"{{{NS['ssd']}}}Annotations/{{{NS['ssc']}}}Annotation")
    assert first is not None and first.get("type") == "org.openmodelica"
    master = first.find(f"{{{NS['oms']}}}Annotations/{{{NS['oms']}}}SimulationInformation/{{{NS['oms']}}}FixedStepMaster")
    assert master is not None and master.prefix == "oms" and master.get("description") == "oms-ma"
    assert master.getparent().prefix == master.getparent().getparent().prefix == "oms"
    assert float(master.get("stepSize")) == read_system(path).step_size == 1e-3  # the same step as the OSP one
    assert float(master.get("relativeTolerance")) > 0
