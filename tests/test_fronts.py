"""The iso-chattering fronts (issue 27): interpolation in log(ripple), the equal-ripple comparisons judged by the study's
rule on synthetic fronts whose answer is known, and the families' levels against their design steps."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from lxml import etree

from fmus.attitude.lqg_attitude_controller import parameter_values
from fmus.core.lqg import LqgWeights
from orchestrator import project
from orchestrator.studies.baselines import design_lqg, matched_lambda, pid_family
from orchestrator.studies.fronts import OUT_OF_RANGE, FrontLevel, equal_ripple, front_levels, fronts, value_at_ripple
from orchestrator.studies.statistics import holm
from orchestrator.studies.study import FRONT_FAMILIES, FRONT_LQG_COMMAND, study_plan

REPO = Path(__file__).resolve().parents[1]
SEEDS = range(1, 11)
#: a deterministic spread per seed (about +-0.05), so that the paired differences have a variance
JITTER = {s: 0.05 * math.sin(1.7 * s) for s in SEEDS}


def level(family: str, label: str, parameter: float, ripple: dict, tracking: dict) -> FrontLevel:
    return FrontLevel(family, label, parameter, {"ripple": ripple, "track": tracking}, len(ripple), 0)


def family_b() -> list[FrontLevel]:
    """Ripples 1, 2, 4 (times 1 + 0.01 seed) with tracking 10, 8, 6 (plus 0.1 seed): linear in log(ripple), so that
    at ripple 2 sqrt(2) (times the seed's factor) B tracks to exactly 7 + 0.1 seed."""
    return [level("B", f"B{k}", float(k), {s: r * (1 + 0.01 * s) for s in SEEDS}, {s: v + 0.1 * s for s in SEEDS})
            for k, (r, v) in enumerate(((1.0, 10.0), (2.0, 8.0), (4.0, 6.0)))]


def test_interpolation_is_linear_in_log_ripple_and_never_extrapolates():
    points = [(1.0, 10.0), (2.0, 8.0), (4.0, 6.0)]
    assert value_at_ripple(points, 2.0 * math.sqrt(2.0)) == pytest.approx(7.0, rel=1e-12)
    assert value_at_ripple(points, math.sqrt(2.0)) == pytest.approx(9.0, rel=1e-12)
    assert value_at_ripple(points, 4.0) == pytest.approx(6.0) and value_at_ripple(points, 1.0) == pytest.approx(10.0)
    assert value_at_ripple(points, 4.01) is None and value_at_ripple(points, 0.99) is None
    # not monotone in the parameter: the curve crosses ripple 3 twice, and the family's best there counts
    crossing = [(1.0, 10.0), (4.0, 6.0), (2.0, 3.0)]
    first = 10.0 - 4.0 * math.log(3.0) / math.log(4.0)
    second = 6.0 - 3.0 * (math.log(3.0) - math.log(4.0)) / (math.log(2.0) - math.log(4.0))
    assert value_at_ripple(crossing, 3.0) == pytest.approx(min(first, second)) == pytest.approx(second)
    with pytest.raises(ValueError, match="positive"):
        value_at_ripple(points, 0.0)


def test_a_better_front_wins_at_equal_ripple_by_the_rule():
    """A sits at B's ripple 2 sqrt 2 on every seed and tracks 1 lower than B's interpolated 7 + 0.1 seed: A better,
    its difference -1 +- the jitter; B there is the interpolated value, seed by seed."""
    b = family_b()
    ripple = {s: 2.0 * math.sqrt(2.0) * (1 + 0.01 * s) for s in SEEDS}
    a = level("A", "A1", 1.0, ripple, {s: 6.0 + 0.1 * s + JITTER[s] for s in SEEDS})
    c = equal_ripple(a, b, "track", "ripple")
    assert c.reached == c.seeds == len(SEEDS)
    for s in SEEDS:
        assert c.b_at_ripple[s] == pytest.approx(7.0 + 0.1 * s, rel=1e-12)
    assert c.comparison is not None
    assert c.comparison.mean_difference == pytest.approx(-1.0 + sum(JITTER.values()) / len(SEEDS), rel=1e-12)
    holm([c.comparison])
    assert c.outcome == "a better"
    # the same A, a hair above B's interpolation (inside 5 % of the smaller mean): equivalent
    close = level("A", "A2", 2.0, ripple, {s: 7.0 + 0.1 * s + 0.01 * JITTER[s] for s in SEEDS})
    e = equal_ripple(close, b, "track", "ripple")
    holm([e.comparison])
    assert e.outcome == "equivalent"


def test_outside_bs_range_b_cannot_reach_that_ripple():
    b = family_b()
    beyond = level("A", "A3", 3.0, {s: 5.0 for s in SEEDS}, {s: 1.0 for s in SEEDS})
    c = equal_ripple(beyond, b, "track", "ripple")
    assert c.reached == 0 and c.comparison is None and c.outcome == OUT_OF_RANGE
    # in range on every seed but one: still not compared (no pairing over a chosen subset of seeds)
    edge = level("A", "A4", 4.0, {s: (3.9 if s != 10 else 4.5) for s in SEEDS}, {s: 1.0 for s in SEEDS})
    c = equal_ripple(edge, b, "track", "ripple")
    assert (c.reached, c.seeds, c.outcome) == (9, 10, OUT_OF_RANGE)


def test_fronts_name_the_optimal_levels_holm_and_the_lead():
    """Family A tracks 1 below B at every ripple B reaches: A leads over B's range and beyond it is not compared; B's
    levels are each beaten at their ripple by A; the point P (one level) is compared, never compared against."""
    b = family_b()
    on_b = {r: 10.0 - 2.0 * math.log2(r) for r in (1.5, 2.5, 8.0)}  # B's curve, extended to 8 for A3
    a = [level("A", f"A{k}", float(k), {s: r * (1 + 0.01 * s) for s in SEEDS},
               {s: on_b[r] - 1.0 + 0.1 * s + JITTER[s] for s in SEEDS}) for k, r in enumerate(on_b, start=1)]
    p = [level("P", "P", math.nan, {s: 2.0 * (1 + 0.01 * s) for s in SEEDS}, {s: 9.0 + 0.1 * s for s in SEEDS})]
    f = fronts({"A": a, "B": b, "P": p}, ("track",), "ripple")
    assert all(c.b_family != "P" for c in f.comparisons)
    adjusted = [c.comparison.adjusted_p for c in f.comparisons if c.comparison is not None]
    assert adjusted and all(q is not None for q in adjusted)
    assert f.against("A3", "B", "track").outcome == OUT_OF_RANGE  # ripple 8 > B's 4
    assert f.against("A1", "B", "track").outcome == "a better"
    assert f.against("P", "B", "track").outcome == "b better"  # P tracks 9, B at ripple 2 tracks 8
    lead = {x.family: x for x in f.leads["track"]}
    assert set(lead) == {"A"} and lead["A"].labels == ["A1", "A2"] and lead["A"].beats == ["B"]
    assert lead["A"].low == pytest.approx(a[0].mean("ripple")) and lead["A"].high == pytest.approx(a[1].mean("ripple"))
    assert f.optimal["track"]["B"] == ["B0", "B1", "B2"]  # every level of a falling curve, by ripple
    # together, on the means: B0's ripple is the lowest of all; B1 and P lie above A1; B2 is optimal among the
    # means (no level both quieter and better), though A beats it at its own ripple
    assert f.joint["track"] == [("B", "B0"), ("A", "A1"), ("A", "A2"), ("B", "B2"), ("A", "A3")]
    assert f.against("B1", "A", "track").outcome == "b better" and f.against("B0", "A", "track").outcome == OUT_OF_RANGE


def test_front_levels_count_failures_and_keep_the_parameters_order():
    rows = [{"controller": "x=2", "seed": 1, "status": "ok", "track": "1.5", "ripple": "2"},
            {"controller": "x=2", "seed": 2, "status": "failed", "track": "nan", "ripple": "nan"},
            {"controller": "x=1", "seed": 1, "status": "ok", "track": "2.5", "ripple": "1"}]
    levels = front_levels(rows, "X", {"x=1": 1.0, "x=2": 2.0}, ("track", "ripple"))
    assert [lv.label for lv in levels] == ["x=1", "x=2"]
    assert (levels[1].runs, levels[1].failed, levels[1].values["track"]) == (2, 1, {1: 1.5})
    with pytest.raises(ValueError, match="no run of the level 'x=3'"):
        front_levels(rows, "X", {"x=3": 3.0}, ("track",))


# ---- the study's families ---------------------------------------------------------------------------------------
def _ssv(path: Path) -> dict[str, float]:
    tree = etree.parse(str(path))
    out = {}
    for p in tree.iter("{*}Parameter"):
        value = next(iter(p))
        out[p.get("name")] = value.get("value")
    return out


@pytest.mark.parametrize("quick", [False, True])
def test_the_families_pair_with_pareto_realistic(quick):
    plan = study_plan(quick)
    ismc = plan.part("pareto_realistic")
    for family, (system, name) in FRONT_FAMILIES.items():
        part = plan.part(name)
        assert part.system == system and part.stop_time == ismc.stop_time and part.fixed == ismc.fixed
        assert dict(part.axes)["seed"] == dict(ismc.axes)["seed"]
        levels = dict(part.axes)["controller"]
        assert set(levels) == set(part.meaning)
        assert len(levels) == (1 if family == "INDI" else 2 if quick else 6 if family != "ISMC" else 7)


def test_the_pid_family_passes_through_the_matched_pid():
    """The level at matched_lambda() (105 1/s) carries the shipped matched PID's gains and filter, and every level's
    kD, kP, kI are model §16's k1 + lambda, k2 + lambda k1, lambda k2 on Table 2's surfaces (k1 = 5, k2 = 2)."""
    assert matched_lambda() == pytest.approx(105.0)
    levels = dict(study_plan(False).part("front_pid").axes)["controller"]
    matched = levels[f"PID lambda={matched_lambda():g}"]
    shipped = _ssv(REPO / "ssp" / "parameters" / "PidAttitudeController-matched-realistic.ssv")
    for axis in ("phi", "theta", "psi"):
        for gain in ("kP", "kD", "kI"):
            assert matched[f"AttitudeController.{gain}_{axis}"] == pytest.approx(float(shipped[f"{gain}_{axis}"]))
    assert matched["AttitudeController.omega_f"] == pytest.approx(float(shipped["omega_f"]))
    for label, values in levels.items():
        lam = float(label.split("=")[1])
        assert values["AttitudeController.kD_phi"] == pytest.approx(5.0 + lam)
        assert values["AttitudeController.kP_phi"] == pytest.approx(2.0 + 5.0 * lam)
        assert values["AttitudeController.kI_phi"] == pytest.approx(2.0 * lam)
    lambdas = sorted(float(k.split("=")[1]) for k in levels)
    assert lambdas[0] <= 20.0 and lambdas[-1] >= 300.0
    assert pid_family([matched_lambda()])[f"PID lambda={matched_lambda():g}"] == matched


def test_each_lqg_level_is_design_lqgs_and_they_run_slow_to_fast():
    levels = dict(study_plan(False).part("front_lqg").axes)["controller"]
    system = project.system_path("RealisticLqg")
    gains, crossovers = [], []
    for c in FRONT_LQG_COMMAND:
        result = design_lqg(system, weights=LqgWeights(command_tolerance=c))
        expected = {f"AttitudeController.{k}": v for k, v in parameter_values(result.design).items()}
        assert levels[f"LQG c={c:g}"] == pytest.approx(expected, rel=1e-12)
        gains.append(expected["AttitudeController.k_e_phi"])
        crossovers.append(result.margins[0].crossover_rad_s)
    assert gains == sorted(gains) and crossovers == sorted(crossovers)  # a looser command weight: a faster loop
    # the default tolerance (2 rad/s^2) is the shipped design, parameters/Lqg.ssv
    shipped = _ssv(REPO / "ssp" / "parameters" / "Lqg.ssv")
    default = levels["LQG c=2"]
    for name in ("k_e_phi", "k_e_dot_phi", "k_m_phi", "k_int_phi", "l_a_angle_phi"):
        assert default[f"AttitudeController.{name}"] == pytest.approx(float(shipped[name]), rel=1e-9)


def test_the_sta_levels_set_l_on_every_axis():
    part = study_plan(False).part("front_sta")
    for label, values in dict(part.axes)["controller"].items():
        L = part.meaning[label]["L"]
        assert values == {f"AttitudeController.L_{a}": L for a in ("phi", "theta", "psi")}
    Ls = sorted(m["L"] for m in part.meaning.values())
    assert Ls[0] <= 1.0 and 10.0 in Ls and Ls[-1] >= 100.0


def test_the_verdict_names_who_leads_where_from_the_numbers():
    """The report's sentence for the synthetic fronts: A leads over its two levels' ripple range, beating B; with B
    alone against a copy of itself nothing leads."""
    from orchestrator.outputs.study_report import iso_verdict
    from orchestrator.studies.findings import POSITION

    def as_position(lv: FrontLevel) -> FrontLevel:
        return FrontLevel(lv.family, lv.label, lv.parameter, {POSITION: lv.values["track"],
                                                             "rotor_ripple_amplitude_rad_s": lv.values["ripple"]},
                          lv.runs, lv.failed)

    b = [as_position(lv) for lv in family_b()]
    a = [as_position(level("A", f"A{k}", float(k), {s: r * (1 + 0.01 * s) for s in SEEDS},
                           {s: 10.0 - 2.0 * math.log2(r) - 1.0 + 0.1 * s + JITTER[s] for s in SEEDS}))
         for k, r in enumerate((1.5, 2.5), start=1)]
    f = fronts({"A": a, "B": b}, (POSITION,), "rotor_ripple_amplitude_rad_s")
    text = iso_verdict(f)[0]
    low, high = a[0].mean("rotor_ripple_amplitude_rad_s"), a[1].mean("rotor_ripple_amplitude_rad_s")
    assert text.startswith("**Position RMSE at equal ripple:** A leads from ")
    assert f"from {low:.3g} to {high:.3g} rad/s" in text and "better than B at equal ripple" in text
    assert "Beaten somewhere at their own ripple: B." in text
    same = [FrontLevel("C", lv.label.replace("B", "C"), lv.parameter, lv.values, lv.runs, lv.failed) for lv in b]
    quiet = iso_verdict(fronts({"B": b, "C": same}, (POSITION,), "rotor_ripple_amplitude_rad_s"))[0]
    assert "no controller leads" in quiet
