"""Bad .ssd/.ssv/.ssp input: one clear message naming the file, the element and its line, exit code 2,
no traceback, nothing written; `quadcosim validate` lists every problem of a file at once.

Every malformed input is an edited copy of ssp/SystemStructure.ssd (or of an .ssv) made here.
"""

from __future__ import annotations

import copy
import re
import zipfile
from pathlib import Path

import pytest
from lxml import etree

from .conftest import REPO
from .helpers import SSD, Sandbox, connection, edited_copy

SSC = "{http://ssp-standard.org/SSP1/SystemStructureCommon}"
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"


def component(root: etree._Element, name: str) -> etree._Element:
    return next(c for c in root.iter(f"{SSD}Component") if c.get("name") == name)


def connector(root: etree._Element, comp: str, name: str) -> etree._Element:
    return next(c for c in component(root, comp).iter(f"{SSD}Connector") if c.get("name") == name)


def add_connector(root: etree._Element, comp: str, name: str, kind: str, type_: str, unit: str | None = None):
    c = etree.SubElement(component(root, comp).find(f"{SSD}Connectors"), f"{SSD}Connector", name=name, kind=kind)
    etree.SubElement(c, f"{SSC}{type_}", **({"unit": unit} if unit else {}))
    return c


def add_connection(root: etree._Element, start: str, end: str) -> etree._Element:
    (se, sc), (ee, ec) = start.split("."), end.split(".")
    connections = root.find(f"{SSD}System/{SSD}Connections")
    return etree.SubElement(connections, f"{SSD}Connection", startElement=se, startConnector=sc, endElement=ee,
                            endConnector=ec)


def line_of(path: Path, find) -> int:
    """The line of the element `find(root)` in the file as written."""
    return find(etree.parse(str(path)).getroot()).sourceline


# ---- the cases: (edit of the .ssd, element whose line the message names, fragments of the message) ----
def unknown_component(root):
    connection(root, "Plant.y", "PositionController.y").set("startElement", "Plnt")


def unknown_connector(root):
    connection(root, "Plant.x", "PositionController.x").set("endConnector", "xx")


def connector_not_in_fmu(root):
    connector(root, "Plant", "phi_dot").set("name", "phidot")
    connection(root, "Plant.phi_dot", "AttitudeController.phi_dot").set("startConnector", "phidot")


def output_to_output(root):
    c = connection(root, "Plant.x", "PositionController.x")
    c.set("endElement", "Reference")
    c.set("endConnector", "x_d")


def input_to_input(root):
    c = connection(root, "Plant.y", "PositionController.y")
    c.set("startElement", "PositionController")
    c.set("startConnector", "x")


def real_to_integer(root):
    add_connector(root, "AttitudeController", "derivative_mode", "parameter", "Integer")
    add_connection(root, "Plant.z", "AttitudeController.derivative_mode")


def declared_type_disagrees(root):
    add_connector(root, "AttitudeController", "derivative_mode", "parameter", "Real")


def unit_mismatch(root):
    connection(root, "Plant.phi", "AttitudeController.phi").set("startConnector", "x")


def missing_fmu(root):
    component(root, "Plant").set("source", str(REPO / "build" / "fmus" / "NoSuchPlant.fmu"))


def duplicate_component(root):
    plant = component(root, "Plant")
    plant.getparent().append(copy.deepcopy(plant))


def connection_to_nowhere(root):
    connection(root, "AttitudeController.u2", "Plant.u2").set("endElement", "Rotors")


def unknown_system_parameter(root):
    system = root.find(f"{SSD}System")
    bindings = etree.Element(f"{SSD}ParameterBindings")
    system.insert(list(system).index(system.find(f"{SSD}Elements")), bindings)  # where the XSD wants it
    binding = etree.SubElement(bindings, f"{SSD}ParameterBinding")
    values = etree.SubElement(binding, f"{SSD}ParameterValues")
    pset = etree.SubElement(values, f"{SSV}ParameterSet", version="1.0", name="overrides")
    p = etree.SubElement(etree.SubElement(pset, f"{SSV}Parameters"), f"{SSV}Parameter", name="Plnt.m")
    etree.SubElement(p, f"{SSV}Real", value="0.7")


def xsd_violation(root):
    component(root, "Plant").set("colour", "red")


def algebraic_loop(root):  # AttitudeController.e_phi feeds PositionController.psi_d, which feeds phi_d -> e_phi
    c = connection(root, "Reference.psi_d", "PositionController.psi_d")
    c.set("startElement", "AttitudeController")
    c.set("startConnector", "e_phi")


CASES = {
    "unknown component": (unknown_component, lambda r: connection(r, "Plnt.y", "PositionController.y"),
                          ["connection Plnt.y -> PositionController.y: no component named 'Plnt'",
                           'did you mean "Plant"?']),
    "unknown connector": (unknown_connector, lambda r: connection(r, "Plant.x", "PositionController.xx"),
                          ["component 'PositionController' has no connector 'xx'", 'did you mean "x"?']),
    "connector the FMU lacks": (connector_not_in_fmu, lambda r: connector(r, "Plant", "phidot"),
                                ["component 'Plant', connector 'phidot': QuadrotorPlant.fmu has no variable of that "
                                 'name (did you mean "phi_dot"']),
    "output to output": (output_to_output, lambda r: connection(r, "Plant.x", "Reference.x_d"),
                         ["connection Plant.x -> Reference.x_d: ends at Reference.x_d, which is an output, "
                          "not an input"]),
    "input to input": (input_to_input, lambda r: connection(r, "PositionController.x", "PositionController.y"),
                       ["connection PositionController.x -> PositionController.y: starts at PositionController.x, "
                        "which is an input, not an output"]),
    "Real to Integer": (real_to_integer, lambda r: connection(r, "Plant.z", "AttitudeController.derivative_mode"),
                        ["connection Plant.z -> AttitudeController.derivative_mode: type mismatch, Real to Integer"]),
    "connector type disagrees with the FMU": (
        declared_type_disagrees, lambda r: connector(r, "AttitudeController", "derivative_mode"),
        ["component 'AttitudeController', connector 'derivative_mode': type Real but the FMU variable is Integer"]),
    "unit mismatch": (unit_mismatch, lambda r: connection(r, "Plant.x", "AttitudeController.phi"),
                      ["connection Plant.x -> AttitudeController.phi: unit mismatch, 'm' to 'rad' "
                       "(different dimensions)"]),
    "missing FMU": (missing_fmu, lambda r: component(r, "Plant"),
                    ["component 'Plant':", "NoSuchPlant.fmu: FMU not found"]),
    "duplicate component": (duplicate_component, lambda r: list(r.iter(f"{SSD}Component"))[-1],
                            ["duplicate component name 'Plant'"]),
    "connection to a non-existent element": (
        connection_to_nowhere, lambda r: connection(r, "AttitudeController.u2", "Rotors.u2"),
        ["connection AttitudeController.u2 -> Rotors.u2: no component named 'Rotors'"]),
    "unknown component of a system parameter": (
        unknown_system_parameter, lambda r: next(r.iter(f"{SSV}Parameter")),
        ["system parameter 'Plnt.m': no component named 'Plnt'", 'did you mean "Plant"?']),
    "XSD violation": (xsd_violation, lambda r: component(r, "Plant"),
                      ["XSD SystemStructureDescription.xsd: Element 'ssd:Component', attribute 'colour': "
                       "The attribute 'colour' is not allowed."]),
    "algebraic loop": (algebraic_loop, None,
                       ["algebraic loop", "AttitudeController.e_phi", "PositionController.psi_d",
                        "PositionController.phi_d", "AttitudeController.phi_d"]),
}


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.replace(" ", "-"))
def test_bad_ssd_is_refused_with_file_element_and_line(built, tmp_path, capsys, monkeypatch, case):
    edit, element, fragments = CASES[case]
    path = edited_copy(tmp_path, edit)
    where = [f"{path}:{line_of(path, element)}: "] if element else [str(path)]
    box = Sandbox(tmp_path)
    checked = box.main("validate", str(path), capsys=capsys, monkeypatch=monkeypatch).refused(2, *where, *fragments)
    assert "1 problem\n" in checked.out, checked.out  # one clear message, not a cascade
    ran = box.run("run", str(path), "--stop-time", "0.01", "--out", "out", "--quiet")
    ran.refused(2, "quadcosim: error: ", *where, *fragments)
    assert ran.err.count("\n") == 1, ran.err  # a single line
    assert not box.out.exists()  # bad input: not even the output folder is made


def test_malformed_xml_names_the_line(built, tmp_path, capsys, monkeypatch):
    text = (REPO / "ssp" / "SystemStructure.ssd").read_text().replace(
        '<ssd:Connector name="u1" kind="output">', '<ssd:Connector name="u1" kind="output"', 1)
    path = tmp_path / "broken.ssd"
    path.write_text(text)
    line = text.splitlines().index('          <ssd:Connector name="u1" kind="output"') + 1
    box = Sandbox(tmp_path)
    box.main("validate", str(path), capsys=capsys, monkeypatch=monkeypatch).refused(
        2, f"{path}:", "malformed XML")
    ran = box.run("run", str(path), "--out", "out", "--quiet").refused(2, f"{path}:", "malformed XML")
    reported = int(re.search(re.escape(str(path)) + r":(\d+):", ran.err).group(1))
    assert line <= reported <= line + 2  # libxml2 notices the missing '>' at the next tag


@pytest.mark.parametrize("content", [b"", b"\x89PNG\r\n\x1a\n\x00\x00binary", b"<?xml version='1.0'?><a><b></a>"],
                         ids=["empty", "binary", "mismatched-tags"])
def test_files_that_are_not_xml_are_refused(tmp_path, capsys, monkeypatch, content):
    path = tmp_path / "system.ssd"
    path.write_bytes(content)
    Sandbox(tmp_path).main("validate", str(path), capsys=capsys, monkeypatch=monkeypatch).refused(
        2, f"{path}", "malformed XML")


def test_missing_system_file_and_archive_without_ssd(tmp_path, capsys, monkeypatch):
    box = Sandbox(tmp_path)
    box.main("run", str(tmp_path / "nope.ssd"), "--out", "out", capsys=capsys, monkeypatch=monkeypatch).refused(
        2, f"{tmp_path / 'nope.ssd'}: file not found")
    ssp = tmp_path / "empty.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("readme.txt", "no system here")
    box.main("validate", str(ssp), capsys=capsys, monkeypatch=monkeypatch).refused(
        2, f"{ssp}: archive has no SystemStructure.ssd at its root")


def test_unreadable_fmu_is_refused(built, tmp_path, capsys, monkeypatch):
    bad = tmp_path / "Plant.fmu"
    bad.write_text("this is not a zip archive")
    path = edited_copy(tmp_path, lambda r: component(r, "Plant").set("source", str(bad)))
    where = f"{path}:{line_of(path, lambda r: component(r, 'Plant'))}: component 'Plant': {bad}: not a readable zip"
    box = Sandbox(tmp_path)
    box.main("validate", str(path), capsys=capsys, monkeypatch=monkeypatch).refused(2, where)
    box.run("run", str(path), "--out", "out", "--quiet").refused(2, where)


def test_fmu_without_a_binary_for_this_platform_is_reported_by_validate(built, tmp_path, capsys, monkeypatch):
    stripped = tmp_path / "Plant.fmu"
    with zipfile.ZipFile(built / "fmus" / "QuadrotorPlant.fmu") as src, zipfile.ZipFile(stripped, "w") as dst:
        for info in src.infolist():
            if not info.filename.startswith("binaries/linux64/"):
                dst.writestr(info, src.read(info))
    path = edited_copy(tmp_path, lambda r: component(r, "Plant").set("source", str(stripped)))
    Sandbox(tmp_path).main("validate", str(path), capsys=capsys, monkeypatch=monkeypatch).refused(
        2, f"{stripped}: no binary for this platform (linux64): binaries/linux64/QuadrotorPlant.so is missing")


def _edited_ssv(tmp_path: Path, source: str, replacements: list[tuple[str, str]]) -> Path:
    text = (REPO / "ssp" / "parameters" / source).read_text()
    for old, new in replacements:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / source
    path.write_text(text)
    return path


def _with_ssv(tmp_path: Path, comp: str, ssv: Path) -> Path:
    return edited_copy(tmp_path, lambda r: component(r, comp).find(
        f"{SSD}ParameterBindings/{SSD}ParameterBinding").set("source", str(ssv)))


SSV_CASES = {
    "not an integer": ('<ssv:Integer value="1"/>', '<ssv:Integer value="1.5"/>',
                       "parameter 'derivative_mode' must be an integer (got '1.5')"),
    "not a number": ('<ssv:Real value="0.01" unit="rad/s"/>', '<ssv:Real value="wide" unit="rad/s"/>',
                     "parameter 'width' must be a number (got 'wide')"),
    "Real for an Integer": ('<ssv:Integer value="1"/>', '<ssv:Real value="1.0"/>',
                            "component 'AttitudeController', parameter 'derivative_mode': is Real in the parameter "
                            "set but Integer in the FMU"),
    "not an item": ('<ssv:Enumeration value="sat"/>', '<ssv:Enumeration value="sine"/>',
                    "component 'AttitudeController', parameter 'switching': 'sine' is not an item of "
                    "SwitchingFunction (sign = 0, sat = 1, quasi = 2, tanh = 3, erf = 4) (did you mean \"sign\"?)"),
    "Real for an Enumeration": ('<ssv:Enumeration value="sat"/>', '<ssv:Real value="1.0"/>',
                                "component 'AttitudeController', parameter 'switching': is Real in the parameter "
                                "set but Enumeration in the FMU"),
    "not a Boolean": ('<ssv:Boolean value="true"/>', '<ssv:Boolean value="yes"/>',
                      "parameter 'yaw_ff' must be true or false (got 'yes')"),
    "unknown name": ('name="Tc"', 'name="Tcc"', "component 'AttitudeController', parameter 'Tcc': "
                     'IsmcAttitudeController.fmu has no variable of that name (did you mean "Tc"?)'),
}


@pytest.mark.parametrize("case", SSV_CASES, ids=lambda c: c.replace(" ", "-"))
def test_ssv_value_of_the_wrong_type_names_the_ssv_file_and_line(built, tmp_path, capsys, monkeypatch, case):
    old, new, message = SSV_CASES[case]
    ssv = _edited_ssv(tmp_path, "AttitudeController.ssv", [(old, new)])
    lines = ssv.read_text().splitlines()
    line = next(i for i, text in enumerate(lines, 1) if new in text)
    line += "<ssv:Parameter " in lines[line - 1]  # messages name the line of the typed value
    path = _with_ssv(tmp_path, "AttitudeController", ssv)
    box = Sandbox(tmp_path)
    checked = box.main("validate", str(path), capsys=capsys, monkeypatch=monkeypatch)
    checked.refused(2, f"{ssv}:{line}: {message}", f"{path}: 1 problem\n")
    assert "XSD" not in checked.out  # the schema's version of the same complaint is left out
    box.run("run", str(path), "--out", "out", "--quiet").refused(2, f"{ssv}:{line}: {message}")


def test_a_parameter_set_with_the_plants_old_name_model_names_the_new_one(built, tmp_path, capsys, monkeypatch):
    # the plant's `model` became `dynamics` (OMSimulator drops path elements named `model`): an old .ssv
    ssv = _edited_ssv(tmp_path, "Plant.ssv", [('name="dynamics"', 'name="model"')])
    line = 1 + next(i for i, text in enumerate(ssv.read_text().splitlines(), 1) if 'name="model"' in text)
    path = _with_ssv(tmp_path, "Plant", ssv)
    Sandbox(tmp_path).main("validate", str(path), capsys=capsys, monkeypatch=monkeypatch).refused(
        2, f"{ssv}:{line}: component 'Plant', parameter 'model': QuadrotorPlant.fmu has no variable of that name "
           "(renamed: it is now 'dynamics')")


def test_missing_parameter_file(built, tmp_path, capsys, monkeypatch):
    path = _with_ssv(tmp_path, "Plant", tmp_path / "gone.ssv")
    Sandbox(tmp_path).main("validate", str(path), capsys=capsys, monkeypatch=monkeypatch).refused(
        2, f"{path}:", f"parameter file '{tmp_path / 'gone.ssv'}' not found")


def test_validate_lists_every_problem_of_a_file_at_once(built, tmp_path, capsys, monkeypatch):
    ssv = _edited_ssv(tmp_path, "AttitudeController.ssv", [('<ssv:Integer value="1"/>', '<ssv:Integer value="x"/>')])

    def many(root):
        unknown_component(root)
        output_to_output(root)
        unit_mismatch(root)
        duplicate_component(root)
        xsd_violation(root)
        component(root, "AttitudeController").find(f"{SSD}ParameterBindings/{SSD}ParameterBinding").set(
            "source", str(ssv))

    path = edited_copy(tmp_path, many)
    box = Sandbox(tmp_path)
    listed = box.main("validate", str(path), str(REPO / "ssp" / "PidAttitude.ssd"), capsys=capsys,
                      monkeypatch=monkeypatch)
    listed.refused(2, f"{path}: 6 problems", "no component named 'Plnt'", "which is an output, not an input",
                   "unit mismatch, 'm' to 'rad'", "duplicate component name 'Plant'", "attribute 'colour'",
                   "parameter 'derivative_mode' must be an integer (got 'x')",
                   f"{REPO / 'ssp' / 'PidAttitude.ssd'}: no problems found")
    assert len(re.findall(r"^  - ", listed.out, flags=re.M)) == 6
    ran = box.run("run", str(path), "--out", "out", "--quiet").refused(2, "quadcosim: error: ")
    assert "problems:" in ran.err and "no component named 'Plnt'" in ran.err
