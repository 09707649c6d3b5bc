"""The benchmark scripts run and report every figure they promise (their numbers are not asserted:
speed is measured by running them, not in tests)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from .conftest import REPO


@pytest.mark.slow
def test_the_cosimulation_benchmark_reports_every_figure(built, tmp_path):
    out = tmp_path / "bench.json"
    done = subprocess.run([sys.executable, "benchmarks/benchmark_cosim.py", "--quick", "--json", str(out)],
                          cwd=REPO, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    figures = json.loads(out.read_text())
    assert set(figures["wall_s"]) == {"direct", "ours", "ours_csv", "ours_jacobi", "ours_fmi3", "libcosim", "fmpy-ssp"}
    assert all(v > 0 for v in figures["wall_s"].values())
    parts = figures["breakdown_us"]
    assert "orchestration (loop minus FMI calls and recording)" in parts and parts["total per step"] > 0
    assert {"Plant doStep", "Reference doStep"} <= set(parts)
    assert [m["stop_time_s"] for m in figures["memory"]] == [2.0, 6.0]
    assert all(m["peak_rss_MB"] > 10 and m["csv_MB"] > 0 for m in figures["memory"])
    assert {"Sensors doStep", "Motors doStep", "Allocator doStep"} <= set(figures["realistic"]["breakdown_us"])
    for loop in ("default", "realistic"):  # issue 15's measure: every variant, both floors, both ratios
        cost = figures["cost"][loop]
        assert len(cost["us_per_step"]) == 4 and all(v > 0 for v in cost["us_per_step"].values())
        assert set(cost["floor_us"]) == {"lean", "pythonfmu"} and all(v > 0 for v in cost["floor_us"].values())
        assert cost["ratio_lean_floor"] > 0 and cost["ratio_pythonfmu_floor"] > 0
    for line in ("the direct loop", "libcosim", "fmpy-ssp", "peak RSS", "realistic loop", "through the lean path",
                 "ours / (direct + pythonfmu floor)"):
        assert line in done.stdout


def test_the_law_cost_benchmark_reports_every_law(tmp_path):
    out = tmp_path / "laws.json"
    done = subprocess.run([sys.executable, "benchmarks/law_costs.py", "--quick", "--json", str(out)],
                          cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    figures = json.loads(out.read_text())
    costs = figures["us_per_call"]
    assert {"attitude: ismc_step", "plant: advance (10 RK4 sub-steps)", "a plain tuple of 16 floats"} <= set(costs)
    assert all(v > 0 for v in costs.values()) and figures["us_per_direct_loop_step"] > 0
    # one estimate is part of the ISMC's step, which makes two
    assert costs["of which one derivative estimate"] < costs["attitude: ismc_step"]


@pytest.mark.slow
def test_the_rl_benchmark_reports_every_figure(built, tmp_path):
    out = tmp_path / "rl.json"
    done = subprocess.run([sys.executable, "benchmarks/rl_env.py", "--repeats", "3", "--json", str(out)],
                          cwd=REPO, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    figures = json.loads(out.read_text())
    for name in ("reset", "reset_without_checkpoint", "reload", "new_environment"):
        assert figures[name]["cpu_ms"] > 0 and figures[name]["wall_ms"] > 0, name
    assert set(figures["step_per_communication_step"]) == {"period 1 steps", "period 10 steps",
                                                           "one run of the whole system"}
    assert "reload / reset" in done.stdout and "per communication step" in done.stdout


@pytest.mark.slow
def test_the_native_fmu_benchmark_reports_every_figure(reference_fmus, tmp_path):
    out = tmp_path / "native.json"
    done = subprocess.run([sys.executable, "benchmarks/native_fmus.py", "--quick", "--json", str(out)],
                          cwd=REPO, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    figures = json.loads(out.read_text())
    for system in ("four", "two"):
        master = figures["master"][system]
        assert len(master["us_per_step"]) == 5 and all(v > 0 for v in master["us_per_step"].values())
        assert master["c_loop_used_with_every_output"] is True
        assert master["every_over_real_only"] > 0 and "master_us_per_fmu_step" in master
    assert set(figures["engines"]) == {"libcosim", "fmpy-ssp"}
    assert all(e["us_per_step"] > 0 and e["ours_us_per_step"] > 0 for e in figures["engines"].values())
    cli = figures["command_line"]
    assert cli["exit_code"] == 0 and cli["rows"] == 10_001 and all(v >= 0 for v in cli["seconds"].values())
    for line in ("direct loop", "master per FMU-step", "libcosim", "fmpy-ssp", "the command line"):
        assert line in done.stdout


@pytest.mark.slow
def test_the_isolation_benchmark_reports_every_figure(built, reference_fmus, tmp_path):
    out = tmp_path / "isolation.json"
    done = subprocess.run([sys.executable, "benchmarks/isolation_cost.py", "--quick", "--json", str(out)],
                          cwd=REPO, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    figures = json.loads(out.read_text())
    assert set(figures["systems"]) == {"default loop (4 pythonfmu FMUs)", "Reference FMUs (3 C FMUs)"}
    for m in figures["systems"].values():
        assert m["native_loop"] and 0 < m["round_trips_per_step"] < m["calls_per_step"]  # the prefetch answers some
        assert m["in_process_us"]["wall"] > 0 and m["isolated_us"]["wall"] > 0
        assert set(m["extra_per_fmu_step_us"]) == {"wall", "cpu"}
    assert figures["floor_round_trip_us"]["wall_us"] > 0 and figures["floor_round_trip_us"]["cpu_us"] > 0
    for line in ("round trips to the children", "extra per FMU-step", "floor: one futex round trip"):
        assert line in done.stdout
