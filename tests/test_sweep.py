"""`quadcosim sweep`: Dask equals serial, instances reused through fmi2Reset, failures recorded, resume, and the
PD law's steady-state wind offset (and the integral option removing it)."""

from __future__ import annotations

import csv
import logging
import math

import numpy as np
import pytest

from fmus.core.parameters import AxisPdGains, QuadrotorParameters
from orchestrator.cli import main
from orchestrator.engine.overrides import resolve_overrides
from orchestrator.api import run_sweep
from orchestrator.studies.cases import cases_of, resolve_assignments
from orchestrator.studies.metrics import metric_names
from orchestrator.studies.session import WorkerSession, close_sessions, pack_system
from orchestrator.studies.spec import read_spec

from .conftest import REPO
from .helpers import simulate

WIND = REPO / "ssp" / "Wind.ssd"
QUICK = REPO / "ssp" / "sweeps" / "quick.toml"
P = QuadrotorParameters()
PD = AxisPdGains()


def rows_of(path) -> dict[str, dict[str, str]]:
    with open(path, newline="") as f:
        return {r["case_id"]: r for r in csv.DictReader(f)}


def without_wall_time(rows: dict[str, dict[str, str]]) -> dict[str, dict[str, str]]:
    return {k: {c: v for c, v in r.items() if c != "wall_s"} for k, r in rows.items()}


def sweep_file(tmp_path, text: str, name: str = "sweep.toml"):
    path = tmp_path / name
    path.write_text(f'system = "{WIND}"\n' + text)
    return path


@pytest.fixture(scope="module")
def serial_quick(built, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    outcome = run_sweep(QUICK, out, executor="serial", progress=False)
    return out, outcome


def test_a_sweep_on_a_local_dask_cluster_of_2_workers_equals_the_serial_run(serial_quick, tmp_path):
    serial_dir, serial = serial_quick
    dask = run_sweep(QUICK, tmp_path, workers=2, progress=False)
    assert serial.total == dask.total == dask.ran == 6 and dask.failed == 0
    a, b = rows_of(serial_dir / "results.csv"), rows_of(tmp_path / "results.csv")
    assert all(r["status"] == "ok" for r in a.values())
    assert without_wall_time(a) == without_wall_time(b)  # every metric identical to the last digit (repr)
    # and the numbers are the physics: sign chatters (torque switching at ~1/(2 Tc)), sat and tanh do not
    by = {(r["AttitudeController.switching"], r["wind"]): r for r in a.values()}
    assert float(by["sign", "calm"]["u2_tv_rate"]) > 1e4 * float(by["sat", "calm"]["u2_tv_rate"])
    assert float(by["sat", "gusty"]["rmse_position_m"]) > 100 * float(by["sat", "calm"]["rmse_position_m"])
    report = (tmp_path / "report.md").read_text()
    assert "6 of 6 in `results.csv`: 6 ok, 0 failed" in report
    for line in report.splitlines():
        if line.startswith("!["):
            assert (tmp_path / line.split("](")[1].rstrip(")")).stat().st_size > 1000


def test_fmu_instances_are_reused_between_cases_and_reset_restores_the_initial_state(built):
    session = WorkerSession(pack_system(WIND))
    try:
        settings = {"stop_time": 1.0, "step": 1e-3, "algorithm": "ordered"}
        a = {"AttitudeController.switching": "sat", "Wind.seed": 3, "Plant.internal_step": 1e-3}
        b = {"AttitudeController.switching": "sign", "Wind.seed": 4, "Plant.m": 0.7, "Wind.Fx_level": 1.0}
        first = session.simulate(a, settings).data
        sim = next(iter(session.sims.values()))
        instances = dict(sim.instances)
        other = session.simulate(b, settings).data
        again = session.simulate(a, settings).data
        assert next(iter(session.sims.values())) is sim and sim.instances == instances  # the same FMU instances
        assert set(first) == set(again) and len(first["time"]) == 1001
        for name in first:
            assert np.array_equal(first[name], again[name]), name  # bit for bit
        assert np.max(np.abs(other["Plant.x"] - first["Plant.x"])) > 1e-3  # b really was different
        fresh = simulate(WIND, stop_time=1.0, step=1e-3, record=sim.settings.record,
                         parameters=resolve_assignments(session.system, a))
        for name in first:
            assert np.array_equal(first[name], fresh[name]), name  # reused instances = newly instantiated ones
    finally:
        session.close()


def test_cases_with_an_invalid_parameter_or_a_diverging_flight_are_recorded_as_such_and_the_others_complete(built, tmp_path, capsys):
    spec = sweep_file(tmp_path, """
stop_time = 0.5
metrics = ["rmse_position_m", "u2_tv_rate"]
[grid.plant]
negative = { "Plant.m" = -1.0 }
misspelt = { "Plant.Ixx" = 9e-3 }
overturned = { "Wind.tau_x_level" = 5.0 }
nominal = {}
heavy = { "Plant.m" = 0.7 }
""")
    code = main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--serial", "--quiet"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "warning: 1 case will be recorded as failed" in captured.err and 'did you mean "Ix"' in captured.err
    rows = {r["plant"]: r for r in rows_of(tmp_path / "out" / "results.csv").values()}
    assert [rows[k]["status"] for k in ("negative", "misspelt", "overturned", "nominal", "heavy")] == \
        ["failed", "failed", "diverged", "ok", "ok"]  # classified by the error type
    # 5 N m of roll torque against at most l b Omega_max^2 = 1.15 N m from the rotors: the flight diverges and
    # the limit check ends the case
    assert "Plant.phi: left its limits" in rows["overturned"]["message"] and "diverging flight" in rows["overturned"]["message"]
    assert "Plant" in rows["negative"]["message"] and "m must be > 0" in rows["negative"]["message"]
    assert "Fatal" not in rows["negative"]["message"]  # a refusal the worker survives, not fmi2Fatal
    assert "has no variable 'Ixx'" in rows["misspelt"]["message"] and 'did you mean "Ix"' in rows["misspelt"]["message"]
    assert rows["nominal"]["rmse_position_m"] != rows["heavy"]["rmse_position_m"]
    # the case after the failure ran on fresh instances: the same numbers as a sweep of that case alone
    alone = sweep_file(tmp_path, 'stop_time = 0.5\nmetrics = ["rmse_position_m", "u2_tv_rate"]\n'
                                 '[grid.plant]\nnominal = {}\n', "alone.toml")
    assert main(["sweep", str(alone), "--out", str(tmp_path / "alone"), "--serial", "--quiet"]) == 0
    (only,) = rows_of(tmp_path / "alone" / "results.csv").values()
    assert only["rmse_position_m"] == rows["nominal"]["rmse_position_m"] and only["u2_tv_rate"] == rows["nominal"]["u2_tv_rate"]
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## Failed cases" in report and "m must be > 0" in report


def test_a_sweep_file_with_the_plants_old_name_model_names_the_new_one(built, tmp_path, capsys):
    spec = sweep_file(tmp_path, """
stop_time = 0.1
metrics = ["rmse_position_m"]
[grid.plant]
"rigid body" = { "Plant.model" = 1 }
""")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--serial", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no case can run" in err and "has no variable 'model' (renamed: it is now 'dynamics')" in err, err


def test_resume_skips_the_cases_already_done_and_drops_a_row_cut_short(serial_quick, tmp_path):
    serial_dir, _ = serial_quick
    full = (serial_dir / "results.csv").read_text().splitlines()
    out = tmp_path / "out"
    out.mkdir()
    # a crash after two cases, in the middle of writing the third row
    (out / "results.csv").write_text("\n".join(full[:3]) + "\n" + full[3][:40])
    outcome = run_sweep(QUICK, out, executor="serial", resume=True, progress=False)
    assert (outcome.skipped, outcome.ran, outcome.total) == (2, 4, 6)
    assert without_wall_time(rows_of(out / "results.csv")) == without_wall_time(rows_of(serial_dir / "results.csv"))
    again = run_sweep(QUICK, out, executor="serial", resume=True, progress=False)
    assert again.ran == 0 and again.skipped == 6  # nothing left: only the report is rewritten


def test_an_existing_cluster_runs_the_same_sweep_and_is_left_as_it_was(serial_quick, tmp_path):
    from dask.distributed import Client, LocalCluster

    serial_dir, _ = serial_quick
    def plugins(client):
        return client.run_on_scheduler(lambda dask_scheduler: sorted(dask_scheduler.worker_plugins))

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=logging.CRITICAL) as cluster:
        with Client(cluster) as client:
            before = plugins(client)
            outcome = run_sweep(QUICK, tmp_path, scheduler=cluster.scheduler_address, progress=False)
            after = plugins(client)
            workers = len(client.scheduler_info()["workers"])
    assert outcome.ran == 6 and outcome.failed == 0
    assert without_wall_time(rows_of(tmp_path / "results.csv")) == without_wall_time(rows_of(serial_dir / "results.csv"))
    assert after == before and workers == 1  # our worker plugin is gone again, the worker still there


def _hover_in_wind(stop_time: float, **overrides) -> dict[str, np.ndarray]:
    """Hover at the origin (a constant reference) in a constant wind force Fx = 0.5 N, no gusts."""
    base = {"Reference.R": 0.0, "Reference.vc": 0.0, "Reference.H": 0.0, "Reference.Psi": 0.0,
            "Wind.Fx_level": 0.5, "Wind.Fx_gust": 0.0, "Wind.Fy_gust": 0.0, "Plant.internal_step": 1e-3}
    return simulate(WIND, stop_time=stop_time, parameters=dict(base, **overrides), record=["Plant.*"])


def test_constant_wind_leaves_the_pd_offset_f_over_m_kp_and_the_integral_removes_it(built):
    F = 0.5
    pd = _hover_in_wind(20.0)
    # PD law at rest: 0 = v_x + F/m = -kP e_x + F/m. Transient: s^2 + kD s + kP, decay rate kD/2 = 0.5 1/s,
    # so after 20 s what is left is ~e^-10 of the 0.38 m: measured 9e-6 m
    assert pd["Plant.x"][-1] == pytest.approx(F / (P.m * PD.kP), abs=1e-4)
    assert pd["Plant.theta"][-1] == pytest.approx(-math.atan(F / (P.m * P.g)), abs=1e-4)  # leaning into the wind
    assert abs(pd["Plant.y"][-1]) < 1e-6 and abs(pd["Plant.z"][-1]) < 1e-5
    with_integral = _hover_in_wind(20.0, **{"PositionController.kI_x": 0.5})
    # s^3 + s^2 + 2 s + 0.5 is stable (kD kP > kI); after 20 s the offset is down to 0.4 % (measured 1.5 mm)
    assert abs(with_integral["Plant.x"][-1]) < 0.01 * F / (P.m * PD.kP)
    assert with_integral["Plant.theta"][-1] == pytest.approx(-math.atan(F / (P.m * P.g)), abs=1e-3)


def test_a_heavier_plant_than_the_controllers_think_sinks_by_g_dm_over_m_kp(built):
    heavy = 0.78  # 20 % above the nominal 0.65 kg the inversion uses
    pd = _hover_in_wind(20.0, **{"Plant.m": heavy})
    # the inversion delivers (m_nom/m)(v + g e3): at rest v_z = g (m/m_nom - 1) and v_x = -F/m_nom
    assert pd["Plant.z"][-1] == pytest.approx(-P.g * (heavy / P.m - 1) / PD.kP, abs=1e-3)
    assert pd["Plant.x"][-1] == pytest.approx(0.5 / (P.m * PD.kP), abs=1e-3)


def test_spec_errors_name_the_file_and_the_key(built, tmp_path, capsys):
    bad_metric = sweep_file(tmp_path, 'metrics = ["rmse_phi"]\n[grid]\n"Plant.m" = [0.6]\n', "m.toml")
    assert main(["sweep", str(bad_metric), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "m.toml: metrics: unknown metric 'rmse_phi'" in err and '"rmse_phi_rad"' in err and "Traceback" not in err
    bad_axis = sweep_file(tmp_path, '[grid]\nmass = [0.6]\n', "a.toml")
    assert main(["sweep", str(bad_axis), "--out", str(tmp_path / "o")]) == 2
    assert "Component.variable" in capsys.readouterr().err
    twice = sweep_file(tmp_path, '[grid]\n"Plant.m" = [0.6]\n[grid.heavy]\nyes = { "Plant.m" = 0.8 }\n', "t.toml")
    assert main(["sweep", str(twice), "--out", str(tmp_path / "o")]) == 2
    assert "Plant.m is set by both Plant.m and heavy" in capsys.readouterr().err
    typo = sweep_file(tmp_path, '[grid]\n"Plant.m" = [0.6, 0.7]\n[[figure]]\nmetric = "rmse_x_m"\nx = "Plant.m"\n'
                                'where = { "Plant.m" = 0.8 }\n', "w.toml")
    assert main(["sweep", str(typo), "--out", str(tmp_path / "o")]) == 2
    assert "[[figure]] 1: where: Plant.m has no level '0.8' (its levels: 0.6, 0.7)" in capsys.readouterr().err
    all_bad = sweep_file(tmp_path, '[grid]\n"Plant.mas" = [0.6, 0.7]\n', "b.toml")
    assert main(["sweep", str(all_bad), "--out", str(tmp_path / "o"), "--serial"]) == 2
    assert "no case can run" in capsys.readouterr().err


def test_random_samples_are_seeded_and_combined_with_every_grid_point(tmp_path):
    text = """
[grid]
"AttitudeController.switching" = ["sign", "sat"]
[random]
samples = 3
seed = 5
"Plant.m" = { uniform = [0.52, 0.78] }
"Wind.seed" = { integers = [0, 1000] }
"AttitudeController.width" = { loguniform = [1e-3, 1e-1] }
"""
    cases = cases_of(read_spec(sweep_file(tmp_path, text)))
    assert len(cases) == 6 and cases == cases_of(read_spec(sweep_file(tmp_path, text, "again.toml")))
    masses = [c["assignments"]["Plant.m"] for c in cases]
    assert masses[:3] == masses[3:] and len(set(masses)) == 3 and all(0.52 <= m <= 0.78 for m in masses)
    assert all(isinstance(c["assignments"]["Wind.seed"], int) for c in cases)
    other = cases_of(read_spec(sweep_file(tmp_path, text.replace("seed = 5", "seed = 6"), "other.toml")))
    assert [c["assignments"]["Plant.m"] for c in other] != masses
    assert len({c["id"] for c in cases}) == 6


def test_patterns_set_every_matching_parameter(built):
    session = WorkerSession(pack_system(WIND))
    try:
        resolved = resolve_assignments(session.system, {"PositionController.kI_*": 0.5,
                                                       "AttitudeController.switching": "erf"})
        assert resolved == {"PositionController.kI_x": 0.5, "PositionController.kI_y": 0.5,
                            "PositionController.kI_z": 0.5, "AttitudeController.switching": "erf"}
        typed = resolve_overrides(session.system, resolved)  # the FMU's Enumeration names erf's value
        assert [(var.name, value) for var, value in typed["AttitudeController"]] == [("switching", 4)]
    finally:
        session.close()
    close_sessions()


def test_the_example_sweep_files_read_and_name_known_metrics():
    for path in sorted((REPO / "ssp" / "sweeps").glob("*.toml")):
        spec = read_spec(path)
        assert set(spec.metrics) <= set(metric_names()) and cases_of(spec), path.name
    robustness = read_spec(REPO / "ssp" / "sweeps" / "robustness.toml")
    assert [a.name for a in robustness.axes] == ["AttitudeController.switching", "wind", "plant", "outer"]
    assert len(cases_of(robustness)) == 5 * 5 * 4 * 2


def test_a_baseline_axis_gives_each_case_its_difference_signal(built, tmp_path):
    """[baseline]: every case is also compared with the case at the baseline level (the rest the same). The
    difference metric is 0 for the baseline itself and, for a mismatch, the RMS of the difference of the two clean
    attitude-error signals, as two separate runs give it."""
    from orchestrator.studies.command import outer_loop_of
    from orchestrator.studies.metrics import clean_attitude_errors

    spec_path = tmp_path / "baseline.toml"
    spec_path.write_text(f"""
system = "{(REPO / 'ssp' / 'SystemStructure.ssd').as_posix()}"
stop_time = 2.0
step = 1e-3
metrics = ["rms_attitude_difference_rad", "rms_psi_difference_rad", "rmse_attitude_clean_rad", "rmse_attitude_rad"]
[set]
"Plant.internal_step" = 1e-3
[grid.condition]
nominal = {{}}
heavy = {{ "Plant.Iz" = 0.0156 }}
[grid]
"AttitudeController.switching" = ["sat"]
[baseline]
axis = "condition"
level = "nominal"
""")
    spec = read_spec(spec_path)
    assert spec.baseline == ("condition", "nominal")
    cases = cases_of(spec)
    nominal, heavy = cases
    assert nominal.get("is_baseline") and "baseline" not in nominal
    assert heavy["baseline"] == nominal["assignments"]
    result = run_sweep(spec_path, tmp_path / "out", executor="serial", progress=False)
    rows = {r["condition"]: r for r in result.rows}
    assert rows["nominal"]["rms_attitude_difference_rad"] == 0.0
    assert rows["heavy"]["rms_attitude_difference_rad"] > 1e-7
    # the ideal world has no sensors: the noise-free command is the commanded one
    assert rows["heavy"]["rmse_attitude_clean_rad"] == pytest.approx(rows["heavy"]["rmse_attitude_rad"], rel=1e-9)
    errors = {}
    from orchestrator.engine.system import load_system

    with load_system(REPO / "ssp" / "SystemStructure.ssd") as system:
        for label, case in (("nominal", nominal), ("heavy", heavy)):
            r = simulate(REPO / "ssp" / "SystemStructure.ssd", stop_time=2.0, step=1e-3,
                         parameters=dict(case["assignments"], **{"AttitudeController.switching": 1}))
            errors[label] = clean_attitude_errors(r, outer_loop_of(system, resolve_assignments(system,
                                                                                               case["assignments"])))
    d = errors["heavy"] - errors["nominal"]
    assert rows["heavy"]["rms_psi_difference_rad"] == pytest.approx(float(np.sqrt(np.mean(d[2] ** 2))), rel=1e-9)
    assert rows["heavy"]["rms_attitude_difference_rad"] == pytest.approx(
        math.sqrt(sum(float(np.mean(x * x)) for x in d)), rel=1e-9)


def test_a_bad_baseline_names_the_file_and_the_key(tmp_path):
    from orchestrator.errors import InputError

    base = f"""
system = "{(REPO / 'ssp' / 'SystemStructure.ssd').as_posix()}"
[grid.condition]
nominal = {{}}
"""
    for table, message in (('[baseline]\naxis = "wind"\nlevel = "calm"', "'wind' is not an axis"),
                           ('[baseline]\naxis = "condition"\nlevel = "calm"', "condition has no level 'calm'"),
                           ('baseline = 3', "must be a table")):
        path = tmp_path / "bad.toml"
        path.write_text((table + "\n" + base) if table.startswith("baseline") else (base + table + "\n"))
        with pytest.raises(InputError, match=message) as caught:
            read_spec(path)
        assert "baseline" in caught.value.describe()
