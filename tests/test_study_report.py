"""The study's wording (orchestrator/outputs/study_report.py) and its numbers (orchestrator/studies/findings.py) on
synthetic outcomes: every branch of every sentence that states a result, fed numbers whose verdict is known, and
the contradictions of issue 24 (a category against its detail, claim 1 in the paper's own setting, a winner named
for pairs it did not win, one rule in both worlds)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orchestrator.outputs import study_report as sr
from orchestrator.studies import findings as fd
from orchestrator.studies.compare import Case, Outcome
from orchestrator.studies.feedforward import FeedforwardLoop, Prediction
from orchestrator.studies.statistics import Estimate, holm, mean_ci

RNG = np.random.default_rng(24)
SEEDS = list(range(1, 21))
COMMON = RNG.normal(0.0, 0.05, len(SEEDS))  # what every controller shares on a seed (a strong gust is strong for all)


def _rows(condition: str, controller: str, mean: float, spread: float = 1e-3, metric: str = fd.ATTITUDE,
          common: np.ndarray | None = None, seeds=SEEDS, **extra) -> list[dict]:
    """Seeded runs whose metric is mean + a seed-shared part (common) + a little of their own."""
    shared = common if common is not None else np.zeros(len(seeds))
    own = RNG.normal(0.0, spread, len(seeds))
    return [{"condition": condition, "controller": controller, "seed": s, "status": "ok", metric: mean + c + o, **extra}
            for s, c, o in zip(seeds, shared, own)]


def _pool(means: dict[str, float], condition: str = "nominal", metric: str = fd.ATTITUDE, spread: float = 1e-3) -> fd.Pool:
    rows = []
    for controller, m in means.items():
        rows += _rows(condition, controller, m, spread, metric=metric, common=COMMON)
    return fd.Pool(rows)


def _exact(means: dict[str, float], condition: str = "ideal, paper-literal", metric: str = fd.ATTITUDE) -> fd.Pool:
    """A deterministic world: one run each."""
    return fd.Pool([{"condition": condition, "controller": c, "seed": 0, "status": "ok", metric: m}
                    for c, m in means.items()])


# ---- the paired claims: one branch per outcome ----------------------------------------------------------------------
@pytest.mark.parametrize("means, outcome, word, ranking", [
    ({"sign": 1.00, "sat": 1.10, "tanh": 1.10}, "holds", "**holds**", "sign better than sat and tanh"),
    ({"sign": 1.00, "sat": 1.10, "tanh": 1.01}, "holds in part", "**holds in part**",
     "sign better than sat; equivalent to tanh"),
    ({"sign": 1.00, "sat": 1.01, "tanh": 0.995}, "equivalent", "**equivalent within 5 %**",
     "sign equivalent to sat and tanh"),
    ({"sign": 1.10, "sat": 1.00, "tanh": 1.10}, "does not hold", "**does not hold**",
     "sign worse than sat; equivalent to tanh"),
    ({"sign": 1.10, "sat": 1.00, "tanh": 1.00}, "the reverse", "**the reverse holds**", "sign worse than sat and tanh"),
    ({"sign": 1.05, "sat": 0.90, "tanh": 1.20}, "mixed", "**mixed**", "sign better than tanh; worse than sat"),
])
def test_every_outcome_of_a_paired_claim_has_its_words(means, outcome, word, ranking):
    pool = _pool(means)
    v = fd.versus(pool, "nominal", ["sign"], ["sat", "tanh"], fd.ATTITUDE)
    assert v.outcome == outcome
    text = sr.versus_text(v)
    assert text.startswith(word + " on the attitude RMSE: " + ranking + " (")
    for p in v.pairs:  # the numbers in the sentence are the paired differences in % of the smaller mean
        assert sr.pair_text(p) in text
        assert f"{p.a} - {p.b} {100 * p.relative:+.2g} %" in text


def test_an_undecided_pair_is_named_so():
    """A difference near the margin with a wide interval: the rule decides neither way."""
    rows = _rows("nominal", "sign", 1.05, spread=0.05) + _rows("nominal", "sat", 1.0, spread=0.05)
    pool = fd.Pool(rows)
    v = fd.versus(pool, "nominal", ["sign"], ["sat"], fd.ATTITUDE)
    assert v.outcome == "undecided" and v.pairs[0].decision == "undecided"
    assert sr.versus_text(v).startswith("**undecided** on the attitude RMSE: sign undecided against sat")


def test_a_claim_without_runs_is_not_checked():
    v = fd.versus(_pool({"sign": 1.0}), "nominal", ["sign"], ["sat"], fd.ATTITUDE)
    assert v.outcome == "missing" and sr.versus_text(v).startswith("**not checked (runs missing)**")
    assert sr.versus_context("x", v).verdict == "not checked"


def test_claim_one_in_the_papers_own_setting_reads_per_pair():
    """Issue 24: sign is the best of the five as printed (1.005 deg against sat's 1.048, within 5 %); the all-pairs rule
    said 'not distinguishable'. Per pair it holds in part: better than quasi, tanh and erf, equivalent to sat."""
    pool = _exact({"sign": 1.005, "sat": 1.048, "quasi": 1.115, "tanh": 1.892, "erf": 1.87})
    c = fd.claims(pool, "ideal, paper-literal", (fd.ATTITUDE,), ("u2_tv_rate",))
    v = c.sign_tracks[fd.ATTITUDE]
    assert v.outcome == "holds in part"
    assert sr.ranking_text(v) == "sign better than quasi, tanh and erf; equivalent to sat"
    assert fd.best_set(pool, "ideal, paper-literal", list(fd.ISMC), fd.ATTITUDE) == ["sign", "sat"]
    assert all(p.difference is None and p.p in (0.0, 1.0) for p in v.pairs)  # exact: one run each


def test_a_group_claim_names_who_beat_whom():
    """Issue 24: 'erf and tanh better:' was printed where they beat only quasi. Per pair: sat is equivalent to both,
    quasi worse than both."""
    pool = _pool({"sat": 1.0, "quasi": 1.10, "tanh": 1.005, "erf": 0.998})
    v = fd.versus(pool, "nominal", ["sat", "quasi"], ["tanh", "erf"], fd.ATTITUDE)
    assert v.outcome == "does not hold"
    text = sr.ranking_text(v)
    assert text == ("sat equivalent to tanh; sat equivalent to erf; quasi worse than tanh; quasi worse than erf")
    assert "erf and tanh better" not in sr.versus_text(v)


def test_a_category_never_contradicts_its_detail():
    """Issue 24: 'In gusts sign holds attitude best' was filed under 'does not hold' while its detail said 'holds in
    part'. The verdict is now the contexts' own, and the sentence starts with it."""
    pool = _pool({"sign": 1.0, "sat": 1.01, "quasi": 1.2, "tanh": 1.1, "erf": 1.005}, "wind")
    v = fd.versus(pool, "wind", ["sign"], ["sat", "quasi", "tanh", "erf"], fd.ATTITUDE)
    row = sr.ClaimRow('"In gusts sign holds the attitude best"', (sr.best_context("wind", v),))
    assert v.outcome == "holds in part" and row.verdict == "holds in part"
    assert sr.claim_sentence(row).startswith('**"In gusts sign holds the attitude best"**: holds in part. wind: '
                                             "**holds in part**")
    beaten = fd.versus(_pool({"sign": 1.2, "sat": 1.0}, "wind"), "wind", ["sign"], ["sat"], fd.ATTITUDE)
    assert sr.best_context("wind", beaten).verdict == "does not hold"


@pytest.mark.parametrize("verdicts, verdict, head", [
    (["holds", "holds"], "holds", "holds."),
    (["does not hold", "does not hold"], "does not hold", "does not hold."),
    (["holds", "does not hold"], "depends on the conditions",
     "depends on the conditions (holds: A; does not hold: B)."),
    (["not checked", "not checked"], "not checked", "not checked."),
    (["holds in part", "not checked"], "holds in part", "holds in part."),
])
def test_one_verdict_per_claim_from_its_contexts(verdicts, verdict, head):
    contexts = tuple(sr.Context(w, v, f"numbers of {w}" if v != "not checked" else "") for w, v in zip("AB", verdicts))
    row = sr.ClaimRow("the claim", contexts, "the physics.")
    assert row.verdict == verdict
    text = sr.claim_sentence(row)
    assert text.startswith(f"**the claim**: {head}")
    assert text.endswith("*Why*: the physics.") == (verdict != "not checked")  # no physics for what was not checked
    for c in contexts:
        assert (f"{c.where}: numbers of {c.where}." in text) == (c.verdict != "not checked")


def test_holm_can_leave_a_claim_undecided():
    """A pool's comparisons are one family: a claim whose raw p passes but whose adjusted p does not is undecided."""
    rows = []
    for k, mean in enumerate((1.0, 1.062, 1.3, 1.4, 1.5, 1.6, 1.7)):
        rows += _rows("nominal", f"c{k}", mean, spread=0.012, common=COMMON)
    pool = fd.Pool(rows)
    made = [pool.paired(("nominal", f"c{k}"), ("nominal", "c0"), fd.ATTITUDE) for k in range(1, 7)]
    near = made[0]
    raw = near.decision
    holm(pool.family)
    assert near.adjusted_p >= near.p
    if near.p < 0.05 <= near.adjusted_p:
        assert raw != "undecided" and near.decision == "undecided"
    assert all(c.decision == "b better" for c in made[1:])  # far beyond the margin: decided after the correction too


def test_claim_five_from_the_unbeaten_sets():
    assert sr.best_text(["sat", "quasi"], ["sat", "quasi", "tanh"])[0] == "holds"
    assert sr.best_text(["sat", "quasi", "tanh"], ["sat", "quasi", "tanh"]) == \
        ("holds in part", "sat, quasi and tanh are all unbeaten in both")
    assert sr.best_text(["sign", "sat"], ["sat"]) == ("holds in part", "unbeaten in both: sat")
    word, text = sr.best_text(["sign"], ["quasi"])
    assert word == "does not hold" and text.startswith("unbeaten in both are none")


def test_a_failed_run_leaves_its_seed_out_and_is_counted():
    rows = _rows("nominal", "sat", 1.0, common=COMMON) + _rows("nominal", "sign", 1.1, common=COMMON)
    rows[3] = dict(rows[3], status="diverged", **{fd.ATTITUDE: math.nan})
    pool = fd.Pool(rows)
    assert len(pool.failures("nominal", "sat")) == 1 and pool.runs("nominal", "sat") == 20
    assert pool.estimate("nominal", "sat", fd.ATTITUDE).n == 19
    assert pool.paired(("nominal", "sign"), ("nominal", "sat"), fd.ATTITUDE).n == 19


# ---- contexts of our own claims ------------------------------------------------------------------------------------
def _front(best_width: float) -> fd.WidthFront:
    rows = []
    for w, mean in ((1e-3, 1.10 if best_width != 1e-3 else 1.0), (0.3, 1.0 if best_width == 0.3 else 1.1)):
        rows += _rows("nominal", f"sat w={w:g}", mean, common=COMMON)
    pool = fd.Pool(rows)
    points = [fd.WidthPoint(w, f"sat w={w:g}", pool.estimate("nominal", f"sat w={w:g}", fd.ATTITUDE), None, 0)
              for w in (1e-3, 0.3)]
    best = min(points, key=lambda p: p.attitude.mean)
    against = {p.label: pool.paired(("nominal", p.label), ("nominal", best.label), fd.ATTITUDE,
                                    (f"w = {p.width:g}", f"w = {best.width:g}")) for p in points if p is not best}
    return fd.WidthFront(points, best, against)


@pytest.mark.parametrize("ideal, realistic, held", [(7e-4, 0.3, ("holds", "does not hold")),
                                                     (7e-4, 1e-3, ("holds", "holds")),
                                                     (0.01, 0.3, ("does not hold", "does not hold"))])
def test_the_onset_claim_in_each_world(ideal, realistic, held):
    ctx = sr.onset_contexts(ideal, 5.03e-4, _front(realistic))
    assert tuple(c.verdict for c in ctx) == held
    assert f"sat's best attitude at w = {ideal:g}, {sr.num(ideal / 5.03e-4)} times the onset" in ctx[0].detail
    assert ("at w = 0.001: w = 0.001 - w = 0.3 " in ctx[1].detail) == (realistic == 0.3)
    assert sr.onset_contexts(None, 5e-4, fd.WidthFront([], None, {})) == []


def _share(world, cond, axis, share, predicted=0.243):
    return fd.IntegralShare(world, cond, axis, 1.0e-5, 1.3e-5, share, predicted, 0.419)


def test_the_integral_claim_in_each_world_and_axis():
    ideal = [_share("ideal", "inertia +20 %", "yaw", 0.24), _share("ideal", "inertia -20 %", "yaw", 0.25)]
    absorbs = [_share("realistic", "inertia +20 %", "roll", mean_ci([0.6, 0.62, 0.61]))]
    mixed = [_share("realistic", "inertia +20 %", "yaw", mean_ci([0.2, 0.9, 0.5]))]
    ctx = {c.where: c for c in sr.integral_contexts([*ideal, *absorbs, *mixed, _share("ideal", "mass +20 %", "yaw", 0.9)])}
    assert ctx["ideal, yaw"].verdict == "does not hold"
    assert ctx["ideal, yaw"].detail == ("k2 removes 24 % (inertia +20 %), 25 % (inertia -20 %) of the error signal; the "
                                        "surface predicts 24 %")
    assert ctx["realistic, roll"].verdict == "holds" and ctx["realistic, yaw"].verdict == "undecided"
    why = sr.why_integral(ideal)
    assert "yaw 24-25 % measured against 24 % predicted at 0.419 rad/s" in why and "sqrt(k2) = 1.41 rad/s" in why
    assert sr.why_integral([]) == ""


def test_the_premise_against_the_matched_pid():
    for means, verdict in (({"sat": 1.0, "PID matched": 0.5}, "does not hold"),
                           ({"sat": 1.0, "PID matched": 1.5}, "holds"), ({"sat": 1.0, "PID matched": 1.01}, "holds")):
        pool = _pool(means)
        p = pool.paired(("nominal", "PID matched"), ("nominal", "sat"), fd.ATTITUDE)
        c = sr.premise_context("CG", p)
        assert c.verdict == verdict and c.detail == sr.pair_text(p)


def _lambda1(condition, kind, l1, width, att, rotor, spread, vs=None):
    est = lambda v: Estimate(v, v * 0.98, v * 1.02, 0.01, 20, 0.95)  # noqa: E731
    return fd.Lambda1Point(condition, kind, l1, width, f"{kind}, lambda1={l1:g}", est(att), est(rotor), spread, vs, 0,
                           7.5e-3 * l1)


def test_lambda1_margin_against_gain():
    """The fixed-lambda arm keeps its linear gain only while s stays in its layer: with the noise off it does, with
    it on it does not; the gain at the measured spread is the random-input one; the rotor cost is stated."""
    pool = _pool({"a": 0.3, "b": 1.0})
    better = pool.paired(("nominal", "a"), ("nominal", "b"), fd.ATTITUDE, ("lambda1 = 4", "lambda1 = 1"))
    pts = [_lambda1("torque gusts", "sat, fixed lambda", 4.0, 0.04, 0.34, 4.8, 0.068, better),
           _lambda1("torque gusts, no noise", "sat, fixed lambda", 4.0, 0.04, 0.30, 1.0, 0.01, better),
           _lambda1("torque gusts", "sign", 1.0, None, 1.66, 3.7, 0.061),
           _lambda1("torque gusts", "sign", 4.0, None, 0.33, 10.1, 0.068)]
    assert pts[1].gain == pytest.approx(5 + 4 * math.erf(0.04 / (math.sqrt(2) * 0.01)) / 0.04)
    assert pts[1].linear_gain == pytest.approx(105.0) and math.isnan(pts[2].linear_gain)
    text = sr.why_lambda1(pts)
    assert "torque gusts: s spreads by 0.068 rad/s, beyond its layer w = 0.04" in text
    assert "torque gusts, no noise: s spreads by 0.01 rad/s, inside its layer w = 0.04" in text
    assert "sign's rotor-speed ripple goes from 3.7 to 10.1 rad/s from lambda1 = 1 to 4" in text
    ctx = sr.lambda1_contexts(pts)
    assert [c.verdict for c in ctx] == ["holds", "holds"] and ctx[0].detail.startswith("lambda1 = 4 against 1: ")
    assert sr.why_lambda1([]) == ""


def test_far_apart_means_read_as_a_ratio_and_table_cells_as_lower_or_higher():
    p = _exact({"sat": 2e-4, "sign": 13.9}).paired(("ideal, paper-literal", "sat"), ("ideal, paper-literal", "sign"),
                                                    fd.ATTITUDE)
    assert sr.pair_text(p) == "sat / sign = 1.44e-05 x: sat better"
    assert sr.change_text(p) == "= 1.44e-05 x (lower)"
    near = _exact({"a": 1.0, "b": 1.2}).paired(("ideal, paper-literal", "a"), ("ideal, paper-literal", "b"), fd.ATTITUDE)
    assert sr.pair_text(near) == "a - b -20 %: a better" and sr.change_text(near) == "-20 % (lower)"


def test_comparison_context_words_each_decision():
    for means, verdict in (({"a": 0.5, "b": 1.0}, "holds"), ({"a": 1.0, "b": 0.5}, "the reverse"),
                           ({"a": 1.0, "b": 1.01}, "equivalent")):
        pool = _pool(means)
        assert sr.comparison_context("x", pool.paired(("nominal", "a"), ("nominal", "b"), fd.ATTITUDE), "c").verdict == verdict
    assert sr.comparison_context("x", None, "c").verdict == "not checked"


# ---- the physics sentences ----------------------------------------------------------------------------------------
def test_why_spread_gives_the_random_input_gains():
    outside = sr.why_spread(0.047, 0.01)
    assert "spreads by 0.047 rad/s (RMS), 4.7 times the layer" in outside
    sat = 5 + math.erf(0.01 / (math.sqrt(2) * 0.047)) / 0.01
    assert f"sat's random-input gain is lambda2 + lambda1 N = {sr.num(sat)} 1/s" in outside
    assert f"sign's {sr.num(5 + math.sqrt(2 / math.pi) / 0.047)} 1/s" in outside
    inside = sr.why_spread(0.004, 0.01)
    assert "inside the layer w = 0.01" in inside
    assert sr.why_spread(None) == "" and sr.why_spread(0.0) == ""


def _ideal(gains: dict[str, float], attitude: dict[str, float]) -> fd.IdealComparison:
    runs = {f: Outcome(Case(f, None if f == "sign" else 0.01, 1e-3), "", "ok",
                       metrics={"rmse_attitude_rad": a}) for f, a in attitude.items()}
    return fd.IdealComparison("paper-literal", "x", runs, gains)


def test_why_gain_separates_the_gain_from_the_shape():
    printed = _ideal({"sat": 105, "quasi": 105, "tanh": 6, "erf": 6.128}, {"sat": 1, "quasi": 1, "tanh": 2, "erf": 2})
    confound = sr.why_gain(printed, _ideal({}, {"sat": 1.0, "quasi": 1.0, "tanh": 1.01, "erf": 1.009}))
    assert "tanh 6, erf 6.128 1/s" in confound and "within 1 % of sat" in confound and "the width confound" in confound
    shapes = sr.why_gain(printed, _ideal({}, {"sat": 1.0, "tanh": 1.2, "erf": 1.2}))
    assert "still track 20 % from sat: the shapes matter too" in shapes
    assert "tracks 10 % worse than sat" in sr.why_gain(printed, _ideal({}, {"sat": 1.0, "quasi": 1.1, "tanh": 1.0,
                                                                             "erf": 1.0}))
    assert sr.why_gain(None, printed) == "" and sr.why_gain(printed, _ideal({}, {"sat": 1.0})) == ""


def test_why_width_compares_the_best_widths():
    wider = sr.why_width(5e-4, 1e-3, 0.1, 5.07, 11.5, 20)
    assert "best attitude tracking is at w = 0.001 (2 times the onset 0.0005)" in wider
    assert "5.07 deg of phase margin" in wider and "Ms = 11.5" in wider and "100 times wider" in wider
    assert sr.why_width(5e-4, 1e-3, 1e-3, 5.07, 11.5, 20).endswith("the best width is still w = 0.001.")
    assert sr.why_width(5e-4, None, 0.1, 5, 11, 20) == ""


def _noise(dominant: str | None) -> fd.NoisePaths:
    return fd.NoisePaths([], 30.0, dominant, 0.62 if dominant else math.nan)


def test_why_matched_and_why_chattering():
    beyond = sr.why_matched(0.0191, 0.047)
    assert "2.55 times I lambda1" in beyond and "(Delta/I - lambda1)/lambda2 = 0.309 rad/s" in beyond
    assert "slow pole -0.438 1/s" in beyond and "s spreads by 0.047 rad/s" in beyond
    within = sr.why_matched(5e-3, None)
    assert within.startswith("a matched torque of 0.005 N m is within I lambda1 = 0.0075 N m") and "spreads" not in within
    assert sr.why_matched(0.0, None) == ""
    text = sr.why_chattering(1.01e5, 1.02, 1.06, _noise("no velocity noise"))
    assert "1.01e+05 times sat's" in text and "no velocity noise removes 62 %" in text
    assert sr.why_chattering(1e5, 3.0, 5.0, None).endswith("rotor-speed ripple 5 times.")
    assert sr.why_chattering(math.nan, 1, 1, None) == ""


def _prediction(ripple: float) -> Prediction:
    return Prediction(FeedforwardLoop(), 50.0, 0.02, 6e-4, 4e-4, 4e-4, ripple)


def test_noise_findings_name_the_dominant_path_from_the_numbers():
    est = lambda v: Estimate(v, v * 0.99, v * 1.01, 0.0, 20, 0.95)  # noqa: E731
    all_rows = _rows("all sensors", "sat", 0.015, metric=fd.TORQUE_RIPPLE, spread=1e-4)
    pool = fd.Pool(all_rows + _rows("no velocity noise", "sat", 0.004, metric=fd.TORQUE_RIPPLE, spread=1e-4)
                   + _rows("no attitude noise", "sat", 0.0148, metric=fd.TORQUE_RIPPLE, spread=1e-4))
    cases = [fd.NoiseCase("all sensors", "all sensors", 30.0, {fd.TORQUE_RIPPLE: est(0.015)}, {}, _prediction(0.0146)),
             fd.NoiseCase("all sensors, omega_f 100", "all sensors", 100.0, {fd.TORQUE_RIPPLE: est(0.06)}, {}, None)]
    for sensors in ("no velocity noise", "no attitude noise"):
        cases.append(fd.NoiseCase(sensors, sensors, 30.0, {fd.TORQUE_RIPPLE: est(pool.mean(sensors, "sat", fd.TORQUE_RIPPLE))},
                                  {fd.TORQUE_RIPPLE: pool.paired((sensors, "sat"), ("all sensors", "sat"), fd.TORQUE_RIPPLE)},
                                  None))
    d = cases[2].against_all[fd.TORQUE_RIPPLE]
    paths = fd.NoisePaths(cases, 30.0, "no velocity noise", -d.mean_difference / d.b_mean)
    lines = sr.noise_findings(paths)
    assert lines[0].startswith(f"The dominant path: no velocity noise removes {100 * paths.dominant_share:.2g} % of the "
                               "roll-torque ripple at omega_f = 30 rad/s")
    assert "The fix (omega_f 100 -> 30 rad/s), all sensors: roll-torque ripple 60 -> 15 mN m" in lines[1]
    assert "predicts the ripple of 1 of these cases at 0.97 times the measured" in lines[-1]
    assert lines[0].endswith("more than any other change of one or two sensor groups (the rule: a better).")
    assert sr.noise_findings(_noise(None))[0] == "No change of the sensors lowers the roll-torque ripple."


def test_effects_table_marks_the_rules_decision():
    rows = []
    for cond, dk in (("nominal", 0.0), ("corner", 0.10), ("near", 0.01)):
        rows += _rows(cond, "sat", 1.0 + dk, common=COMMON)
    pool = fd.Pool(rows)
    effects = [fd.effect(pool, c, "sat", fd.ATTITUDE) for c in ("corner", "near")]
    table = sr.effects_table(effects)
    assert table[0] == "| condition | sat |"
    d = effects[0].difference
    assert table[2] == (f"| corner | {100 * d.mean_difference / d.b_mean:+.3g} % [{100 * d.difference.low / d.b_mean:+.3g}, "
                        f"{100 * d.difference.high / d.b_mean:+.3g}] |")  # beyond the margin: no mark
    assert table[3].startswith("| near | +") and table[3].endswith("(≈) |")
    assert effects[0].relative == pytest.approx(0.10, abs=0.01)


def test_check_lines_compare_like_with_like():
    points = [fd.CheckPoint(0.02, 3e-4, False, 5.5e-4, 1.03, 2.0, "oscillates", True),
              fd.CheckPoint(0.05, 7e-4, True, 6.7e-4, 0.9996, 0.9, "oscillates", False),
              fd.CheckPoint(0.05, 1e-2, True, 6.7e-4, 0.9996, 1e-4, "failed", None)]
    cycle = fd.SignCycle(0.02, 47.5, 7.1e-4, (31.25, 500.0), 41.7, 8.9e-4, 41.0, 7.0e-4, 9.0e-4)
    text = "\n".join(sr.check_lines(fd.MotorCheck(points, [cycle])))
    assert "agree at 1 of 2 points: not at w = 0.0007, tau_m = 50 ms" in text and "| **no** |" in text
    assert "| 20 | 47.5 | 0.00071 | 0.0007 | 41.7 | 0.00089 | 0.0009 | 41 | 31.2-500 |" in text
    assert "the describing function's fundamental is +1.4 % off the measured one; the exact cycle's peak -1.1 % off" in text


def test_the_ideal_fronts_sentences():
    def point(fn, w, l1, att, tv, regime="smooth"):
        return fd.FrontPoint(fn, w, l1, 5 + l1 / w, att, tv, regime)

    pts = [point("sat", 5e-4, 1.0, 1e-4, 11.0, "chatters"), point("sat", 1e-3, 1.0, 1.0e-4, 2.0e-4),
           point("sat", 1e-2, 1.0, 1.2e-4, 2.1e-4), point("tanh", 1e-3, 1.0, 1.001e-4, 2.0e-4),
           point("tanh", 1e-2, 1.0, 1.3e-4, 2.1e-4)]
    sign = {1.0: point("sign", math.nan, 1.0, 1.5e-4, 15.0, "chatters")}
    best = {(1.0, "sat"): pts[1], (1.0, "tanh"): pts[3]}
    fr = fd.IdealFronts(pts, sign, {1.0: 5.03e-4}, best, 0.001, 0.004)
    f = fd.Findings(None, None, [], None, {}, fr, [], None, {}, [], [], [], None)
    lines = sr.fronts_lines(f)
    assert lines[0].startswith("lambda1 = 1 (onset 0.000503 rad/s): the best attitude among the smooth runs is at "
                               "w = 0.001 for sat and tanh (0.00573-0.00574 deg, 1.99 times the onset); every run at "
                               "w <= 0.0005 chatters (1 runs)")
    assert "TV rate of u2 of 0.0002-0.00021 N m/s" in lines[1] and "(11 N m/s, sign 15 N m/s)" in lines[1]


# ---- the summary, the README's block and the tables ---------------------------------------------------------------
SUMMARY = {"runs": 253, "failed": 0, "seeds": 3, "quick": True, "margin": 0.05, "alpha": 0.05, "family": 120,
           "claims": [{"claim": 'Claim 1, "sign tracks better" (position RMSE)', "verdict": "depends on the conditions",
                       "contexts": {"ideal, paper-literal": "equivalent", "nominal": "the reverse"}},
                      {"claim": "the other", "verdict": "holds", "contexts": {"realistic world": "holds"}}],
           "noise": {"dominant": "no velocity noise", "dominant_share": 0.62, "omega_f_before": 100.0,
                     "omega_f_after": 30.0, "ripple_mNm_before": 15.0, "ripple_mNm_after": 3.4,
                     "attitude_deg_before": 0.077, "attitude_deg_after": 0.061, "position_mm_before": 19.9,
                     "position_mm_after": 15.9, "commanded_deg_before": 0.116, "commanded_deg_after": 0.109},
           "integral": [{"world": "ideal", "condition": "inertia +20 %", "axis": "yaw", "share": 0.243,
                         "predicted": 0.243}],
           "margins": {"w0.01": {"phase_margin_deg": 30.97, "sensitivity_peak": 2.0}},
           "nominal": {"sat": {"position_mm": 15.9, "attitude_deg": 0.061, "rotor_ripple": None}}}


def test_the_summary_in_words_is_its_data_table_first():
    text = sr.summary_markdown(SUMMARY)
    lines = text.splitlines()
    assert lines[0] == sr.SUMMARY_BEGIN and lines[-1] == sr.SUMMARY_END and text.endswith("\n")
    assert "253 runs (the quick version: short flights, few seeds), 3 seeds per realistic condition" in text
    assert "The realistic world's 120 tests are Holm-corrected together at 5 %" in text
    assert "every run flies the same helix" in text
    table = [ln for ln in lines if ln.startswith("| ")]
    assert table[0] == "| claim | ideal, paper-literal | nominal | verdict |"  # the paper's claims, per context
    assert table[1] == '| Claim 1, "sign tracks better" (position RMSE) | equivalent within 5 % | the reverse holds ' \
                       '| **depends on the conditions** |'
    assert table[2] == "| claim | where it was checked | verdict |"  # our own claims, each where it was checked
    assert table[3] == "| the other | realistic world: holds | **holds** |"
    assert text.index("| claim |") < text.index("* **The noise enters")  # the table before the prose
    assert "No velocity noise removes 62 % of the roll-torque ripple" in text
    assert "Roll-torque ripple 15 -> 3.4 mN m; attitude RMSE against the noise-free command 0.077 -> 0.061 deg" in text
    assert "ideal yaw 24 % (inertia +20 %)" in text and "predicts 24 % on the yaw at the helix's frequencies" in text
    assert "w = 0.01: phase margin 30.97 deg" in text
    assert "sat 15.9 mm, 0.061 deg, - rad/s" in text
    assert sr.readme_block("intro\n" + text + "after\n") == text
    assert sr.readme_block("no block") is None


def test_plain_data_has_no_nan_and_no_numpy():
    data = sr.plain({"a": np.float64(1.5), "b": [math.nan, np.int64(3)], "c": {"d": math.inf}, "e": "x"})
    assert data == {"a": 1.5, "b": [None, 3], "c": {"d": None}, "e": "x"}
    assert type(data["a"]) is float and type(data["b"][1]) is int


def test_csv_cells_are_plain_numbers():
    """Issue 24: margins.csv held np.float64(41.67) in a number column."""
    from orchestrator.outputs.analysis_report import _cell as margins_cell

    for cell in (margins_cell, sr._cell):
        assert cell(np.float64(41.67)) == "41.67" and cell(np.int64(3)) == "3" and cell(np.bool_(True)) == "True"
        assert cell(0.1) == "0.1" and cell("sat") == "sat"
    assert margins_cell(math.nan) == "" and sr._cell(None) == ""
