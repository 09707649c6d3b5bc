"""The two speed paths of issue 15: the master's C step loop (orchestrator/engine/native.py, stepper.c) and the
launcher's lean call path into the blocks (fmus/fmi/launcher/launcher.c). Each must give exactly what the path it
replaces gives: the same rows bit for bit, the same faults at the same time with the same rows kept, the same
messages."""

from __future__ import annotations

import os

import numpy as np
import pytest

from orchestrator.engine import ccompile, native
from orchestrator.engine.settings import RunSettings
from orchestrator.engine.simulation import Simulation
from orchestrator.engine.system import load_system
from orchestrator.errors import SimulationError

from .conftest import REPO

SYSTEMS = {"default": REPO / "ssp" / "SystemStructure.ssd", "realistic": REPO / "ssp" / "Realistic.ssd",
           "fmi3": REPO / "ssp" / "SystemStructure-fmi3.ssd"}


def run(ssd, *, native_loop: bool = True, lean: bool = True, stop: float = 1.0, algorithm: str = "ordered",
        parameters: dict | None = None, runs: int = 1):
    """The results of `runs` runs of one Simulation (later runs reset the instances), and whether the C loop ran."""
    previous = os.environ.get("QUADCOSIM_LEAN_CALLS")
    os.environ["QUADCOSIM_LEAN_CALLS"] = "1" if lean else "0"
    try:
        with load_system(ssd) as system:
            sim = Simulation(system, RunSettings(stop_time=stop, algorithm=algorithm))
            sim.native_loop = native_loop
            sim.instantiate()
            try:
                results = [sim.run(parameters, check=False) for _ in range(runs)]
                used = sim._native.get(algorithm == "jacobi") is not None
            finally:
                sim.close()
    finally:
        if previous is None:
            os.environ.pop("QUADCOSIM_LEAN_CALLS", None)
        else:
            os.environ["QUADCOSIM_LEAN_CALLS"] = previous
    return results, used


def identical(a, b) -> bool:
    return a.dtype == b.dtype and len(a) == len(b) and all(np.array_equal(a[n], b[n]) for n in a.dtype.names)


@pytest.mark.parametrize("system", SYSTEMS)
@pytest.mark.parametrize("algorithm", ["ordered", "jacobi"])
def test_the_c_step_loop_gives_the_python_loops_rows_bit_for_bit(built, system, algorithm):
    (c_run,), used = run(SYSTEMS[system], algorithm=algorithm)
    (py_run,), _ = run(SYSTEMS[system], native_loop=False, algorithm=algorithm)
    assert used, "the C loop did not run (no compiler?)"
    assert c_run.status == py_run.status == "ok" and c_run.rows == py_run.rows == 1001
    assert identical(c_run.values, py_run.values)
    assert c_run.values["time"][-1] == 1.0  # the grid t0 + k h reaches the stop time exactly


def test_a_final_shorter_step_and_an_output_interval_stay_the_pythons(built):
    """1.0025 s at 1 ms: 1002 full steps in C, the last 0.5 ms in Python."""
    (c_run,), used = run(SYSTEMS["default"], stop=1.0025)
    (py_run,), _ = run(SYSTEMS["default"], native_loop=False, stop=1.0025)
    assert used and identical(c_run.values, py_run.values) and c_run.values["time"][-1] == 1.0025


def test_the_lean_calls_give_pythonfmus_rows_bit_for_bit_also_after_a_reset(built):
    """Two runs of one Simulation: the second resets every instance (pythonfmu makes new Python objects, which the
    launcher claims again); a parameter changed for it must take effect, through either path."""
    change = {"PositionController.kP_x": 3.0}
    lean, _ = run(SYSTEMS["realistic"], runs=2, parameters=None)
    pythonfmu, _ = run(SYSTEMS["realistic"], runs=2, lean=False)
    assert identical(lean[0].values, pythonfmu[0].values) and identical(lean[1].values, pythonfmu[1].values)
    assert identical(lean[0].values, lean[1].values)  # the reset run starts from the same state
    changed, _ = run(SYSTEMS["default"], parameters=change)
    changed_pf, _ = run(SYSTEMS["default"], parameters=change, lean=False)
    plain, _ = run(SYSTEMS["default"])
    assert identical(changed[0].values, changed_pf[0].values)
    assert not np.array_equal(changed[0].values["Plant.x"], plain[0].values["Plant.x"])


def test_an_exception_in_a_lean_call_is_a_logged_error_not_fatal(built):
    """get_real of a value reference that is not a Real raises TypeError in the block: through the lean path the
    host gets fmi2Error and the block's words (pythonfmu would return fmi2Fatal); the instance goes on."""
    import ctypes

    with load_system(SYSTEMS["default"]) as system:
        sim = Simulation(system, RunSettings(stop_time=0.1))
        sim.instantiate()
        try:
            inst = sim.instances["Plant"]
            model = system.models["Plant"]
            integer = next(v for v in model.variables.values() if v.type == "Integer")
            vr, out = (ctypes.c_uint * 1)(integer.vr), (ctypes.c_double * 1)()
            status = inst.get_real_fn(inst.c, ctypes.addressof(vr), 1, ctypes.addressof(out))
            assert status == 3
            assert any(f"value reference {integer.vr} is not a Real variable" in text and "get_real raised TypeError" in text
                       for _, text in inst.messages)
            real = next(v for v in model.variables.values() if v.type == "Real" and v.causality == "output")
            vr[0] = real.vr
            assert inst.get_real_fn(inst.c, ctypes.addressof(vr), 1, ctypes.addressof(out)) == 0
        finally:
            sim.close()


@pytest.mark.parametrize("fault, status", [(1, 2), (1, 3), (1, 4), (6, 2), (6, 3), (6, 4)],
                         ids=["doStep-Discard", "doStep-Error", "doStep-Fatal", "getReal-Discard", "getReal-Error",
                              "getReal-Fatal"])
def test_a_fault_in_the_c_loop_is_the_python_loops(faulty_system, fault, status):  # noqa: F811
    """A doStep fault at t = 0.05 s: the row at its start is the last (51 rows); a getReal fault when the outputs at
    t = 0.05 s are read: the row at 0.049 s is the last (50 rows). Same message, same rows, either loop."""
    parameters = {"Faulty.fault": fault, "Faulty.status": status}
    (c_run,), used = run(faulty_system, stop=0.1, parameters=parameters)
    (py_run,), _ = run(faulty_system, stop=0.1, parameters=parameters, native_loop=False)
    assert used
    assert isinstance(c_run.error, SimulationError) and str(c_run.error) == str(py_run.error)
    call = "fmi2DoStep" if fault == 1 else "fmi2GetReal"
    assert f"t = 0.05 s Faulty: {call} returned {['Discard', 'Error', 'Fatal'][status - 2]}" in str(c_run.error)
    assert c_run.rows == py_run.rows == (51 if fault == 1 else 50) and identical(c_run.values, py_run.values)


def test_without_a_compiler_the_python_loop_runs_and_the_cache_is_left_clean(built, monkeypatch, tmp_path):
    monkeypatch.setattr(native, "_library", None)  # restored afterwards: the next test has the compiled loop
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setattr(ccompile, "cache_folder", lambda: tmp_path / "cache")
    (result,), used = run(SYSTEMS["default"], stop=0.2)
    assert not used and result.status == "ok" and result.rows == 201
    assert [p for p in (tmp_path / "cache").rglob("*") if p.is_file()] == []  # no half-built library


def test_the_loop_is_compiled_once_into_the_cache(built, monkeypatch, tmp_path):
    monkeypatch.setattr(native, "_library", None)
    monkeypatch.setattr(ccompile, "cache_folder", lambda: tmp_path / "cache")
    (result,), used = run(SYSTEMS["default"], stop=0.2)
    built_files = sorted(p.relative_to(tmp_path) for p in (tmp_path / "cache").rglob("*") if p.is_file())
    assert used and len(built_files) == 1 and built_files[0].name == "stepper.so"
    monkeypatch.setattr(native, "_library", None)
    mtime = (tmp_path / built_files[0]).stat().st_mtime_ns
    (again,), used = run(SYSTEMS["default"], stop=0.2)
    assert used and (tmp_path / built_files[0]).stat().st_mtime_ns == mtime  # found, not compiled again
    assert identical(result.values, again.values)


def test_switched_off_by_the_environment(built, monkeypatch):
    monkeypatch.setenv(native.VARIABLE, "0")
    (result,), used = run(SYSTEMS["default"], stop=0.2)
    assert not used and result.status == "ok"
