"""The step plan's every type in both step loops (engine/plan.py, stepper.c): Integer, Enumeration (FMI 3.0's as
fmi3Int64), Boolean and String values, FMI 2.0 and 3.0 FMUs mixed, give the same rows in the C loop as in the
Python loop, row for row, and the values the test FMUs' schedule says; a fault in a typed call, a text that is not
UTF-8 and a saved state are handled alike by both."""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.engine.settings import RunSettings
from orchestrator.engine.simulation import Simulation
from orchestrator.engine.system import load_system
from orchestrator.errors import SimulationError

from .helpers import system_of
from .typed_fmu import build_typed_fmu

PERIOD = 0.01  # the Typed FMU's outputs change every 10 ms (k = floor(t / PERIOD))
#: every typed output of A reaches B (Typed, FMI 2.0), F2 (Feedthrough, FMI 2.0) and F3 (Feedthrough, FMI 3.0)
CONNECTIONS = [("A.label", "B.text"), ("A.count", "B.n"), ("A.odd", "B.flag"),
               ("A.label", "F3.String_input"), ("A.odd", "F3.Boolean_input"), ("A.count", "F3.Int32_input"),
               ("A.mode", "F2.Enumeration_input"), ("A.mode", "F3.Enumeration_input"), ("A.label", "F2.String_input"),
               ("V.x0", "F2.Float64_continuous_input"), ("F2.Float64_continuous_output", "F3.Float64_continuous_input")]


@pytest.fixture(scope="module")
def typed_fmu(tmp_path_factory):
    return build_typed_fmu(tmp_path_factory.mktemp("typed"))


@pytest.fixture(scope="module")
def typed_system(typed_fmu, reference_fmus, reference_fmus3, tmp_path_factory):
    """A and B (Typed), F2 and V (FMI 2.0 Feedthrough and VanDerPol), F3 (FMI 3.0 Feedthrough), 0.3 s at 1 ms."""
    components = {"A": typed_fmu, "B": typed_fmu, "V": reference_fmus["VanDerPol"], "F2": reference_fmus["Feedthrough"],
                  "F3": reference_fmus3["Feedthrough"]}
    return system_of(tmp_path_factory.mktemp("system") / "typed.ssd", components, CONNECTIONS, stop_time=0.3,
                     step=1e-3)


def run(ssd, *, native_loop: bool, algorithm: str = "ordered", parameters: dict | None = None, **settings):
    """One run's result, and whether the C loop ran it."""
    with load_system(ssd) as system:
        sim = Simulation(system, RunSettings(algorithm=algorithm, limits={}, **settings))
        sim.native_loop = native_loop
        try:
            result = sim.run(parameters, check=False)
            used = sim._native.get(algorithm == "jacobi") is not None
        finally:
            sim.close()
    return result, used


def identical(a, b) -> bool:
    return a.dtype == b.dtype and len(a) == len(b) and all(np.array_equal(a[n], b[n]) for n in a.dtype.names)


def counts(times: np.ndarray) -> np.ndarray:
    return np.floor(times / PERIOD + 1e-9).astype(int)


@pytest.mark.parametrize("algorithm", ["ordered", "jacobi"])
def test_every_type_runs_in_the_c_loop_as_in_the_python_loop_row_for_row(typed_system, algorithm):
    c_run, used = run(typed_system, native_loop=True, algorithm=algorithm)
    py_run, _ = run(typed_system, native_loop=False, algorithm=algorithm)
    assert used, "the C loop did not run (no compiler?)"
    assert c_run.status == py_run.status == "ok" and c_run.rows == py_run.rows == 301
    assert identical(c_run.values, py_run.values)
    r = c_run.values
    assert r["A.label"].dtype == object and r["A.count"].dtype == np.int32 and r["A.odd"].dtype == np.bool_
    k = counts(r["time"])
    assert np.array_equal(r["A.count"], k) and np.array_equal(r["A.mode"], k % 2 + 1)
    assert np.array_equal(r["A.odd"], k % 2 == 1)
    assert list(r["A.label"]) == [f"count {n}" for n in k]  # 31 different texts, each from its own row on
    if algorithm == "ordered":  # every FMU feeds through at once: the same instant everywhere
        for name in ("B.echo", "F2.String_output", "F3.String_output"):
            assert list(r[name]) == list(r["A.label"]), name
        for name in ("B.echo_count", "F3.Int32_output"):
            assert np.array_equal(r[name], k), name
        for name in ("B.echo_flag", "F3.Boolean_output"):  # an fmi3Boolean both ways
            assert np.array_equal(r[name], k % 2 == 1), name
        for name in ("F2.Enumeration_output", "F3.Enumeration_output"):  # F3's travels as fmi3Int64
            assert np.array_equal(r[name], k % 2 + 1), name
        assert np.array_equal(r["F3.Float64_continuous_output"], r["V.x0"])
    else:  # Jacobi: an input is the previous point's output
        assert list(r["B.echo"][2:]) == list(r["A.label"][1:-1])
        assert np.array_equal(r["B.echo_count"][2:], k[1:-1])


def test_keeping_some_columns_keeps_them_as_the_whole_run_has_them(typed_system):
    """keep=[names]: only those columns (every type, a String among them) and the time stay in memory."""
    whole, _ = run(typed_system, native_loop=True)
    chosen = ["A.label", "A.count", "A.odd", "V.x0", "F2.Enumeration_output"]
    with load_system(typed_system) as system:
        sim = Simulation(system, RunSettings(limits={}))
        try:
            part = sim.run(check=False, keep=chosen)
        finally:
            sim.close()
    assert sorted(part.values.dtype.names) == sorted(["time"] + chosen) and part.rows == whole.rows == 301
    for name in ["time"] + chosen:
        assert part.values[name].dtype == whole.values[name].dtype, name
        assert list(part.values[name]) == list(whole.values[name]), name


def test_texts_at_an_output_interval_are_the_python_loops(typed_system):
    c_run, used = run(typed_system, native_loop=True, output_interval=0.004)
    py_run, _ = run(typed_system, native_loop=False, output_interval=0.004)
    assert used and identical(c_run.values, py_run.values) and c_run.rows == 76
    r = c_run.values
    assert np.allclose(np.diff(r["time"]), 0.004)
    assert list(r["B.echo"]) == [f"count {n}" for n in counts(r["time"])]


@pytest.mark.parametrize("component, fault, call", [("A", 1, "fmi2GetInteger"), ("A", 2, "fmi2GetBoolean"),
                                                    ("A", 3, "fmi2GetString"), ("B", 4, "fmi2SetString"),
                                                    ("B", 5, "fmi2SetInteger")])
def test_a_fault_in_a_typed_call_is_the_python_loops(typed_system, component, fault, call):
    """The call fails when the outputs at t = 0.05 s are exchanged: the row at 0.049 s is the last (50 rows),
    with the same message in either loop."""
    parameters = {f"{component}.fault": fault, f"{component}.status": 3}
    c_run, used = run(typed_system, native_loop=True, parameters=parameters)
    py_run, _ = run(typed_system, native_loop=False, parameters=parameters)
    assert used
    assert isinstance(c_run.error, SimulationError) and str(c_run.error) == str(py_run.error)
    assert f"t = 0.05 s {component}: {call} returned Error" in str(c_run.error)
    assert c_run.rows == py_run.rows == 50 and identical(c_run.values, py_run.values)


def test_a_text_that_is_not_utf8_is_replaced_in_fmi2_and_refused_in_fmi3(typed_system, typed_fmu, tmp_path):
    """From t = 0.03 s A's label has a byte 0xFF: recorded with a replacement character from FMI 2.0 FMUs, passed
    on unchanged (B and F2 echo the same bytes), and an error of F3, whose FMI 3.0 strings must be UTF-8."""
    parameters = {"A.invalid_from": 3}
    c_run, used = run(typed_system, native_loop=True, parameters=parameters)
    py_run, _ = run(typed_system, native_loop=False, parameters=parameters)
    assert used and str(c_run.error) == str(py_run.error) and identical(c_run.values, py_run.values)
    assert "t = 0.03 s F3: fmi3GetString returned text that is not UTF-8" in str(c_run.error)
    assert c_run.rows == 30 and c_run.values["time"][-1] == pytest.approx(0.029)
    without_f3 = system_of(tmp_path / "ab.ssd", {"A": typed_fmu, "B": typed_fmu}, CONNECTIONS[:3], stop_time=0.05,
                           step=1e-3)
    c_run, _ = run(without_f3, native_loop=True, parameters=parameters)
    py_run, _ = run(without_f3, native_loop=False, parameters=parameters)
    assert c_run.status == "ok" and identical(c_run.values, py_run.values)
    labels = list(c_run.values["B.echo"])
    assert labels[29] == "count 2" and labels[30] == "count \ufffd 3" == c_run.values["A.label"][30]


@pytest.mark.parametrize("native_loop", [True, False], ids=["C loop", "Python loop"])
def test_a_run_with_texts_goes_on_from_its_saved_state(typed_fmu, tmp_path, native_loop):
    """Stopped at 0.155 s, saved, restored into a new Simulation and run to 0.3 s: the rows of the run that went
    on, texts included (the restored slots feed B's first exchange)."""
    ssd = system_of(tmp_path / "ab.ssd", {"A": typed_fmu, "B": typed_fmu}, CONNECTIONS[:3], stop_time=0.3, step=1e-3)
    with load_system(ssd) as system:
        whole = Simulation(system, RunSettings(limits={}))
        whole.native_loop = native_loop
        with whole:
            every = whole.run().values
        first = Simulation(system, RunSettings(stop_time=0.155, limits={}))
        first.native_loop = native_loop
        with first:
            first.run()
            saved = first.checkpoint()
        assert saved.outputs["B.echo"] == "count 15" and saved.outputs["A.count"] == 15.0
        rest = Simulation(system, RunSettings(limits={}))
        rest.native_loop = native_loop
        with rest:
            rest.restore(saved)
            tail = rest.run().values
    assert identical(tail, every[155:])
