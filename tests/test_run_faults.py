"""Faults during a run: an FMU returning Discard, Error or Fatal from doStep or initialisation, NaN or Inf
on an output, a diverging flight, a position bound, Ctrl-C. The run stops with a message naming the
component, variable and simulation time, results.csv keeps every row up to the fault, the exit code is
not zero, and the master calls nothing FMI 2.0 forbids after the failure (the test FMU aborts if it does).
"""

from __future__ import annotations

import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

from .conftest import REPO
from .helpers import Sandbox, snapshot

DEFAULT = REPO / "ssp" / "SystemStructure.ssd"


def results(box: Sandbox) -> np.ndarray | list:
    """results.csv as a user's tool (fmpy) reads it, [] when only the header is there; every line must
    have every column."""
    csv = box.out / "results.csv"
    lines = csv.read_text().splitlines()
    header = lines[0].split(",")
    assert header[0] == '"time"' and len(header) > 30
    assert all(len(line.split(",")) == len(header) for line in lines), "a truncated line in results.csv"
    return read_csv(str(csv)) if len(lines) > 1 else []  # fmpy's reader needs one row


def assert_every_row_before(data, t_fault: float, faulty) -> None:
    """Every row before t_fault is there, none after it; a row at t_fault only if it shows the fault
    (`faulty(last_row)`), which a master may write as the evidence."""
    times = np.asarray(data["time"]) if len(data) else np.empty(0)
    before = times[times < t_fault - 1e-9]
    assert np.allclose(before, np.arange(len(before)) * 1e-3) and len(before) == round(t_fault / 1e-3)
    extra = times[times >= t_fault - 1e-9]
    assert len(extra) <= 1 and (len(extra) == 0 or extra[0] == pytest.approx(t_fault, abs=1e-9))
    if len(extra):
        assert faulty(data[-1]), data[-1]


FAULTS = {  # Faulty's parameters -> (the message, the fault time, what the row at the fault time shows)
    "doStep Discard": ({"fault": 1, "status": 2}, "t = 0.05 s Faulty: fmi2DoStep returned Discard", 0.05),
    "doStep Error": ({"fault": 1, "status": 3}, "t = 0.05 s Faulty: fmi2DoStep returned Error", 0.05),
    "doStep Fatal": ({"fault": 1, "status": 4}, "t = 0.05 s Faulty: fmi2DoStep returned Fatal", 0.05),
    "enterInitializationMode Error": ({"fault": 2, "status": 3},
                                      "t = 0 s Faulty: fmi2EnterInitializationMode returned Error", 0.0),
    "exitInitializationMode Discard": ({"fault": 3, "status": 2},
                                       "t = 0 s Faulty: fmi2ExitInitializationMode returned Discard", 0.0),
    "exitInitializationMode Fatal": ({"fault": 3, "status": 4},
                                     "t = 0 s Faulty: fmi2ExitInitializationMode returned Fatal", 0.0),
    "NaN output": ({"fault": 4}, "t = 0.05 s Faulty.y: is nan (not finite)", 0.05),
    "Inf output": ({"fault": 5}, "t = 0.05 s Faulty.y: is inf (not finite)", 0.05),
}


@pytest.mark.parametrize("case", FAULTS, ids=lambda c: c.replace(" ", "-"))
def test_an_fmu_fault_stops_the_run_and_keeps_the_rows_before_it(faulty_system, tmp_path, case):
    parameters, message, t_fault = FAULTS[case]
    box = Sandbox(tmp_path)
    sets = [a for name, value in parameters.items() for a in ("--set", f"Faulty.{name}={value}")]
    done = box.run("run", str(faulty_system), "--stop-time", "0.1", "--out", "out", "--quiet", "--no-plots", *sets)
    data = results(box)
    done.refused(1, f"quadcosim: error: {message}", f"the {len(data)} rows computed so far are in out/results.csv")
    if "Faulty:" in message:  # the FMU's own words reach the user
        assert f"(FMU says: injected fault in {message.split(': ')[1].split()[0]}" in done.err
    if "fmi2DoStep" in message:  # the row at the start of the failed step is a good one, and it is kept
        assert len(data) == 51 and data["time"][-1] == pytest.approx(t_fault)
        t_fault += 1e-3  # the first point that was not reached
    if "Initialization" in message:
        assert len(data) == 0  # nothing was computed
    assert_every_row_before(data, t_fault, faulty=lambda row: not math.isfinite(row["Faulty.y"]))
    good = data[data["time"] < t_fault - 1e-9] if len(data) else []
    assert len(good) == 0 or np.allclose(good["Faulty.y"], good["time"])


def test_an_errors_fmu_says_part_carries_no_ok_level_lines(faulty_system, tmp_path):
    """The FMU logs a debug line per doStep at OK status: the error names only what it said at Warning or worse,
    and the debug lines stay in the run's fmu.log."""
    box = Sandbox(tmp_path)
    done = box.run("run", str(faulty_system), "--stop-time", "0.1", "--out", "out", "--quiet", "--no-plots",
                   "--set", "Faulty.fault=1")
    done.refused(1, "Faulty: fmi2DoStep returned Error (FMU says: injected fault in fmi2DoStep at t = 0.05 s)")
    assert "fmi2DoStep from t =" not in done.err
    assert "DEBUG Faulty [logEvents] OK: fmi2DoStep from t = 0.049 s" in (box.out / "fmu.log").read_text()


def test_save_state_with_an_fmu_that_cannot_save_its_state_is_refused_before_the_run(faulty_system, tmp_path):
    box = Sandbox(tmp_path)
    done = box.run("run", str(faulty_system), "--stop-time", "20", "--out", "out", "--quiet", "--no-plots",
                   "--save-state", "out/state.json")
    done.refused(2, "--save-state: Faulty (Faulty.fmu) cannot save its state",
                 "does not declare canGetAndSetFMUstate and canSerializeFMUstate")
    assert not box.out.exists()  # nothing ran, nothing was written


def test_the_same_system_runs_when_nothing_fails(faulty_system, tmp_path):
    box = Sandbox(tmp_path)
    box.run("run", str(faulty_system), "--stop-time", "0.1", "--out", "out", "--quiet", "--no-plots").refused(0)
    data = results(box)
    assert len(data) == 101 and data["time"][-1] == pytest.approx(0.1)


def test_a_python_exception_in_an_fmu_names_the_component_and_the_cause(built, tmp_path):
    """A block cannot report an error from initialisation through pythonfmu (only fmi2Fatal, which leaves the
    interpreter inconsistent), so it logs the refused parameter and refuses the first doStep."""
    box = Sandbox(tmp_path)
    done = box.run("run", str(DEFAULT), "--width", "-1", "--stop-time", "0.1", "--out", "out", "--quiet",
                   "--no-plots")
    done.refused(1, "t = 0 s AttitudeController: fmi2DoStep returned Discard",
                 "the boundary-layer width must be > 0 (got -1.0)", "the 1 rows computed so far")
    assert done.err.count("\n") == 1  # the FMU's multi-line text is folded into the one message


def _fault_time(message: str) -> float:
    return float(re.search(r"t = ([0-9.e+-]+) s", message).group(1))


def test_a_diverging_flight_stops_when_the_tilt_passes_90_degrees(built, tmp_path):
    box = Sandbox(tmp_path)
    done = box.run("run", str(DEFAULT), "--set", "AttitudeController.k1_phi=-5", "--stop-time", "6", "--out", "out",
                   "--quiet", "--no-plots")
    done.refused(1, "Plant.phi: left its limits [-1.5708, 1.5708] rad with", "(diverging flight; see --limit)")
    degrees = float(re.search(r"rad = (-?[0-9.]+) deg", done.err).group(1))
    assert abs(degrees) > 90.0
    data = results(box)
    t_fault = _fault_time(done.err)
    assert 0.5 < t_fault < 6.0
    assert_every_row_before(data, t_fault, faulty=lambda row: abs(row["Plant.phi"]) > math.pi / 2)
    before = data[data["time"] < t_fault - 1e-9]
    assert np.max(np.abs(before["Plant.phi"])) <= math.pi / 2
    assert np.max(np.abs(before["Plant.phi"])) > math.radians(60)  # it was on its way out


def test_a_position_bound_from_the_command_line_stops_the_run(built, tmp_path):
    box = Sandbox(tmp_path)
    done = box.run("run", str(DEFAULT), "--limit", "Plant.x=-0.5:0.5", "--stop-time", "5", "--out", "out", "--quiet",
                   "--no-plots")
    done.refused(1, "Plant.x: left its limits [-0.5, 0.5] m with 0.5")
    data = results(box)
    t_fault = _fault_time(done.err)
    assert_every_row_before(data, t_fault, faulty=lambda row: abs(row["Plant.x"]) > 0.5)
    before = data[data["time"] < t_fault - 1e-9]
    assert np.max(np.abs(before["Plant.x"])) <= 0.5 < float(re.search(r"with ([0-9.]+) m", done.err).group(1))


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=["Ctrl-C", "SIGTERM"])
def test_ctrl_c_leaves_a_valid_results_csv_complete_so_far(built, tmp_path, stop):
    """Ctrl-C, and SIGTERM as a scheduler or `timeout` sends it, stop the run at a communication point."""
    box = Sandbox(tmp_path)
    exe = Path(sys.executable).with_name("quadcosim")
    csv = box.out / "results.csv"
    before = snapshot(box.root)
    process = subprocess.Popen([str(exe), "run", str(DEFAULT), "--stop-time", "30", "--out", "out", "--no-plots"],
                               cwd=box.cwd, env=box.env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not (csv.exists() and csv.stat().st_size > 100_000):  # rows are on disk: the loop is running
            assert process.poll() is None and time.monotonic() < deadline, process.communicate()
            time.sleep(0.05)
        process.send_signal(stop)
        out, err = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, err[-2000:]
    assert "Traceback" not in err and "internal error" not in err
    stopped = re.search(r"quadcosim: interrupted at t = ([0-9.]+) s; the (\d+) rows computed so far are in "
                        r"out/results.csv", err)
    assert stopped, err[-2000:]
    data = results(box)
    assert len(data) == int(stopped.group(2)) > 100
    assert data["time"][-1] == pytest.approx(float(stopped.group(1)), abs=1e-9)
    assert data["time"][-1] < 30.0
    assert np.allclose(data["time"], np.arange(len(data)) * 1e-3)  # no gap, no repeated row
    assert all(np.all(np.isfinite(data[name])) for name in data.dtype.names)
    written = [p for p, stamp in snapshot(box.root).items() if before.get(p) != stamp]
    assert [p for p in written if not p.startswith("cwd/out/")] == []
    assert list(box.tmp.iterdir()) == []  # the run's work folder is removed


def test_after_an_error_a_reset_runs_again_and_after_fatal_it_is_refused(faulty_system):
    """fmi2Reset is the way back from Error (the strict test FMU aborts on anything else); not from Fatal."""
    from orchestrator.errors import SimulationError
    from orchestrator.engine.settings import RunSettings
    from orchestrator.engine.simulation import Simulation
    from orchestrator.engine.system import load_system as load

    for status, name in ((3, "Error"), (4, "Fatal")):
        with load(faulty_system) as bound:
            sim = Simulation(bound, RunSettings(stop_time=0.1, overrides={"Faulty.fault": 1, "Faulty.status": status}))
            times: list[float] = []
            try:
                sim.instantiate()
                with pytest.raises(SimulationError, match=f"t = 0.05 s Faulty: fmi2DoStep returned {name}"):
                    sim.run(on_row=lambda t, row, times=times: times.append(t))
                assert times[-1] == pytest.approx(0.05)
                if status == 3:
                    sim.reset()
                    times.clear()
                    with pytest.raises(SimulationError, match="t = 0.05 s Faulty: fmi2DoStep returned Error"):
                        sim.run(on_row=lambda t, row, times=times: times.append(t))
                    assert len(times) == 51  # the same run again, from the start
                else:
                    with pytest.raises(SimulationError, match="Faulty.fmu returned Fatal before: it cannot be reset"):
                        sim.reset()
            finally:
                sim.close()


def test_a_python_exception_left_by_an_fmi_call_stops_the_run_naming_the_component_and_time():
    """pythonfmu binaries are called holding the GIL, so a Python exception an FMU leaves set (e.g. a
    block whose get_real returns None: PyFloat_AsDouble sets TypeError) is raised at that call. It stops
    the run like an Error status, naming the component, the call and the time, and keeps the rows."""
    from orchestrator.errors import SimulationError
    from orchestrator.engine.settings import RunSettings
    from orchestrator.engine.simulation import Simulation
    from orchestrator.engine.system import load_system as load

    with load(DEFAULT) as bound:
        sim = Simulation(bound, RunSettings(stop_time=0.1))
        try:
            sim.instantiate()
            plant = sim.instances["Plant"]
            real_get = plant.get_real_fn
            calls = [0]

            def get_real_that_fails_at_step_30(c, vrs, n, buf):
                calls[0] += 1
                if calls[0] > 30:  # one get in initialization, then one after each step: fails at t = 0.03 s
                    raise TypeError("must be real number, not NoneType")
                return real_get(c, vrs, n, buf)

            plant.get_real_fn = get_real_that_fails_at_step_30
            sim._compile()  # the plan takes the instances' call entries when it is laid out
            times: list[float] = []
            with pytest.raises(SimulationError) as caught:
                sim.run(on_row=lambda t, row, times=times: times.append(t))
            assert re.fullmatch(r"t = 0\.03 s Plant: fmi2GetReal left a Python exception: TypeError: must be real "
                                r"number, not NoneType", str(caught.value)), str(caught.value)
            assert caught.value.component == "Plant" and caught.value.time == pytest.approx(0.03)
            assert len(times) == 30 and times[-1] == pytest.approx(0.029)  # every row before the failed exchange
            assert plant.worst_status == 3  # as after an Error: no further call but fmi2FreeInstance
        finally:
            sim.close()
