"""The master: exact agreement with the FMI-free loop, the Jacobi delay, tracking, swapping, loops and names."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.core.closed_loop import LoopConfig, run
from fmus.core.position import PositionInputs, PositionState, position_parameters, position_step
from orchestrator.cli import main
from orchestrator.errors import AlgebraicLoopError, InputError
from orchestrator.engine.settings import RunSettings
from orchestrator.engine.simulation import Simulation
from orchestrator.engine.schedule import schedule
from orchestrator.engine.system import load_system as load

from .conftest import REPO
from .helpers import connection, edited_copy, simulate

DEFAULT = REPO / "ssp" / "SystemStructure.ssd"
STATE = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi")


@pytest.fixture(scope="module")
def ordered(built):
    return simulate(DEFAULT, stop_time=10.0)


@pytest.fixture(scope="module")
def direct():
    return list(run(LoopConfig(), 10.0))


def test_cosimulation_equals_the_direct_loop_over_the_same_functions(ordered, direct):
    """No error and no delay from the master: every state and control agrees to 1e-9."""
    assert len(ordered["time"]) == len(direct) == 10001
    states = np.array([s.state[:9] for s in direct])
    for i, name in enumerate(STATE):
        assert np.max(np.abs(ordered[f"Plant.{name}"] - states[:, i])) <= 1e-9, name
    for name, values in (("PositionController.u1", [s.outer.u1 for s in direct]),
                         ("AttitudeController.u2", [s.inner.u2 for s in direct]),
                         ("AttitudeController.s_theta", [s.inner.s_theta for s in direct]),
                         ("Plant.Omega_d", [0.0] + [s.rotor.Omega_d for s in direct[:-1]])):
        assert np.max(np.abs(ordered[name] - np.array(values))) <= 1e-9, name


def test_default_loop_tracks_the_helix(ordered):
    err = np.sqrt(sum((ordered[f"Plant.{a}"] - ordered[f"Reference.{a}_d"]) ** 2 for a in "xyz"))
    assert np.sqrt(np.mean(err**2)) < 2e-3  # a few mm with sat (model §13)
    assert np.max(np.abs(np.degrees(ordered["Plant.phi"] - ordered["PositionController.phi_d"]))) < 0.05


def _pd(rows: dict, k: int) -> float:
    """PositionController.u1 recomputed from the plant and reference values of row k (kI = 0: static law)."""
    g = lambda n: float(rows[n][k])  # noqa: E731
    u = PositionInputs(*(g(f"Plant.{a}") for a in ("x", "y", "z", "vx", "vy", "vz")),
                       *(g(f"Reference.{a}_d") for a in ("x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "psi")))
    return position_step(PositionState(), u, position_parameters())[0].u1


def test_jacobi_adds_exactly_one_step_of_delay(built, ordered):
    jacobi = simulate(DEFAULT, stop_time=10.0, algorithm="jacobi")
    for k in (1, 500, 5000, 9999):
        assert ordered["PositionController.u1"][k] == pytest.approx(_pd(ordered, k), abs=1e-12)
        assert jacobi["PositionController.u1"][k] == pytest.approx(_pd(jacobi, k - 1), abs=1e-12)
    diff = np.max(np.abs(jacobi["Plant.x"] - ordered["Plant.x"]))
    # each FMU acts one 1 ms step late (two in the outer loop Plant -> PD -> ISMC -> Plant): at ~1 m/s the
    # flight lags by millimetres, never by the centimetres of a broken loop
    assert 1e-6 < diff < 1e-2


def test_multirate_communication_reproduces_the_single_rate_run(built, ordered):
    fine = simulate(DEFAULT, stop_time=1.0, step=1e-4)
    picked = fine["time"][::10]
    assert np.allclose(picked, ordered["time"][:1001])
    for name in ("Plant.x", "Plant.phi", "AttitudeController.u2"):
        assert np.max(np.abs(fine[name][::10] - ordered[name][:1001])) < 1e-12, name


def test_swapped_attitude_controller_runs_from_the_ssp_file_alone(built):
    pid = simulate(REPO / "ssp" / "PidAttitude.ssd", stop_time=10.0)
    assert "AttitudeController.s_phi" not in pid  # the PID has no sliding variables
    err = np.sqrt(sum((pid[f"Plant.{a}"] - pid[f"Reference.{a}_d"]) ** 2 for a in "xyz"))
    assert np.sqrt(np.mean(err**2)) < 5e-3


def test_execution_order_follows_the_declared_feedthrough(built):
    with load(DEFAULT) as bound:
        order = [(s.component, bool(s.inputs), bool(s.outputs)) for s in schedule(bound, {})]
    assert order == [("Reference", False, True), ("Plant", False, True), ("PositionController", True, True),
                     ("AttitudeController", True, True), ("Plant", True, False)]


def test_an_algebraic_loop_is_reported_with_its_variables(built, tmp_path):
    def loop(root):  # AttitudeController.e_phi -> PositionController.psi_d closes phi_d -> e_phi -> psi_d -> phi_d
        c = connection(root, "Reference.psi_d", "PositionController.psi_d")
        c.set("startElement", "AttitudeController")
        c.set("startConnector", "e_phi")

    path = edited_copy(tmp_path, loop)
    with load(path) as bound:
        with pytest.raises(AlgebraicLoopError) as info:
            Simulation(bound, RunSettings())
    message = str(info.value)
    for name in ("AttitudeController.e_phi", "PositionController.psi_d", "PositionController.phi_d",
                 "AttitudeController.phi_d"):
        assert name in message
    assert main(["validate", str(path)]) == 2


def test_set_with_a_typo_is_rejected_with_a_suggestion(built, capsys, tmp_path):
    code = main(["run", "--set", "Plant.Omega_mx=300", "--stop-time", "0.01", "--out", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and 'did you mean "Omega_max"' in err and "Traceback" not in err
    code = main(["run", "--set", "Plnt.m=1", "--stop-time", "0.01", "--out", str(tmp_path), "--quiet"])
    assert code == 2 and 'did you mean "Plant"' in capsys.readouterr().err


def test_set_changes_a_parameter_and_checks_its_type(built):
    with load(DEFAULT) as bound:
        with pytest.raises(InputError, match="is not an integer"):
            Simulation(bound, RunSettings(overrides={"AttitudeController.derivative_mode": "1.5"}))
        with pytest.raises(InputError, match="'1.5' is not an item of SwitchingFunction"):
            Simulation(bound, RunSettings(overrides={"AttitudeController.switching": "1.5"}))
    heavy = simulate(DEFAULT, stop_time=0.5, parameters={"Plant.m": 0.78})  # the controllers still think 0.65 kg
    assert heavy["Plant.z"][-1] < -1e-3  # too little thrust: it sinks


def test_a_step_that_does_not_divide_the_sample_period_is_refused(built, capsys, tmp_path):
    code = main(["run", "--step", "0.002", "--stop-time", "0.1", "--out", str(tmp_path), "--quiet", "--no-plots"])
    err = capsys.readouterr().err
    assert code == 2  # bad input, found before the run (the FMU would refuse the step at t = 0)
    assert "does not fit PositionController.Tc = 0.001 s" in err


def test_run_writes_results_metrics_and_figures(built, tmp_path, capsys):
    import json

    from fmpy.util import read_csv

    assert main(["run", "--stop-time", "3", "--out", str(tmp_path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "position RMSE" in out and "attitude RMSE" in out and "chattering u2" in out
    traj = read_csv(tmp_path / "results.csv")
    assert traj.dtype.names[0] == "time" and "Plant.x" in traj.dtype.names and "AttitudeController.s_phi" in traj.dtype.names
    assert len(traj) == 3001 and traj["time"][-1] == pytest.approx(3.0)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["rmse_x_m"] < 2e-3 and metrics["u2_tv_rate"] > 0
    # the metrics come from the columns kept in memory: the same numbers as from results.csv read back
    from orchestrator.engine.recorder import read_results
    from orchestrator.studies.metrics import flight_columns, metrics_of

    columns = list(traj.dtype.names[1:])
    again = metrics_of(read_results(tmp_path / "results.csv", flight_columns(columns)), 0.0).as_row()
    numbers = [k for k, v in again.items() if isinstance(v, float) and "wall" not in k]
    same = [k for k in numbers if metrics[k] == again[k] or (metrics[k] != metrics[k] and again[k] != again[k])]
    assert len(numbers) > 20 and same == numbers, sorted(set(numbers) - set(same))
    for name in ("tracking_3d", "tracking_xy", "attitude", "sliding_variables", "controls"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000, name


def test_record_selects_the_columns(built, tmp_path):
    assert main(["run", "--stop-time", "0.5", "--out", str(tmp_path), "--quiet", "--no-plots",
                 "--record", "Plant.*", "--record", "AttitudeController.u2"]) == 0
    header = (tmp_path / "results.csv").read_text().splitlines()[0].replace('"', "").split(",")
    assert header[0] == "time" and header[-1] == "AttitudeController.u2"
    assert all(h.startswith("Plant.") for h in header[1:-1]) and len(header) == 1 + 24 + 1


def test_diagram_draws_every_component_and_bundled_connection(built, tmp_path):
    svg = tmp_path / "fig3.svg"
    assert main(["diagram", str(DEFAULT), "--out", str(svg)]) == 0
    text = svg.read_text()
    for label in ("Reference", "PositionController", "AttitudeController", "Plant", "IsmcAttitudeController.fmu",
                  "u2, u3, u4", "phi_d, theta_d", "x, y, z, vx, vy, vz"):
        assert label in text, label
    pid = tmp_path / "pid.png"
    assert main(["diagram", str(REPO / "ssp" / "PidAttitude.ssd"), "--out", str(pid)]) == 0
    assert pid.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    pid_svg = tmp_path / "pid.svg"
    main(["diagram", str(REPO / "ssp" / "PidAttitude.ssd"), "--out", str(pid_svg)])
    assert "PidAttitudeController.fmu" in pid_svg.read_text() and "Omega_d" not in pid_svg.read_text()


def _crosses(p, q, box) -> bool:
    """Does the segment p-q enter the interior of box (x, top y, width, height)? (Liang-Barsky clipping)"""
    x, top, w, h = box
    lo_x, hi_x, lo_y, hi_y = x + 0.01, x + w - 0.01, top - h + 0.01, top - 0.01
    t0, t1 = 0.0, 1.0
    dx, dy = q[0] - p[0], q[1] - p[1]
    for d, low, high, start in ((dx, lo_x, hi_x, p[0]), (dy, lo_y, hi_y, p[1])):
        if d == 0.0:
            if not low < start < high:
                return False
            continue
        a, b = (low - start) / d, (high - start) / d
        t0, t1 = max(t0, min(a, b)), min(t1, max(a, b))
        if t0 >= t1:
            return False
    return True


@pytest.mark.parametrize("ssd", sorted(p.name for p in (REPO / "ssp").glob("*.ssd")))
def test_diagram_wires_never_run_through_a_box(built, ssd):
    """Every connection is drawn around the boxes, also from a box below another in its column (Wind under
    Reference: its wire to the plant once went up through the Reference box)."""
    from orchestrator.outputs.diagram import geometry

    g = geometry(REPO / "ssp" / ssd)
    assert len(g.wires) >= 5 and len(g.boxes) >= 4
    for wire in g.wires:
        for p, q in zip(wire.points, wire.points[1:]):
            for name, (x, top, h) in g.boxes.items():
                assert not _crosses(p, q, (x, top, g.box_w, h)), (wire.label, name, p, q)
        for name, (x, top, h) in g.boxes.items():
            lx, ly = wire.label_at
            assert not (x < lx < x + g.box_w and top - h < ly < top), (wire.label, "label inside", name)
