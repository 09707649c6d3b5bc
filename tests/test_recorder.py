"""results.csv: exact round trip, written as the run goes, a fault leaves every row up to it."""

from __future__ import annotations

import math
import os
import signal

import numpy as np
import pytest
from fmpy.util import read_csv

from orchestrator.errors import SimulationError
from orchestrator.engine.recorder import CsvRecorder, read_results

from .conftest import REPO
from .helpers import simulate


@pytest.mark.parametrize("background", [False, True])
def test_rows_round_trip_exactly_and_fmpy_reads_them(tmp_path, background):
    rng = np.random.default_rng(1)
    block = np.column_stack([np.arange(500) * 1e-3, rng.normal(0, 1, (500, 3)) * 10.0 ** rng.integers(-15, 5, (500, 3))])
    path = tmp_path / "r.csv"
    rec = CsvRecorder(path, ["A.x", "A.y", "B.z"], background=background)
    rec.write_block(block[:200])
    rec.write_block(block[200:])
    rec.close()
    back = read_results(path)
    assert np.array_equal(np.column_stack([back[c] for c in ("time", "A.x", "A.y", "B.z")]), block)
    traj = read_csv(path)
    assert traj.dtype.names == ("time", "A.x", "A.y", "B.z") and np.array_equal(traj["B.z"], block[:, 3])


def test_rows_are_on_disk_while_the_run_goes_on(tmp_path):
    path = tmp_path / "r.csv"
    rec = CsvRecorder(path, ["A.x"], background=True)
    rec.write_block(np.array([[0.0, 1.5], [0.001, 2.5]]))
    for _ in range(200):  # the writer process appends asynchronously
        if len(path.read_text().splitlines()) == 3:
            break
        import time

        time.sleep(0.01)
    assert path.read_text().splitlines()[1:] == ["0.0,1.5", "0.001,2.5"]
    os.kill(rec._proc.pid, signal.SIGINT)  # Ctrl-C reaches the writer: it finishes its input anyway
    rec.write_block(np.array([[0.002, 3.5]]))
    rec.close()
    assert path.read_text().splitlines()[-1] == "0.002,3.5"


def test_a_flight_leaving_its_limits_stops_at_the_exact_row_and_keeps_all_rows_before(built, tmp_path):
    from orchestrator.engine.settings import RunSettings
    from orchestrator.engine.simulation import Simulation
    from orchestrator.engine.system import load_system as load

    csv = tmp_path / "results.csv"
    settings = RunSettings(stop_time=3.0, overrides={"PositionController.kP_z": -4.0},
                           limits={"Plant.z": (-0.01, 0.01)})  # positive feedback in z: it flies away
    with load(REPO / "ssp" / "SystemStructure.ssd") as bound:
        sim = Simulation(bound, settings)
        try:
            with pytest.raises(SimulationError) as info:
                sim.run(output=csv)
        finally:
            sim.close()
    error = info.value
    assert error.component == "Plant" and error.variable == "z" and "left its limits" in error.message
    rows = read_results(csv)
    assert rows["time"][-1] == pytest.approx(error.time)  # the faulty row is the last one written
    assert abs(rows["Plant.z"][-1]) > 0.01 and np.all(np.abs(rows["Plant.z"][:-1]) <= 0.01)
    assert np.allclose(np.diff(rows["time"]), 1e-3)  # and no row before it is missing
    free = simulate(REPO / "ssp" / "SystemStructure.ssd", stop_time=error.time,
                    parameters={"PositionController.kP_z": -4.0}, limits={})
    assert np.array_equal(free["Plant.z"], rows["Plant.z"])  # the same flight, cut at the fault
    assert not math.isnan(error.time)


def test_held_values_and_texts_are_written_as_every_cell_alone(tmp_path):
    """A block whose values hold over rows (sampled outputs) is formatted column by column; every line must be
    what repr of each cell gives (-0.0, NaN and infinities included), and read back exactly with its texts."""
    from orchestrator.engine.recorder import format_rows

    rng = np.random.default_rng(7)
    held = np.repeat(rng.normal(0, 1, (30, 4)) * 10.0 ** rng.integers(-12, 12, (30, 4)), 10, axis=0)
    held[::37, 0] = -0.0
    held[5:9, 1] = [0.0, -0.0, np.inf, -np.inf]
    held[50:52, 1] = np.nan
    held[:, 2] = np.repeat(np.arange(30) % 4 - 1, 10)  # an Integer column
    held[:, 3] = np.repeat(np.arange(30) % 2, 10)  # a Boolean column
    block = np.column_stack([np.arange(300) * 1e-3, held])
    texts = np.array([[f"count {k // 10}", 'a "quoted", text\nover two lines'] for k in range(300)], dtype=object)
    lines = format_rows(block, "RRIB", texts).splitlines(keepends=True)
    assert len(lines) == 300 + 300  # the second text has a newline inside its quotes
    first = format_rows(block[:1], "RRIB", texts[:1])
    assert first == ",".join([repr(v) for v in block[0, :3].tolist()] + ["-1", "0", '"count 0"',
                                                                          '"a ""quoted"", text\nover two lines"']) + "\n"
    plain = format_rows(block[:, :3])  # Reals only: the same cells as row by row
    assert plain == "".join(",".join(map(repr, row)) + "\n" for row in block[:, :3].tolist())
    path = tmp_path / "r.csv"
    rec = CsvRecorder(path, ["A.x", "A.y", "A.n", "A.b", "A.label", "A.note"],
                      types=["Real", "Real", "Integer", "Boolean", "String", "String"])
    rec.write_block(block[:128], texts[:128])
    rec.write_block(block[128:], texts[128:])
    rec.close()
    back = read_results(path)
    assert np.array_equal(np.column_stack([back[c] for c in ("time", "A.x", "A.y", "A.n", "A.b")]), block,
                          equal_nan=True)
    assert np.array_equal(np.signbit(back["A.x"]), np.signbit(block[:, 1]))
    assert list(back["A.label"]) == list(texts[:, 0]) and list(back["A.note"]) == list(texts[:, 1])
    assert list(read_results(path, ["A.note"])) == ["time", "A.note"]
