"""`quadcosim evaluate`: a candidate attitude controller flown through the scenario suite beside ours.

The quick scorecard of our own ISMC, given as a candidate with the realistic parameter set in its map file, must
equal the built-in ISMC (sat) run for run: the same FMU and values in a system built from another file are an
independent run of the same loop. Its paired differences against the ISMC are then 0 and the decision rule calls
them equivalent; those against the other controllers are the study's numbers."""

from __future__ import annotations

import csv
import math
import time

import pytest
from lxml import etree

import orchestrator
from orchestrator import InputError
from orchestrator.studies.baselines import design_lqg
from orchestrator.studies.evaluate import (BUILTIN_NAMES, ControllerMap, builtin_controller, builtin_margins,
                                           map_template, read_map, resolve_wiring, scenarios)
from orchestrator.studies.margins import CosimMargins

from .conftest import REPO
from .helpers import Sandbox, renamed_fmu

SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"


def parameter_table(ssv) -> str:
    """The [parameters] table of a map file with the values of a parameter set (.ssv)."""
    lines = ["[parameters]"]
    for p in etree.parse(str(ssv)).iter(f"{SSV}Parameter"):
        value = next(iter(p))
        kind, text = etree.QName(value).localname, value.get("value")
        lines.append(f"{p.get('name')} = {text if kind in ('Real', 'Integer', 'Boolean') else repr(text)}")
    return "\n".join(lines) + "\n"


def test_the_map_template_names_what_matches_and_leaves_the_rest_empty(built, tmp_path):
    fmu = renamed_fmu(built / "fmus" / "PidAttitudeController.fmu", tmp_path / "Foreign.fmu",
                      {"Tc": "Ts", "u2": "Mx", "phi": "roll"})
    text = map_template(fmu)
    lines = text.splitlines()
    assert {'sample_period = ""', 'u2 = ""', 'phi = ""', 'theta = "theta"', 's_phi = ""'} <= set(lines)
    assert "# the FMU's inputs: roll, theta, psi, phi_dot, theta_dot, psi_dot, phi_d, theta_d, psi_d, psi_d_dot, " \
           "psi_d_ddot, Omega_d" in lines
    edits = {'u2 = ""': 'u2 = "Mx"', 'phi = ""': 'phi = "roll"', 'sample_period = ""': 'sample_period = "Ts"'}
    (tmp_path / "m.toml").write_text("\n".join(edits.get(line, line) for line in lines))
    wiring = resolve_wiring(fmu, read_map(tmp_path / "m.toml"))
    assert wiring.inputs["phi"] == "roll" and wiring.outputs == {"u2": "Mx", "u3": "u3", "u4": "u4"}
    assert wiring.sample_period == "Ts"
    done = Sandbox(tmp_path).run("evaluate", "--print-map-template", str(fmu))
    done.refused(0)
    assert done.out == text


def test_a_candidate_that_cannot_be_wired_is_refused_naming_what_is_missing(built, tmp_path):
    fmu = renamed_fmu(built / "fmus" / "PidAttitudeController.fmu", tmp_path / "Foreign.fmu", {"u2": "Mx", "phi": "roll"})
    with pytest.raises(InputError, match="has no output for u2 .* map them in \\[outputs\\]"):
        resolve_wiring(fmu, None)
    with pytest.raises(InputError, match="input roll would stay unconnected"):
        resolve_wiring(fmu, ControllerMap(outputs={"u2": "Mx"}))
    with pytest.raises(InputError, match=r'\[outputs\] u3 = .My.: Foreign.fmu has no output of that name'):
        resolve_wiring(fmu, ControllerMap(inputs={"phi": "roll"}, outputs={"u2": "Mx", "u3": "My"}))
    (tmp_path / "bad.toml").write_text('[inputs]\nroll = "roll"\n')
    with pytest.raises(InputError, match="roll: not an input of our attitude-controller interface"):
        read_map(tmp_path / "bad.toml")
    box = Sandbox(tmp_path)
    box.run("evaluate", str(fmu), "--quick", "--out", "out").refused(2, "has no output for u2")
    assert not box.out.exists()  # refused before anything was written


def test_the_suite_has_every_scenario_of_the_issue():
    full = scenarios(False, "Ts")
    assert {"nominal", "sensor noise", "torque gusts", "CG 3 mm", "inertia +20 %", "inertia -20 %", "mass +20 %",
            "mass -20 %", "roll 0.5 rad", "aggressive climb", "period 1 ms", "period 2 ms", "period 5 ms",
            "period 10 ms"} == set(full)
    assert full["period 5 ms"]["AttitudeController.Ts"] == 5e-3 and "AttitudeController.Tc" not in full["period 5 ms"]
    assert full["nominal"]["Sensors.sigma_attitude"] == 0.0 and "Sensors.sigma_attitude" not in full["sensor noise"]
    assert full["torque gusts"]["Wind.tau_x_gust"] > 0 and full["CG 3 mm"]["Wind.tau_x_gust"] == 0.0


@pytest.fixture(scope="module")
def quick_baselines(tmp_path_factory):
    """One folder of the built-in controllers' quick sweeps, shared by the evaluations of this module's group."""
    return tmp_path_factory.mktemp("builtin")


@pytest.mark.slow
@pytest.mark.xdist_group("evaluate_quick")
def test_quick_evaluate_of_our_ismc_scores_it_as_the_built_in_one(built, tmp_path, quick_baselines):
    fmu = built / "fmus" / "IsmcAttitudeController.fmu"
    mapping = tmp_path / "ismc.toml"
    mapping.write_text(parameter_table(REPO / "ssp" / "parameters" / "AttitudeController-realistic.ssv"))
    t0 = time.perf_counter()
    result = orchestrator.evaluate(fmu, map=mapping, quick=True, out=tmp_path / "out", baselines=quick_baselines)
    wall = time.perf_counter() - t0
    run = result.run
    assert wall < 180.0, f"the quick evaluation took {wall:.0f} s"
    assert list(run.results) == ["IsmcAttitudeController", "ISMC (sat)", "STA", "PID (matched)", "LQG", "INDI"]
    assert run.failures == [], [f"{f.controller} {f.scenario}: {f.message}" for f in run.failures]
    mine, ismc = run.rows("IsmcAttitudeController"), run.rows("ISMC (sat)")
    assert len(mine) == len(ismc) == len(run.scenarios) * 2
    for a, b in zip(mine, ismc):  # the same loop from another file: the same numbers, run for run
        assert (a["scenario"], a["seed"]) == (b["scenario"], b["seed"])
        for metric in ("rmse_position_m", "rmse_attitude_clean_rad", "rotor_ripple_amplitude_rad_s"):
            assert a[metric] == b[metric] and math.isfinite(a[metric]), (a["scenario"], metric)
    against_ismc = [c for c in result.comparisons if c.b == "ISMC (sat)"]
    assert against_ismc and all(c.mean_difference == 0.0 and c.decision == "equivalent" for c in against_ismc)
    # against another controller: the paired difference of the two sweeps' own numbers
    lqg = next(c for c in result.comparisons if c.b == "LQG" and c.scenario == "sensor noise"
               and c.metric == "rmse_position_m")
    theirs = {r["seed"]: r["rmse_position_m"] for r in run.rows("LQG") if r["scenario"] == "sensor noise"}
    ours = {r["seed"]: r["rmse_position_m"] for r in mine if r["scenario"] == "sensor noise"}
    assert lqg.mean_difference == pytest.approx(sum(ours[s] - theirs[s] for s in ours) / len(ours), rel=1e-12)
    rows = list(csv.DictReader(result.table.open()))
    cell = next(r for r in rows if r["scenario"] == "sensor noise" and r["controller"] == "LQG"
                and r["metric"] == "rmse_position_m")
    assert float(cell["difference_mean"]) == lqg.mean_difference and cell["decision"] == lqg.decision
    # the black-box margins, through the co-simulation: the ISMC's are the linear analysis' (tests/test_loop_injection)
    ours = run.margins["ISMC (sat)"]
    assert isinstance(ours, CosimMargins) and ours.phase_margin_deg == pytest.approx(30.973, abs=0.05)
    assert ours.crossover_rad_s == pytest.approx(66.339, rel=1e-3) and ours.gain_margin_db == pytest.approx(24.38, abs=0.05)
    assert isinstance(run.margins["IsmcAttitudeController"], CosimMargins)  # the realistic set: its own numbers
    text = result.scorecard.read_text()
    assert "## Black-box margins of the roll loop" in text and f"| ISMC (sat) | {ours.crossover_rad_s:.4g} |" in text
    assert "| period 10 ms |" in text and "IsmcAttitudeController" in text and "None: every run" in text
    assert all(p.exists() and p.stat().st_size > 10_000 for p in result.figures)


@pytest.mark.slow
@pytest.mark.xdist_group("evaluate_quick")
def test_a_built_in_controller_is_scored_against_the_other_four_from_the_same_runs(built, tmp_path, quick_baselines):
    # the LQG's scorecard from the built-in runs (flown by the test above into quick_baselines, or here when alone)
    lqg = orchestrator.evaluate("lqg", quick=True, out=tmp_path / "lqg", baselines=quick_baselines).run
    assert lqg.candidate == "LQG" and lqg.builtin and list(lqg.results) == list(BUILTIN_NAMES.values())
    assert {c.b for c in lqg.comparisons} == {"ISMC (sat)", "STA", "PID (matched)", "INDI"}
    # the STA's scorecard flies nothing again: the same runs, so its differences are the LQG's, negated
    sta = orchestrator.evaluate("sta", quick=True, out=tmp_path / "sta", baselines=quick_baselines).run
    assert all(r.ran == 0 and r.skipped == r.total for r in sta.results.values())
    for c in (c for c in lqg.comparisons if c.b == "STA"):
        mirror = next(m for m in sta.comparisons if m.b == "LQG" and m.scenario == c.scenario and m.metric == c.metric)
        assert mirror.mean_difference == pytest.approx(-c.mean_difference, rel=1e-12, abs=1e-15)
        rows = {name: {r["seed"]: r[c.metric] for r in run.rows(name) if r["scenario"] == c.scenario}
                for name in ("LQG", "STA") for run in (lqg,)}
        assert c.mean_difference == pytest.approx(
            sum(rows["LQG"][s] - rows["STA"][s] for s in rows["LQG"]) / len(rows["LQG"]), rel=1e-12)
    # the LQG's black-box margins, through the co-simulation, are its design's linear analysis (model §21)
    design = design_lqg(REPO / "ssp" / "RealisticLqg.ssd").margins[0]
    m = lqg.margins["LQG"]
    assert isinstance(m, CosimMargins), m
    assert m.crossover_rad_s == pytest.approx(design.crossover_rad_s, rel=1e-3)
    assert m.phase_margin_deg == pytest.approx(design.phase_margin_deg, abs=0.05)
    assert m.phase_crossover_rad_s == pytest.approx(design.gain_margin_rad_s, rel=1e-3)
    assert m.gain_margin_db == pytest.approx(design.gain_margin_db, abs=0.05)
    text = (tmp_path / "lqg" / "scorecard.md").read_text()
    assert "LQG, one of the five built-in controllers, flew on its own wind system" in text
    assert "beside the other four" in text and "| LQG | 20.3" in text
    assert "of which this command flew 0" in (tmp_path / "sta" / "scorecard.md").read_text()


def test_a_built_in_controller_is_its_wind_systems_fmu_and_values(built, tmp_path):
    fmu, values = builtin_controller("LQG")
    assert fmu.name == "LqgAttitudeController.fmu" and fmu.exists()
    lqg = {p.get("name"): float(next(iter(p)).get("value")) for p in
           etree.parse(str(REPO / "ssp" / "parameters" / "Lqg.ssv")).iter(f"{SSV}Parameter")
           if etree.QName(next(iter(p))).localname == "Real"}
    assert len(lqg) > 30 and {k: values[k] for k in lqg} == lqg  # the designed gains, as the parameter set holds them
    _, ismc = builtin_controller("ISMC (sat)")
    assert ismc["switching"] == "sat" and ismc["width"] == 0.01  # the level that makes it, over its set
    # INDI reads the measured rotor speeds, which the injection loop does not route: said, not guessed
    reason = builtin_margins("INDI", tmp_path / "indi.ssd")
    assert isinstance(reason, str) and "Omega1, Omega2, Omega3, Omega4" in reason


def test_an_unknown_controller_name_lists_the_built_in_ones(built, tmp_path):
    done = Sandbox(tmp_path).run("evaluate", "lgq", "--out", "out")
    done.refused(2, "the controller must be an FMU (.fmu) or a built-in controller's name (ismc-sat, sta, "
                    "pid-matched, lqg, indi)", 'did you mean "lqg"')
