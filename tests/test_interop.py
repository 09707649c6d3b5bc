"""Our .ssp and FMUs in tools that no one here wrote: libcosim, fmpy's SSP runner, the container FMU, fmutool.

Tolerances (measured figures in docs/interop.md, from benchmarks/interop_agreement.py):
* libcosim vs `--algorithm jacobi`: bit-identical until the first communication time whose value differs
  in the last bit (libcosim counts integer nanoseconds, we compute t0 + k h); after it, every output
  within 1e-9 and the position within 1e-12 m over 10 s (measured 2e-11 and 1e-14).
* the container FMU vs `--algorithm jacobi`: within 1e-12 (measured: bit-identical).
* fmpy's SSP runner vs `--algorithm jacobi` started as fmpy starts (every connector 0.0): every output
  within 1e-9, the position within 1e-10 m (measured 3e-11 and 1e-12; fmpy adds up its time).
* any Jacobi engine vs our default ordered run: the one-step delay, a few millimetres (measured 4.3 mm
  over 10 s); bound 1 cm, and each controller output is its law applied to the previous row.
"""

from __future__ import annotations

import fcntl
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

import orchestrator

from orchestrator.adapters.container import build_container
from orchestrator.engine.recorder import read_results
from orchestrator.ssp.writer import pack

from .conftest import REPO, run_cli
from .helpers import SSD, edited_copy, simulate, simulate_zero_start
from .test_orchestrator import _pd

SSP = REPO / "build" / "quadrotor.ssp"
CONTAINER = REPO / "build" / "QuadrotorClosedLoop.fmu"
STOP = 10.0
H = 1e-3
G = 9.81
POSITION = ("Plant.x", "Plant.y", "Plant.z")


def _tool(name: str) -> Path:
    """A console script of the venv the tests run in (a tool that is not installed fails the test)."""
    exe = Path(sys.executable).with_name(name)
    assert exe.exists(), f"{name} is not installed: pip install -e '.[test]' installs it"
    return exe


def _engine_run(engine: str, out: Path, *extra: str) -> dict[str, np.ndarray]:
    done = run_cli("run", str(SSP), "--engine", engine, "--stop-time", str(STOP), "--out", str(out),
                   "--no-plots", "--quiet", *extra)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Traceback" not in done.stderr
    return read_results(out / "results.csv")


@pytest.fixture(scope="session")
def shared(worker_id, tmp_path_factory):
    """Runs computed once per test session, whatever the number of xdist workers (xdist's own recipe:
    a file lock in the directory the workers share)."""
    base = tmp_path_factory.getbasetemp()
    base = (base.parent if worker_id != "master" else base) / "interop-runs"
    base.mkdir(exist_ok=True)

    def get(name: str, compute) -> dict[str, np.ndarray]:
        with open(base / f"{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            data = base / f"{name}.npz"
            if not data.exists():
                np.savez(data, **compute(base / name))
            with np.load(data) as stored:
                return {key: stored[key] for key in stored.files}

    return get


@pytest.fixture(scope="session")
def ordered(built, shared):
    return shared("ordered", lambda _: simulate(SSP, stop_time=STOP))


@pytest.fixture(scope="session")
def jacobi(built, shared):
    return shared("jacobi", lambda _: simulate(SSP, stop_time=STOP, algorithm="jacobi"))


@pytest.fixture(scope="session")
def libcosim(built, shared):
    return shared("libcosim", lambda out: _engine_run("libcosim", out))


@pytest.fixture(scope="session")
def fmpy_ssp(built, shared):
    return shared("fmpy_ssp", lambda out: _engine_run("fmpy-ssp", out))


def _max_diff(a: dict, b: dict, names=None, rows=slice(None)) -> tuple[float, str]:
    names = names or [n for n in a if n != "time"]
    worst = max(names, key=lambda n: float(np.max(np.abs(a[n][rows] - b[n][rows]))))
    return float(np.max(np.abs(a[worst][rows] - b[worst][rows]))), worst


def _tracking_rms(r: dict) -> float:
    err = np.sqrt(sum((r[f"Plant.{a}"] - r[f"Reference.{a}_d"]) ** 2 for a in "xyz"))
    return float(np.sqrt(np.mean(err**2)))


# ---- libcosim ------------------------------------------------------------------------------------------
def test_libcosim_runs_the_ssp_for_10_s_with_our_results_layout(libcosim, jacobi, tmp_path):
    assert list(libcosim) == list(jacobi)  # "time", then the same Component.variable columns in the same order
    assert len(libcosim["time"]) == int(STOP / H) + 1
    assert libcosim["time"][-1] == pytest.approx(STOP, abs=1e-12)
    assert np.allclose(np.diff(libcosim["time"]), H, rtol=0, atol=1e-12)  # libcosim read the file's step


def test_libcosim_equals_our_jacobi_run_to_the_last_bit_of_the_time_stamps(libcosim, jacobi):
    differs = np.flatnonzero(libcosim["time"] != jacobi["time"])
    assert differs.size, "the time stamps were expected to differ somewhere in the last bit"
    first = int(differs[0])
    assert np.max(np.abs(libcosim["time"] - jacobi["time"])) < 1e-14
    # initialization and every step before the first differing time stamp: bit-identical
    assert first > 1 and _max_diff(libcosim, jacobi, rows=slice(0, first))[0] == 0.0
    every, worst = _max_diff(libcosim, jacobi)
    assert every <= 1e-9, worst
    assert _max_diff(libcosim, jacobi, POSITION)[0] <= 1e-12


def test_libcosim_differs_from_our_default_run_by_the_one_step_delay(libcosim, jacobi, ordered):
    for k in (1, 500, 5000, 9999):  # libcosim's PD acts on the previous point's plant and reference
        assert libcosim["PositionController.u1"][k] == pytest.approx(_pd(libcosim, k - 1), abs=1e-12)
    position = _max_diff(libcosim, ordered, POSITION)[0]
    assert 1e-6 < position < 1e-2
    # it flies the helix; the delay costs tracking (10 s: 2.7 mm RMS against 0.5 mm without the delay)
    assert _tracking_rms(ordered) < _tracking_rms(libcosim) < 3e-3
    assert _tracking_rms(libcosim) == pytest.approx(_tracking_rms(jacobi), abs=1e-12)


# ---- fmpy's SSP runner ---------------------------------------------------------------------------------
def test_fmpy_ssp_equals_our_jacobi_run_started_as_fmpy_starts(fmpy_ssp, shared):
    zero = shared("zero_start", lambda _: simulate_zero_start(SSP, stop_time=STOP))
    assert list(fmpy_ssp) == list(zero)
    assert len(fmpy_ssp["time"]) == int(STOP / H)  # no row at t = 0: fmpy records after each step
    assert fmpy_ssp["time"][0] == pytest.approx(H, abs=1e-15)
    assert np.max(np.abs(fmpy_ssp["time"] - zero["time"])) < 1e-12
    every, worst = _max_diff(fmpy_ssp, zero)
    assert every <= 1e-9, worst
    assert _max_diff(fmpy_ssp, zero, POSITION)[0] <= 1e-10


def test_fmpy_ssp_first_step_is_a_free_fall_then_the_loop_flies_the_helix(fmpy_ssp, jacobi, ordered):
    z, vz = fmpy_ssp["Plant.z"], fmpy_ssp["Plant.vz"]
    # every connector starts at 0.0: the plant gets u1 = 0 for one step (RK4 is exact for a constant g) ...
    assert z[0] == pytest.approx(-0.5 * G * H**2, abs=1e-15) and vz[0] == pytest.approx(-G * H, abs=1e-15)
    assert fmpy_ssp["Plant.u1_realised"][0] == 0.0
    # ... then the hover thrust the PD computed from the zero connectors: no acceleration for one more step
    assert vz[1] == pytest.approx(-G * H, abs=1e-9) and z[1] == pytest.approx(-1.5 * G * H**2, abs=1e-12)
    # the start costs millimetres in height, then the same loop as ours: Jacobi law on the previous row
    for k in (2, 500, 5000, 9998):
        assert fmpy_ssp["PositionController.u1"][k] == pytest.approx(_pd(fmpy_ssp, k - 1), abs=1e-12)
    rows = {n: v[1:] for n, v in jacobi.items()}  # our rows at the same times (t = h, 2h, ...)
    dz = np.abs(fmpy_ssp["Plant.z"] - rows["Plant.z"])
    assert 1e-4 < dz.max() < 1e-2 and dz[-1] < 0.5 * dz.max()  # a transient that decays
    assert _max_diff(fmpy_ssp, rows, ("Plant.x", "Plant.y"))[0] < 1e-4
    assert _max_diff(fmpy_ssp, {n: v[1:] for n, v in ordered.items()}, POSITION)[0] < 1e-2
    assert _tracking_rms(fmpy_ssp) < 4e-3


def _heavy_ssp(tmp_path: Path) -> Path:
    """A packed copy of the default system whose Plant.ssv says m = 0.78 kg (the controllers still assume 0.65)."""
    ssv = etree.parse(str(REPO / "ssp" / "parameters" / "Plant.ssv"))
    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    ssv.find(".//ssv:Parameter[@name='m']/ssv:Real", ns).set("value", "0.78")
    heavy = tmp_path / "HeavyPlant.ssv"
    ssv.write(str(heavy), xml_declaration=True, encoding="UTF-8")

    def edit(root):
        for comp in root.iter(f"{SSD}Component"):
            if comp.get("name") == "Plant":
                comp.find(f"{SSD}ParameterBindings/{SSD}ParameterBinding").set("source", str(heavy))

    return pack(edited_copy(tmp_path, edit), tmp_path / "heavy.ssp")


def test_both_engines_apply_the_parameter_bindings_and_overrides(built, tmp_path):
    T = 1.0
    heavy = _heavy_ssp(tmp_path)
    ours = simulate(heavy, stop_time=T, algorithm="jacobi")
    default = simulate(SSP, stop_time=T, algorithm="jacobi")
    assert np.max(np.abs(ours["Plant.z"] - default["Plant.z"])) > 0.05  # the heavier plant sags

    orchestrator.simulate(heavy, engine="libcosim", output=tmp_path / "lc.csv", stop_time=T)  # libcosim reads the .ssv itself
    assert _max_diff(read_results(tmp_path / "lc.csv"), ours)[0] <= 1e-9

    orchestrator.simulate(heavy, engine="fmpy-ssp", output=tmp_path / "fs.csv", stop_time=T)  # we pass the .ssv values to fmpy
    assert _max_diff(read_results(tmp_path / "fs.csv"), simulate_zero_start(heavy, stop_time=T))[0] <= 1e-9

    # fmpy's runner on its own ignores the bindings: it flies the FMUs' default (0.65 kg) plant
    from fmpy.ssp.simulation import simulate_ssp

    raw = simulate_ssp(str(heavy), stop_time=T - H / 2, step_size=H)
    zero_default = simulate_zero_start(SSP, stop_time=T)
    assert np.max(np.abs(raw["Plant.z"] - zero_default["Plant.z"])) <= 1e-10

    # --set overrides reach both engines, after the .ssv values
    overrides = {"Plant.m": 0.70, "AttitudeController.width": 0.05}
    ours = simulate(SSP, stop_time=T, algorithm="jacobi", parameters=overrides)
    orchestrator.simulate(SSP, engine="libcosim", output=tmp_path / "lc_set.csv", stop_time=T, parameters=overrides)
    assert _max_diff(read_results(tmp_path / "lc_set.csv"), ours)[0] <= 1e-9
    orchestrator.simulate(SSP, engine="fmpy-ssp", output=tmp_path / "fs_set.csv", stop_time=T, parameters=overrides)
    zero = simulate_zero_start(SSP, stop_time=T, parameters=overrides)
    assert _max_diff(read_results(tmp_path / "fs_set.csv"), zero)[0] <= 1e-9


@pytest.mark.parametrize("engine", ["libcosim", "fmpy-ssp"])
def test_a_flight_out_of_its_limits_stops_with_the_rows_so_far_on_disk(built, tmp_path, engine):
    done = run_cli("run", str(SSP), "--engine", engine, "--stop-time", "3", "--out", str(tmp_path), "--no-plots",
                   "--quiet", "--limit", "Plant.z=-1:0.5")
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr
    assert "Plant.z" in done.stderr and "left its limits" in done.stderr and engine in done.stderr
    rows = read_results(tmp_path / "results.csv")
    # the helix climbs past 0.5 m: every row before the last is inside, the last one (the faulty row, written
    # as our master writes it) is the first outside
    assert len(rows["time"]) > 100 and np.all(rows["Plant.z"][:-1] <= 0.5) and rows["Plant.z"][-1] > 0.5
    assert f"{len(rows['time'])} rows computed so far" in done.stderr


@pytest.mark.parametrize("engine", ["libcosim", "fmpy-ssp"])
def test_an_fmu_that_refuses_a_step_ends_the_run_with_one_message(built, tmp_path, engine):
    # a negative boundary-layer width: the ISMC logs it and refuses its first step (discard), the engine stops
    done = run_cli("run", str(SSP), "--engine", engine, "--width", "-1", "--stop-time", "1", "--out",
                   str(tmp_path), "--no-plots", "--quiet")
    assert done.returncode == 1, done.stderr
    message = done.stderr.strip().splitlines()[-1]
    assert message.startswith(f"quadcosim: error: {engine}: ") and "Traceback" not in done.stderr
    assert ("AttitudeController" in message) if engine == "libcosim" else ("fmi2DoStep" in message)
    lines = (tmp_path / "results.csv").read_text().splitlines()
    assert lines[0].startswith('"time",')
    assert [float(line.split(",")[0]) for line in lines[1:]] == ([0.0] if engine == "libcosim" else [])
    # libcosim's initial row is kept; fmpy's runner returns nothing from a failed run


def test_other_engines_refuse_what_they_cannot_run_as_written(built, tmp_path):
    done = run_cli("run", str(SSP), "--engine", "libcosim", "--stop-time", "1.0005", "--out", str(tmp_path))
    assert done.returncode == 2 and "whole number of 0.001 s steps" in done.stderr, done.stderr
    # libcosim leaves FMI 2.0 Enumerations out of its model: a switching function other than the FMU's start is
    # refused before it runs, not silently flown with sat
    done = run_cli("run", str(SSP), "--engine", "libcosim", "--switching", "tanh", "--stop-time", "0.1", "--out",
                   str(tmp_path / "tanh"))
    assert done.returncode == 2 and ("libcosim does not see FMI Enumeration variables (it leaves them out of the "
                                     "model), so AttitudeController.switching = tanh from the run's values (--set) "
                                     "would not be applied (it would run with the FMU's sat)") in done.stderr, done.stderr
    assert not (tmp_path / "tanh" / "results.csv").exists()

    def offset(root):  # a LinearTransformation that fmpy's runner would silently drop
        for c in root.iter(f"{SSD}Connection"):
            if c.get("endElement") == "Plant" and c.get("endConnector") == "u1":
                etree.SubElement(c, "{http://ssp-standard.org/SSP1/SystemStructureCommon}LinearTransformation",
                                 factor="1.0", offset="0.1")

    scaled = pack(edited_copy(tmp_path, offset), tmp_path / "scaled.ssp")
    done = run_cli("run", str(scaled), "--engine", "fmpy-ssp", "--stop-time", "1", "--out", str(tmp_path))
    assert done.returncode == 2, done.stderr
    assert "LinearTransformation" in done.stderr and "PositionController.u1 -> Plant.u1" in done.stderr
    assert "Traceback" not in done.stderr


# ---- the container FMU ----------------------------------------------------------------------------------
def test_container_fmu_validates_and_fmpy_simulate_flies_the_helix(built, jacobi, tmp_path):
    done = subprocess.run([str(_tool("fmpy")), "validate", str(CONTAINER)], capture_output=True, text=True)
    assert done.returncode == 0 and "No problems found" in done.stdout, done.stdout + done.stderr
    out = tmp_path / "closed_loop.csv"
    done = subprocess.run([str(_tool("fmpy")), "simulate", str(CONTAINER), "--stop-time", str(STOP),
                           "--output-file", str(out)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    from fmpy.util import read_csv

    result = read_csv(str(out))
    r = {name: result[name] for name in result.dtype.names}
    assert r["time"][-1] == pytest.approx(STOP)
    # fmpy samples every 16 ms here (it keeps at most ~1000 points); inside, the container steps 1 ms
    k = np.rint(r["time"] / H).astype(int)
    assert np.allclose(jacobi["time"][k], r["time"], rtol=0, atol=1e-9)
    every, worst = _max_diff(r, {n: v[k] for n, v in jacobi.items()}, [n for n in r if n in jacobi and n != "time"])
    assert every <= 1e-12, worst
    assert _tracking_rms(r) < 3e-3  # the helix, with the Jacobi delay (2.7 mm RMS over 10 s)


def test_container_fmu_exposes_parameters_disturbances_and_units(built):
    from fmpy import read_model_description, simulate_fmu

    md = read_model_description(str(CONTAINER))
    by_name = {v.name: v for v in md.modelVariables}
    assert by_name["Plant.x"].causality == "output" and by_name["Plant.x"].unit == "m"
    assert by_name["Plant.m"].causality == "parameter" and float(by_name["Plant.m"].start) == 0.65
    assert by_name["Plant.Fx"].causality == "input" and by_name["Plant.Fx"].unit == "N"
    assert not md.coSimulation.needsExecutionTool  # the inner FMUs bring their Python runtime up themselves
    # no output feeds through from a container input (the plant integrates its disturbances)
    assert all(u.dependencies == [] for u in md.outputs)

    switching = by_name["AttitudeController.switching"]  # exposed as the inner FMU's Enumeration, items and all
    assert switching.type == "Enumeration" and switching.declaredType.name == "SwitchingFunction"
    assert [i.name for i in switching.declaredType.items] == ["sign", "sat", "quasi", "tanh", "erf"]
    values = {"Plant.m": 0.70, "Plant.Fx": 0.2, "AttitudeController.width": 0.05, "AttitudeController.switching": 0}
    result = simulate_fmu(str(CONTAINER), stop_time=1.0, output_interval=H, start_values=values)
    ours = simulate(SSP, stop_time=1.0, algorithm="jacobi", parameters=values)
    assert _max_diff({n: result[n] for n in result.dtype.names}, ours, list(POSITION) + ["Plant.phi"])[0] <= 1e-12
    assert ours["Plant.x"][-1] - simulate(SSP, stop_time=1.0, algorithm="jacobi")["Plant.x"][-1] > 1e-3
    sat = simulate(SSP, stop_time=1.0, algorithm="jacobi", parameters={**values, "AttitudeController.switching": 1})
    assert np.max(np.abs(ours["AttitudeController.u2"] - sat["AttitudeController.u2"])) > 1e-3  # sign chatters


def test_the_container_takes_a_third_party_fmus_units_from_its_own_unit_definitions(reference_fmus, tmp_path):
    """A unit no block of ours defines (degC, an offset unit) reaches the container as the inner FMU defines it."""
    from fmpy import read_model_description

    from .helpers import system_of

    with zipfile.ZipFile(reference_fmus["Dahlquist"]) as zf:
        files = {info.filename: zf.read(info) for info in zf.infolist() if not info.is_dir()}
    md = etree.fromstring(files["modelDescription.xml"])
    units = etree.Element("UnitDefinitions")
    etree.SubElement(etree.SubElement(units, "Unit", name="degC"), "BaseUnit", K="1", offset="273.15")
    md.find("CoSimulation").addnext(units)
    md.find("ModelVariables/ScalarVariable[@name='x']/Real").set("unit", "degC")
    files["modelDescription.xml"] = etree.tostring(md, xml_declaration=True, encoding="UTF-8")
    fmu = tmp_path / "Dahlquist.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        for name, data in files.items():
            zf.writestr(name, data)
    ssp = pack(system_of(tmp_path / "celsius.ssd", {"D": fmu}), tmp_path / "celsius.ssp")
    container = read_model_description(str(build_container(ssp, tmp_path / "Celsius.fmu")))
    assert {v.name: v.unit for v in container.modelVariables}["D.x"] == "degC"
    (unit,) = [u for u in container.unitDefinitions if u.name == "degC"]
    assert (unit.baseUnit.K, unit.baseUnit.offset, unit.baseUnit.s) == (1, 273.15, 0)


def test_container_build_is_byte_reproducible(built, tmp_path):
    again = build_container(SSP, tmp_path / "QuadrotorClosedLoop.fmu")  # the fixture built the first one
    assert again.read_bytes() == CONTAINER.read_bytes()


# ---- an independent FMU checker ------------------------------------------------------------------------
def _fmutool_check(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(_tool("fmutool")), "-input", str(path), "-check"], capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("name", ["QuadrotorPlant", "IsmcAttitudeController", "PdPositionController",
                                  "ReferenceTrajectory", "PidAttitudeController", "QuadrotorClosedLoop"])
def test_fmutool_check_passes_on_every_fmu_we_build(built, name):
    path = CONTAINER if name == "QuadrotorClosedLoop" else built / "fmus" / f"{name}.fmu"
    done = _fmutool_check(path)
    log = done.stdout + done.stderr
    assert done.returncode == 0, log
    assert "compliant with FMI-2.0" in log and "No semantic error" in log, log


def test_fmutool_check_catches_a_broken_model_description(built, tmp_path):
    """The checker is not a rubber stamp: an output left out of ModelStructure fails it."""
    source = built / "fmus" / "QuadrotorPlant.fmu"
    broken = tmp_path / "QuadrotorPlant.fmu"
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(broken, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                root = etree.fromstring(data)
                outputs = root.find("ModelStructure/Outputs")
                outputs.remove(outputs[0])
                data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
            zout.writestr(info, data)
    done = _fmutool_check(broken)
    assert done.returncode == 7, done.stdout + done.stderr
    assert "not listed in" in done.stdout + done.stderr


def test_metrics_of_an_engine_run_are_those_of_its_results(built, tmp_path):
    """`quadcosim run --engine` computes the same metrics from its results.csv as from ours."""
    from orchestrator.studies.metrics import loop_metrics

    done = run_cli("run", str(SSP), "--engine", "libcosim", "--stop-time", "1", "--out", str(tmp_path), "--quiet")
    assert done.returncode == 0, done.stderr
    assert "engine libcosim" in done.stdout and "--algorithm jacobi" in done.stdout
    written = json.loads((tmp_path / "metrics.json").read_text())
    assert written == json.loads(json.dumps(loop_metrics(read_results(tmp_path / "results.csv")).as_row()))
    assert (tmp_path / "tracking_3d.png").stat().st_size > 0
    header = (tmp_path / "results.csv").read_text().splitlines()[0]
    assert header.startswith('"time","Reference.x_d",')
