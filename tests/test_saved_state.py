"""Saved states in our master: a run stopped at t, saved (every FMU's state) and continued from the file
equals the run that went on, bit for bit; a state of another system or FMU build is refused."""

from __future__ import annotations

import json

import numpy as np
import pytest

import orchestrator
from orchestrator import InputError, SavedState, simulate

from .conftest import REPO
from .helpers import Sandbox

DEFAULT = REPO / "ssp" / "SystemStructure.ssd"
WIND = REPO / "ssp" / "Wind.ssd"


@pytest.mark.parametrize("path, algorithm", [(DEFAULT, "ordered"), (DEFAULT, "jacobi"), (WIND, "ordered")],
                         ids=["ordered", "jacobi", "gusty wind"])
def test_a_run_continued_from_its_saved_state_equals_the_run_that_went_on(built, tmp_path, path, algorithm):
    state = tmp_path / "t1.state"
    first = simulate(path, stop_time=1.0, algorithm=algorithm, save_state=state)
    assert first.settings["saved_state"] == str(state)
    saved = SavedState.read(state)
    assert saved.time == first["time"][-1] == 1.0 and saved.step_index == 1000
    rest = simulate(path, stop_time=2.0, algorithm=algorithm, start_from=state)
    whole = simulate(path, stop_time=2.0, algorithm=algorithm)
    assert rest["time"][0] == 1.0 and len(rest["time"]) == 1001
    tail = whole.values[1000:]
    for name in whole.values.dtype.names:
        assert np.array_equal(rest[name], tail[name]), name  # bit for bit, the states of every block included
    assert np.array_equal(first.values, whole.values[:1001])


def test_the_command_line_saves_and_goes_on_from_a_state(built, tmp_path):
    box = Sandbox(tmp_path)
    first = box.run("run", "--stop-time", "0.5", "--save-state", "out/half.state", "--out", "out/a", "--quiet",
                    "--no-plots")
    assert first.code == 0 and "saved every FMU's state at t = 0.5 s in out/half.state" in first.out, first.text
    rest = box.run("run", "--stop-time", "1", "--start-from", "out/half.state", "--out", "out/b", "--quiet",
                   "--no-plots")
    whole = box.run("run", "--stop-time", "1", "--out", "out/c", "--quiet", "--no-plots")
    assert rest.code == whole.code == 0, rest.text + whole.text
    b = (box.out / "b" / "results.csv").read_text().splitlines()
    c = (box.out / "c" / "results.csv").read_text().splitlines()
    assert b[0] == c[0] and b[1:] == c[501:]  # the same header and, from t = 0.5 s, the same rows as text
    assert rest.leftovers == [] and whole.leftovers == []


def test_a_state_of_another_system_or_build_and_bad_combinations_are_refused(built, tmp_path):
    state = tmp_path / "s.state"
    simulate(DEFAULT, stop_time=0.2, save_state=state)
    with pytest.raises(InputError, match="component 'AttitudeController' was IsmcAttitudeController; in .*"
                                         "PidAttitude.ssd it is PidAttitudeController .*: a state of another system"):
        simulate(REPO / "ssp" / "PidAttitude.ssd", stop_time=0.4, start_from=state)
    doc = json.loads(state.read_text())
    doc["components"]["Plant"]["guid"] = "{00000000-0000-0000-0000-000000000000}"
    (tmp_path / "other.state").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"component .Plant. was QuadrotorPlant .* \(another build of the FMU\)"):
        simulate(DEFAULT, stop_time=0.4, start_from=tmp_path / "other.state")
    with pytest.raises(InputError, match="--set Plant.m: a saved state holds every FMU's parameters"):
        simulate(DEFAULT, stop_time=0.4, start_from=state, parameters={"Plant.m": 0.7})
    with pytest.raises(InputError, match="the stop time 0.2 s is not after it"):
        simulate(DEFAULT, stop_time=0.2, start_from=state)
    with pytest.raises(InputError, match="grid"):
        simulate(DEFAULT, stop_time=0.4, step=5e-4, start_from=state)
    (tmp_path / "bad.state").write_text("{}")
    with pytest.raises(InputError, match="not a quadcosim state file"):
        simulate(DEFAULT, stop_time=0.4, start_from=tmp_path / "bad.state")
    with pytest.raises(InputError, match="saved states are our master's"):
        simulate(DEFAULT, stop_time=0.4, start_from=state, engine="libcosim")
    assert isinstance(orchestrator.SavedState.read(state), SavedState)


def test_checkpoint_and_restore_in_the_api(built):
    with orchestrator.load_system(DEFAULT) as system:
        with orchestrator.Simulation(system, stop_time=0.3) as sim:
            sim.run()
            saved = sim.checkpoint()
        with orchestrator.Simulation(system, stop_time=0.6) as sim:
            sim.restore(saved)
            rest = sim.run()
            whole = sim.run()  # the next run starts from the start again
    assert rest["time"][0] == 0.3 and whole["time"][0] == 0.0
    assert np.array_equal(rest["Plant.x"], whole["Plant.x"][300:])


@pytest.mark.parametrize("algorithm", ["ordered", "jacobi"])
def test_a_run_that_goes_on_a_few_steps_at_a_time_equals_one_run(built, algorithm):
    """run(stop_time=..., go_on=True), the stepping that orchestrator.rl uses: the instances stand where the last
    run ended (no reset, no initialization) and each run's first row is the last one's last row."""
    with orchestrator.load_system(DEFAULT) as system:
        with orchestrator.Simulation(system, stop_time=0.3, algorithm=algorithm) as sim:
            whole = sim.run()
            start = sim.run(stop_time=0.0)  # initialization only: the row at the start time
            parts = [sim.run(stop_time=k * 0.001, go_on=True) for k in (1, 2, 5, 64, 65, 300)]
            checkpoint = sim.checkpoint()
    assert start.rows == 1 and start["time"].tolist() == [0.0]
    assert [p["time"][0] for p in parts] == [0.0, 0.001, 0.002, 0.005, 0.064, 0.065]
    rows = np.concatenate([start.values] + [p.values[1:] for p in parts])
    assert rows.dtype == whole.values.dtype and np.array_equal(rows, whole.values)  # bit for bit, every output
    assert checkpoint.time == 0.3 and checkpoint.step_index == 300


def test_going_on_needs_a_run_that_ended_on_the_grid(built):
    with orchestrator.load_system(DEFAULT) as system:
        with orchestrator.Simulation(system, stop_time=0.3) as sim:
            with pytest.raises(orchestrator.SimulationError, match="nothing to go on from"):
                sim.run(stop_time=0.1, go_on=True)
            sim.run(stop_time=0.1)
            with pytest.raises(InputError, match=r"stop time 0.05 s is not within \[0.1, 0.3\] s"):
                sim.run(stop_time=0.05, go_on=True)
            with pytest.raises(InputError, match=r"stop time 0.4 s is not within \[0, 0.3\] s"):
                sim.run(stop_time=0.4)
            with pytest.raises(InputError, match="no parameters or restored state"):
                sim.run({"Plant.m": 0.7}, stop_time=0.2, go_on=True)
            assert sim.run(stop_time=0.2, go_on=True)["time"][-1] == 0.2  # the refusals changed nothing
