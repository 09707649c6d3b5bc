"""FMI 3.0: the same blocks as FMI 3.0 FMUs (build/fmus3/), our master running them alone, in the Fig. 3 loop
and mixed with FMI 2.0 ones, the FMI 3.0 Reference FMUs, the features we refuse, FMU state, and a plain C
FMI 3.0 host without LD_PRELOAD.

Every equality is against an independent run: the FMI 2.0 FMU of the same block (in fmpy and in our master),
fmpy.simulate_fmu of a Reference FMU, this Python process for the C host.
"""

from __future__ import annotations

import hashlib
import re
import sys
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from lxml import etree

import orchestrator
from fmus.blocks import block_class
from fmus.fmi.build import FMI_HEADERS, _compile_launcher, build_fmu
from orchestrator import simulate
from orchestrator.engine.fmu import FmuInstance, FmuModel
from orchestrator.errors import SspError

from orchestrator.ssp.model import NS

from .conftest import FMU_NAMES, REPO
from .helpers import edited_copy, fmu_alone, system_of
from .test_hosts import C_HOST_CASES, assert_clean, host_environment, memcheck  # one table of C-host cases

SSD2 = REPO / "ssp" / "SystemStructure.ssd"
SSD3 = REPO / "ssp" / "SystemStructure-fmi3.ssd"


# ---- the FMUs -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", FMU_NAMES)
def test_each_fmi3_fmu_validates_and_declares_what_the_fmi2_one_does(fmu_paths, fmu3_paths, name):
    assert validate_fmu(str(fmu3_paths[name])) == []
    md2, md3 = read_model_description(fmu_paths[name]), read_model_description(fmu3_paths[name])
    assert md3.fmiVersion == "3.0" and md3.coSimulation.canGetAndSetFMUstate and md3.coSimulation.canSerializeFMUstate
    assert not md3.coSimulation.needsExecutionTool and md3.modelExchange is None
    (time,) = [v for v in md3.modelVariables if v.causality == "independent"]
    assert time.name == "time" and time.unit == "s"
    fmi3_name = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "Enumeration": "Enumeration"}
    v3 = {v.name: v for v in md3.modelVariables if v.causality != "independent"}
    assert list(v3) == [v.name for v in md2.modelVariables]  # the same declarations, the same value references
    for v in md2.modelVariables:
        w = v3[v.name]
        assert (w.valueReference, w.type, w.causality, w.variability, w.unit, w.start, w.description) == \
               (v.valueReference, fmi3_name[v.type], v.causality, v.variability, v.unit, v.start, v.description)
        if v.type == "Enumeration":  # the same type: its name and items
            items = [(i.name, i.value, i.description) for i in v.declaredType.items]
            assert w.declaredType.name == v.declaredType.name and items == [
                (i.name, i.value, i.description) for i in w.declaredType.items]
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md3.outputs}
    declared = {v.name: sorted(v.depends_on) for v in block_class(name).VARIABLES if v.causality == "output"}
    assert deps == declared
    with zipfile.ZipFile(fmu3_paths[name]) as zf:
        names = set(zf.namelist())
    assert f"binaries/x86_64-linux/{name}.so" in names and "binaries/x86_64-linux/libpythonfmu-export.so" in names


def test_fmi3_builds_are_byte_reproducible(tmp_path, fmu3_paths):
    _compile_launcher.cache_clear()  # compile the FMI 3.0 launcher again
    for name in ("QuadrotorPlant", "IsmcAttitudeController"):
        again = build_fmu(name, tmp_path, fmi_version=3)
        assert hashlib.sha256(again.read_bytes()).digest() == hashlib.sha256(fmu3_paths[name].read_bytes()).digest()


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmpy_simulate_of_each_fmi3_fmu_equals_its_fmi2_twin(fmu_paths, fmu3_paths, name):
    """`fmpy simulate` (the C host's start values, else the FMU's defaults), 1 s from a non-zero start (the
    start time reaches the block)."""
    options = dict(fmi_type="CoSimulation", start_time=0.5, stop_time=1.5, step_size=1e-3, output_interval=1e-3,
                   start_values=C_HOST_CASES[name][1])
    two, three = simulate_fmu(str(fmu_paths[name]), **options), simulate_fmu(str(fmu3_paths[name]), **options)
    assert two.dtype.names == three.dtype.names and len(three) == 1001
    for column in two.dtype.names:
        assert np.array_equal(two[column], three[column]), column
    assert any(np.any(two[c] != 0) for c in two.dtype.names[1:]), "every output is zero"


# ---- our master ---------------------------------------------------------------------------------------
def test_the_fmi3_loop_equals_the_fmi2_loop_in_every_state(built):
    two, three = simulate(SSD2, stop_time=2.0), simulate(SSD3, stop_time=2.0)
    assert two.values.dtype.names == three.values.dtype.names
    for column in two.values.dtype.names:  # to 1e-12; measured: bit for bit
        assert np.max(np.abs(two[column] - three[column])) <= 1e-12, column
    assert np.array_equal(two.values, three.values)
    assert three["Plant.z"][-1] > 0.4  # it climbed the helix


def test_a_mixed_system_fmi3_plant_and_fmi2_controllers_equals_the_fmi2_loop(built, tmp_path):
    def plant_fmi3(root):
        for comp in root.iter("{*}Component"):
            if comp.get("name") == "Plant":
                comp.set("source", str(built / "fmus3" / "QuadrotorPlant.fmu"))

    mixed = edited_copy(tmp_path, plant_fmi3, name="mixed.ssd")
    with orchestrator.load_system(mixed) as system:
        assert {c: m.fmi_version for c, m in system.models.items()} == {
            "Reference": 2, "PositionController": 2, "AttitudeController": 2, "Plant": 3}
    for algorithm in ("ordered", "jacobi"):
        two, mix = simulate(SSD2, stop_time=1.0, algorithm=algorithm), simulate(mixed, stop_time=1.0, algorithm=algorithm)
        for column in two.values.dtype.names:
            assert np.max(np.abs(two[column] - mix[column])) <= 1e-12, (algorithm, column)


def test_a_run_of_the_fmi3_loop_continued_from_its_saved_state_equals_the_run_that_went_on(built, tmp_path):
    state = tmp_path / "half.state"
    simulate(SSD3, stop_time=0.5, save_state=state)
    rest, whole = simulate(SSD3, stop_time=1.0, start_from=state), simulate(SSD3, stop_time=1.0)
    assert np.array_equal(rest.values, whole.values[500:])  # every FMU's FMI 3.0 state, bit for bit


def test_an_fmi3_state_of_another_fmu_is_refused_and_a_restored_one_replays(fmu3_paths, tmp_path):
    plant = FmuModel.load(fmu3_paths["QuadrotorPlant"], tmp_path / "p")
    pd = FmuModel.load(fmu3_paths["PdPositionController"], tmp_path / "c")
    u2 = plant.variables["u2"]
    with fmu_alone(plant, "a") as a, fmu_alone(pd, "b") as b:
        a.set_value(u2, 1e-3)
        for k in range(50):
            a.check(a.do_step_fn(a.c, k * 1e-3, 1e-3, 1), "fmi3DoStep")
        saved = a.save_state(0.05)
        assert saved.startswith(b"quadcosim-fmu-state 1 " + plant.md.guid.encode() + b"\n")

        def run_on() -> list[float]:
            for k in range(50, 100):
                a.check(a.do_step_fn(a.c, k * 1e-3, 1e-3, 1), "fmi3DoStep")
            return [a.get_value(plant.variables[n]) for n in ("phi", "p", "u1_realised")] + a.fmu.getFloat64([59])

        first = run_on()
        a.restore_state(saved, 0.05)
        assert run_on() == first  # bit for bit
        with pytest.raises(Exception, match="restoring the FMU state returned Error") as error:
            b.restore_state(saved, 0.05)
        assert "the state was saved by another FMU (instantiation token" in str(error.value)


# ---- third-party FMI 3.0 FMUs ------------------------------------------------------------------------
ALONE = {"BouncingBall": (3.0, 1e-2), "Dahlquist": (10.0, 0.1), "VanDerPol": (5.0, 1e-2), "Stair": (10.0, 0.2),
         "Resource": (1.0, 0.1), "Feedthrough": (2.0, 0.1)}
CARRIED = ("Float64", "Int32", "Enumeration", "Boolean", "String")


@pytest.mark.parametrize("name", ALONE)
def test_each_fmi3_reference_fmu_alone_equals_fmpy(reference_fmus3, tmp_path, name):
    stop, h = ALONE[name]
    fmu = reference_fmus3[name]
    ours = simulate(system_of(tmp_path / f"{name}.ssd", {name: fmu}, stop_time=stop, step=h), limits={})
    theirs = simulate_fmu(str(fmu), stop_time=stop, step_size=h, output_interval=h, fmi_type="CoSimulation")
    assert ours.status == "ok" and len(ours["time"]) == len(theirs) > 5
    assert np.array_equal(ours["time"], theirs["time"])
    md = read_model_description(str(fmu))
    carried = {v.name for v in md.modelVariables if v.causality == "output" and v.type in CARRIED}
    md_types = {v.name: v.type for v in md.modelVariables}
    for column in theirs.dtype.names[1:]:  # every output fmpy records that our master carries, bit for bit
        if column in carried:  # an Enumeration in the master's int32 (fmpy: int64, as fmi3GetInt64 returns it)
            expected = np.dtype(np.int32) if md_types[column] == "Enumeration" else theirs[column].dtype
            assert ours[f"{name}.{column}"].dtype == expected, column
            assert np.array_equal(ours[f"{name}.{column}"], theirs[column]), column
        else:  # an FMI 3.0 type our master does not carry (Float32, Int8, ..., UInt64): not recorded
            assert f"{name}.{column}" not in ours.values.dtype.names
    if name == "Stair":  # it asks to end the simulation (terminateSimulation) at 9 s, as fmpy stops it too
        assert ours.settings["terminated_by"] == {"component": "Stair", "time": 9.0}
    if name == "Feedthrough":
        assert {c.split(".", 1)[1] for c in ours.values.dtype.names[1:]} == carried


def test_fmi3_and_fmi2_reference_fmus_connect_through_every_carried_type(reference_fmus, reference_fmus3, tmp_path):
    """FMI 3.0 Feedthrough -> FMI 2.0 Feedthrough -> FMI 3.0 Feedthrough: Float64/Real, Int32/Integer, Boolean,
    String arrive unchanged at the end of the chain."""
    start = {"Float64_continuous_input": 1.5, "Int32_input": 7, "Boolean_input": True, "String_input": "a text"}
    names = {"Float64_continuous": "Float64_continuous", "Int32": "Int32", "Boolean": "Boolean", "String": "String"}
    chain = [(f"A.{t}_output", f"B.{names[t]}_input") for t in names] + \
            [(f"B.{t}_output", f"C.{t}_input") for t in names]
    ssd = system_of(tmp_path / "chain.ssd", {"A": reference_fmus3["Feedthrough"], "B": reference_fmus["Feedthrough"],
                                              "C": reference_fmus3["Feedthrough"]}, chain,
                    {f"A.{k}": v for k, v in start.items()}, stop_time=0.3, step=0.1)
    assert orchestrator.validate(ssd) == []
    r = simulate(ssd, limits={})
    assert list(r["C.Float64_continuous_output"]) == [1.5] * 4 and list(r["C.Int32_output"]) == [7] * 4
    assert list(r["C.Boolean_output"]) == [True] * 4 and list(r["C.String_output"]) == ["a text"] * 4


def _edited_fmu(source: Path, target: Path, edit) -> Path:
    """A copy of `source` with its modelDescription.xml changed by edit(root)."""
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                root = etree.fromstring(data)
                edit(root)
                data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
            zout.writestr(info, data)
    return target


def _drop_co_simulation(root):
    root.remove(root.find("CoSimulation"))


def _co_simulation_like_scheduled_execution(root):
    se = root.find("ScheduledExecution")
    root.insert(list(root).index(se), etree.Element("CoSimulation", dict(se.attrib)))


@pytest.mark.parametrize("case, source, edit, message", [
    ("model exchange only", "BouncingBall", _drop_co_simulation,
     "the FMU does not support co-simulation (it has model exchange only, which our master does not run)"),
    ("scheduled execution only", "Clocks", None,
     "the FMU does not support co-simulation (it has scheduled execution only, which our master does not run)"),
    ("clocks", "Clocks", _co_simulation_like_scheduled_execution,
     "FMI 3.0 clocks are not supported by our master (clocks and clocked variables: inClock1"),
    ("arrays", "StateSpace", None, "FMI 3.0 arrays are not supported by our master (array variables: A, B, C"),
], ids=["model exchange only", "scheduled execution only", "clocks", "arrays"])
def test_fmi3_features_our_master_does_not_run_are_refused_by_name(reference_fmus3, tmp_path, case, source, edit,
                                                                  message):
    fmu = reference_fmus3[source]
    if edit is not None:
        fmu = _edited_fmu(fmu, tmp_path / f"{source}.fmu", edit)
    with pytest.raises(SspError) as error:
        FmuModel.load(fmu, tmp_path / "x")
    assert message in str(error.value), str(error.value)
    problems = orchestrator.validate(system_of(tmp_path / "one.ssd", {"F": fmu}))
    assert any(message in p for p in problems), problems


def test_an_fmi3_type_our_master_does_not_carry_is_refused_where_it_is_used(reference_fmus3, tmp_path):
    fmu = reference_fmus3["Feedthrough"]
    ssd = system_of(tmp_path / "f.ssd", {"F": fmu})
    with pytest.raises(orchestrator.InputError, match="Float32_continuous_input is an FMI 3.0 Float32, which our "
                                                      "master does not carry"):
        simulate(ssd, parameters={"F.Float32_continuous_input": 1.0})
    root = etree.parse(str(ssd)).getroot()
    connectors = next(root.iter(f"{{{NS['ssd']}}}Connectors"))
    extra = etree.SubElement(connectors, f"{{{NS['ssd']}}}Connector", name="UInt64_output", kind="output")
    etree.SubElement(extra, f"{{{NS['ssc']}}}Integer")
    edited = tmp_path / "uint64.ssd"
    etree.ElementTree(root).write(str(edited))
    problems = orchestrator.validate(edited)
    assert any("UInt64_output is an FMI 3.0 UInt64, which our master does not carry (it carries Float64, Int32, "
               "Enumeration, Boolean and String)" in p for p in problems), problems


# ---- a plain C FMI 3.0 host, and the exit -----------------------------------------------------------
@pytest.fixture(scope="session")
def fmi3_host(tmp_path_factory) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc, "a C compiler (cc) is needed for these tests: apt-get install gcc"
    out = tmp_path_factory.mktemp("fmi3-host") / "fmi3_host"
    subprocess.run([cc, "-std=c11", "-O1", "-I", str(FMI_HEADERS), "-o", str(out), str(REPO / "tests" / "fmi3_host.c"),
                    "-ldl"], check=True, capture_output=True, text=True)
    return out


def _host_argv(host: Path, directory: Path, output: str, steps: int, start: dict[str, float]) -> list[str]:
    md = read_model_description(str(directory))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    binary = directory / "binaries" / "x86_64-linux" / f"{md.coSimulation.modelIdentifier}.so"
    return [str(host), str(binary), md.guid, str(directory / "resources") + "/", str(vrs[output]), str(steps),
            "0.001", *(f"{vrs[k]}={v!r}" for k, v in start.items())]


@pytest.mark.parametrize("name", FMU_NAMES)
def test_a_plain_c_fmi3_host_runs_every_fmi3_fmu_as_this_process_does(fmi3_host, fmu3_paths, name, tmp_path):
    directory = tmp_path / name
    with zipfile.ZipFile(fmu3_paths[name]) as zf:
        zf.extractall(directory)
    output, start = C_HOST_CASES[name]
    done = subprocess.run(_host_argv(fmi3_host, directory, output, 300, start), capture_output=True, text=True,
                          env=host_environment(), timeout=300)
    assert done.returncode == 0, done.stderr
    model = FmuModel.load(fmu3_paths[name], tmp_path / "python")
    with fmu_alone(model, "python-host", start) as inst:
        for k in range(300):
            inst.check(inst.do_step_fn(inst.c, k * 1e-3, 1e-3, 1), "fmi3DoStep", k * 1e-3)
        ours = inst.get_value(model.variables[output])
    assert float(done.stdout) == ours and abs(ours) > 1e-9  # bit for bit, and it moved


@pytest.mark.slow
def test_the_fmi3_hosts_are_valgrind_clean_at_exit(fmi3_host, fmu3_paths, tmp_path, built):
    """fmpy simulate of an FMI 3.0 FMU and the plain C host: no invalid access at exit (pythonfmu3's PyState
    is released by the launcher, as pythonfmu 0.7's is)."""
    fmpy = Path(sys.executable).with_name("fmpy")
    report, _ = memcheck([str(fmpy), "simulate", str(fmu3_paths["ReferenceTrajectory"]), "--stop-time", "0.02",
                          "--output-file", str(tmp_path / "out.csv")], tmp_path / "fmpy.log")
    assert_clean(report)
    assert (tmp_path / "out.csv").stat().st_size > 0
    directory = tmp_path / "plant"
    with zipfile.ZipFile(fmu3_paths["QuadrotorPlant"]) as zf:
        zf.extractall(directory)
    report, out = memcheck(_host_argv(fmi3_host, directory, "phi", 10, {"u2": 1e-3}), tmp_path / "c.log")
    assert_clean(report)
    assert float(out) > 0.0


def test_the_fmi3_launcher_refuses_what_the_fmu_lacks_without_ending_the_host(fmu3_paths, tmp_path):
    """pythonfmu3 throws a C++ exception through C for these (the host would end); the launcher logs and
    returns fmi3Error."""
    from fmpy.fmi1 import FMICallException

    model = FmuModel.load(fmu3_paths["PdPositionController"], tmp_path / "x")
    inst = FmuInstance(model, "lacks")
    try:
        with pytest.raises(FMICallException):
            inst.fmu.getFloat32([0])
        with pytest.raises(FMICallException):
            inst.fmu.enterEventMode()
        assert "fmi3GetFloat32: this FMU has no Float32 variables" in inst.last_messages()
        assert "fmi3EnterEventMode: this FMU has no event mode" in inst.last_messages()
    finally:
        inst.free()


# ---- other tools -------------------------------------------------------------------------------------
def test_the_fmi3_container_fmu_equals_our_jacobi_run(built):
    """fmu-manipulation-toolbox's FMI 3.0 container around the FMI 3.0 FMUs (`quadcosim build --container`),
    run by fmpy as a single-FMU importer would, equals our Jacobi run of the FMI 2.0 loop bit for bit."""
    container = built / "QuadrotorClosedLoop3.fmu"
    assert validate_fmu(str(container)) == []
    md = read_model_description(str(container))
    assert md.fmiVersion == "3.0" and {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs
                                       }["Plant.x"] == []  # the plant's outputs depend on no container input
    ours = simulate(SSD2, stop_time=1.0, algorithm="jacobi")
    theirs = simulate_fmu(str(container), stop_time=1.0, step_size=1e-3, output_interval=1e-3, fmi_type="CoSimulation")
    assert len(theirs) == len(ours["time"])
    for column in ours.values.dtype.names[1:]:
        assert np.array_equal(theirs[column], ours[column]), column


def test_a_block_that_declares_a_variable_named_time_is_refused_for_fmi3():
    from fmus.fmi.build import check_declarations
    from fmus.fmi.slave import Block
    from fmus.fmi.variables import output

    class Clocked(Block):
        """A block whose output is named like FMI 3.0's independent variable."""

        VARIABLES = (output("time", "s", "the block's own time"),)

    check_declarations(Clocked, 2)  # fine in FMI 2.0
    with pytest.raises(ValueError, match="a variable may not be named 'time' \\(FMI 3.0's independent variable\\)"):
        check_declarations(Clocked, 3)


@pytest.mark.parametrize("name", [*FMU_NAMES, "QuadrotorClosedLoop3"])
def test_fmutool_check_passes_on_every_fmi3_fmu_we_build(built, name):
    """fmu-manipulation-toolbox's checker (FMI 3.0 XSD and semantic rules), an independent reader."""
    path = built / f"{name}.fmu" if name == "QuadrotorClosedLoop3" else built / "fmus3" / f"{name}.fmu"
    done = subprocess.run([str(Path(sys.executable).with_name("fmutool")), "-input", str(path), "-check"],
                          capture_output=True, text=True, timeout=300)
    log = done.stdout + done.stderr
    assert done.returncode == 0, log
    assert "compliant with FMI-3.0" in log and "No semantic error against the FMI-3 standard" in log, log


_FMI3_LOADED = """
# a plain fmpy script: two FMI 3.0 instances, one left alive at exit
import sys, tempfile
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave
keep = []
for i, path in enumerate(sys.argv[1:] * 2):
    md = read_model_description(path)
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(path, unzipdir=tempfile.mkdtemp(dir={tmp!r})),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"i{{i}}")
    fmu.instantiate()
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    for k in range(5):
        fmu.doStep(k * 1e-3, 1e-3)
    keep.append(fmu)
keep[0].terminate()
keep[0].freeInstance()
print(len(keep), "instances")
"""


@pytest.mark.slow
def test_pythonfmu3s_own_binary_has_the_exit_fault_and_the_launcher_does_not(fmu3_paths, tmp_path):
    """The control for FMI 3.0: with pythonfmu3's library itself as the FMU's binary, valgrind shows its library
    destructor reading the freed PyState at exit (pythonfmu 0.7's fault); through the launcher: no error."""
    raw = tmp_path / "ReferenceTrajectory.fmu"
    with zipfile.ZipFile(fmu3_paths["ReferenceTrajectory"]) as zin, zipfile.ZipFile(raw, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "binaries/x86_64-linux/ReferenceTrajectory.so":
                data = zin.read("binaries/x86_64-linux/libpythonfmu-export.so")
            zout.writestr(info, data)
    script = tmp_path / "fmi3_loaded.py"
    script.write_text(_FMI3_LOADED.format(tmp=str(tmp_path)))
    report, out = memcheck([sys.executable, str(script), str(raw)], tmp_path / "raw.log")
    assert "2 instances" in out
    assert re.search(r"Invalid read of size \d+\n==\d+==\s+at 0x[0-9A-F]+: finalizePythonInterpreter", report), \
        report[-3000:]
    report, out = memcheck([sys.executable, str(script), str(fmu3_paths["ReferenceTrajectory"])], tmp_path / "ok.log")
    assert "2 instances" in out
    assert_clean(report)
