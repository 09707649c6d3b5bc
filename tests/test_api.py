"""The Python API (orchestrator.simulate & co.): what a notebook user types, checked against the numbers."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.util import read_csv, write_csv

import orchestrator
from orchestrator import DivergedError, Simulation, load_system, simulate

from .conftest import REPO

DEFAULT = REPO / "ssp" / "SystemStructure.ssd"


def test_simulate_returns_fmpys_structured_array_with_status_settings_and_metrics(built, tmp_path):
    r = simulate(DEFAULT, stop_time=1.0)
    assert r.status == "ok" and r.error is None and r.rows == 1001
    assert r.values.dtype.names[0] == "time" and "Plant.x" in r.values.dtype.names
    assert np.array_equal(r["time"], np.arange(1001) * 1e-3)
    assert r.settings["stop_time"] == 1.0 and r.settings["step"] == 1e-3 and r.algorithm == "ordered"
    assert r.metrics().rmse_x_m == pytest.approx(np.sqrt(np.mean((r["Plant.x"] - r["Reference.x_d"]) ** 2)))
    write_csv(str(tmp_path / "r.csv"), r.values)  # fmpy's own writer and reader take it as it is
    back = read_csv(str(tmp_path / "r.csv"))
    assert np.allclose(back["Plant.phi"], r["Plant.phi"], rtol=1e-12, atol=0)
    from fmpy.util import create_plotly_figure  # what fmpy.util.plot_result draws

    figure = create_plotly_figure(r.values, names=["Plant.x", "Plant.phi"])
    assert len(figure.data) == 2


def test_a_diverging_run_returns_or_raises_with_every_row_before_the_fault(built):
    unstable = {"PositionController.kP_z": -4.0}  # positive feedback in z
    r = simulate(DEFAULT, stop_time=3.0, parameters=unstable, limits={"Plant.z": (-0.01, 0.01)}, check=False)
    assert r.status == "diverged" and isinstance(r.error, DivergedError)
    assert (r.error.component, r.error.variable) == ("Plant", "z") and r.error.time == r["time"][-1]
    assert np.all(np.abs(r["Plant.z"][:-1]) <= 0.01) and abs(r["Plant.z"][-1]) > 0.01
    with pytest.raises(DivergedError) as raised:
        simulate(DEFAULT, stop_time=3.0, parameters=unstable, limits={"Plant.z": (-0.01, 0.01)})
    assert np.array_equal(raised.value.result["Plant.z"], r["Plant.z"])  # the same rows, carried by the error


def test_switching_functions_by_name_and_runs_on_kept_instances_are_bit_identical(built):
    with load_system(DEFAULT) as system, Simulation(system, stop_time=0.5) as sim:
        first = sim.run({"AttitudeController.switching": "sign"})
        other = sim.run({"AttitudeController.switching": "sat"})
        again = sim.run({"AttitudeController.switching": "sign"})
        instances = dict(sim.instances)
        sim.run()
        assert sim.instances == instances  # the same FMU instances, reset between runs
    assert np.array_equal(first.values, again.values)
    assert not np.array_equal(first["AttitudeController.u2"], other["AttitudeController.u2"])
    fresh = simulate(DEFAULT, stop_time=0.5, parameters={"AttitudeController.switching": 0})  # sign's item value
    assert np.array_equal(fresh.values, first.values)


def test_validate_and_bad_input(built, tmp_path):
    assert orchestrator.validate() == [] == orchestrator.validate(DEFAULT)
    problems = orchestrator.validate(tmp_path / "missing.ssd")
    assert len(problems) == 1 and "file not found" in problems[0]
    with pytest.raises(orchestrator.InputError, match=r"'sine' is not an item of SwitchingFunction \(sign = 0, sat = 1, "
                       r"quasi = 2, tanh = 3, erf = 4\) \(did you mean \"sign\"\?\)"):
        simulate(DEFAULT, stop_time=0.1, parameters={"AttitudeController.switching": "sine"})
    with pytest.raises(orchestrator.InputError, match="did you mean"):
        simulate(DEFAULT, stop_time=0.1, parameters={"Plant.Ixx": 1.0})


def test_run_sweep_returns_typed_rows(built, tmp_path):
    result = orchestrator.run_sweep(REPO / "ssp" / "sweeps" / "quick.toml", tmp_path, executor="serial",
                                    stop_time=0.2, report=False)
    assert result.total == result.ran == 6 and result.failed == 0 and result.report is None
    rows = result.rows
    assert all(isinstance(r["u2_tv_rate"], float) and isinstance(r["case"], int) for r in rows)
    by = {(r["AttitudeController.switching"], r["wind"]): r for r in rows}
    assert by["sign", "calm"]["u2_tv_rate"] > 100 * by["sat", "calm"]["u2_tv_rate"]
