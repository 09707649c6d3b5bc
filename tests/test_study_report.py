"""The study's wording (orchestrator/outputs/study_report.py, compare_report.py) and its statistics
(orchestrator/studies/findings.py) on synthetic outcomes: every branch of every sentence that states a result,
fed numbers whose verdict is known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orchestrator.outputs import compare_report as cr
from orchestrator.outputs import study_report as sr
from orchestrator.studies import findings as fd
from orchestrator.studies.compare import Case, Outcome
from orchestrator.studies.statistics import mean_ci

RNG = np.random.default_rng(16)
SEEDS = list(range(1, 21))


def _rows(condition: str, controller: str, mean: float, spread: float = 1e-3, metric: str = fd.ATTITUDE,
          common: np.ndarray | None = None, **extra) -> list[dict]:
    """20 seeded runs whose metric is mean + a seed-shared part (common) + a little of their own."""
    shared = common if common is not None else np.zeros(len(SEEDS))
    own = RNG.normal(0.0, spread, len(SEEDS))
    return [{"condition": condition, "controller": controller, "seed": s, "status": "ok", metric: mean + c + o, **extra}
            for s, c, o in zip(SEEDS, shared, own)]


COMMON = RNG.normal(0.0, 0.05, len(SEEDS))  # what every controller shares on a seed (a strong gust is strong for all)


def _pool(means: dict[str, float], condition: str = "nominal", metric: str = fd.ATTITUDE) -> fd.Pool:
    rows = []
    for controller, m in means.items():
        rows += _rows(condition, controller, m, metric=metric, common=COMMON)
    return fd.Pool(rows)


# ---- the paired claims: one branch per outcome ----------------------------------------------------------------------
@pytest.mark.parametrize("means, outcome, word", [
    ({"sign": 1.00, "sat": 1.10, "tanh": 1.10}, "holds", "**holds**"),
    ({"sign": 1.00, "sat": 1.10, "tanh": 1.0}, "partly", "**holds in part**"),
    ({"sign": 1.00, "sat": 1.0, "tanh": 1.0}, "tie", "**not distinguishable**"),
    ({"sign": 1.10, "sat": 1.00, "tanh": 1.10}, "partly reverse", "**does not hold**"),
    ({"sign": 1.10, "sat": 1.00, "tanh": 1.00}, "reverse", "**does not hold (the reverse)**"),
    ({"sign": 1.05, "sat": 1.00, "tanh": 1.10}, "mixed", "**mixed**"),
])
def test_every_outcome_of_a_paired_claim_has_its_words(means, outcome, word):
    pool = _pool(means)
    v = fd.versus(pool, "nominal", ["sign"], ["sat", "tanh"], fd.ATTITUDE)
    assert v.outcome == outcome
    text = sr.versus_text(v)
    assert text.startswith(word) and "on the attitude RMSE" in text
    for p in v.pairs:  # the numbers in the sentence are the paired differences, in degrees
        assert f"{p.a} - {p.b} = {fd.DEG * p.difference.mean:+.3g} deg" in text
    if outcome in ("reverse", "partly reverse", "mixed"):  # who beat sign is named
        winners = {p.winner for p in v.losses}
        assert f"({sr.names(sorted(winners))} better: " in text
    if outcome == "partly":
        assert "sign better than sat, not distinguishable otherwise" in text


def test_a_claim_without_runs_is_not_checked():
    v = fd.versus(_pool({"sign": 1.0}), "nominal", ["sign"], ["sat"], fd.ATTITUDE)
    assert v.outcome == "missing" and sr.versus_text(v).startswith("**not checked (runs missing)**")
    assert sr.versus_context("x", v).holds is None


def test_pairing_removes_what_the_seeds_share():
    """0.01 of difference under 0.05 of seed-to-seed spread: unpaired intervals overlap, the paired one excludes 0."""
    pool = _pool({"a": 1.00, "b": 1.01})
    ea, eb = pool.estimate("nominal", "a", fd.ATTITUDE), pool.estimate("nominal", "b", fd.ATTITUDE)
    assert ea.high > eb.low  # the means' CIs overlap
    p = pool.paired(("nominal", "a"), ("nominal", "b"), fd.ATTITUDE)
    assert p.winner == "a" and p.difference.high < 0


def test_a_failed_run_leaves_its_seed_out_and_is_counted():
    rows = _rows("nominal", "sat", 1.0, common=COMMON) + _rows("nominal", "sign", 1.1, common=COMMON)
    rows[3] = dict(rows[3], status="diverged", **{fd.ATTITUDE: math.nan})
    pool = fd.Pool(rows)
    assert len(pool.failures("nominal", "sat")) == 1 and pool.runs("nominal", "sat") == 20
    assert pool.estimate("nominal", "sat", fd.ATTITUDE).n == 19
    assert pool.paired(("nominal", "sign"), ("nominal", "sat"), fd.ATTITUDE).difference.n == 19


@pytest.mark.parametrize("tracking, chattering, starts", [
    (["sat", "quasi"], ["sat", "quasi", "tanh"], "**holds**"),
    (["sat", "quasi", "tanh"], ["sat", "quasi", "tanh"], "**not distinguishable**: sat, quasi and tanh"),
    (["sign", "sat"], ["quasi"], "**does not hold**: unbeaten in both are none"),
    (["sign", "sat"], ["sat"], "**does not hold**: unbeaten in both is sat"),
])
def test_claim_five_from_the_unbeaten_sets(tracking, chattering, starts):
    assert sr.best_text(tracking, chattering).startswith(starts)


def test_the_unbeaten_set_of_a_metric():
    pool = _pool({"sign": 1.2, "sat": 1.0, "quasi": 1.0, "tanh": 1.1, "erf": 1.3})
    assert fd.best_set(pool, "nominal", ["sign", "sat", "quasi", "tanh", "erf"], fd.ATTITUDE) == ["sat", "quasi"]


# ---- a claim across its contexts ---------------------------------------------------------------------------------
@pytest.mark.parametrize("verdicts, cat, head", [
    ([True, True], "holds", "holds (A and B)"),
    ([False, False], "does not hold", "does not hold (A and B)"),
    ([True, False], "depends", "holds in A, not in B"),
    ([None, None], "not checked", "not checked (the runs are missing)"),
    ([True, None], "holds", "holds (A)"),
])
def test_a_claim_is_categorised_by_where_it_holds(verdicts, cat, head):
    contexts = [sr.Context(w, v, f"numbers of {w}" if v is not None else "") for w, v in zip("AB", verdicts)]
    assert sr.category(contexts) == cat
    text = sr.claim_sentence("the claim", contexts, "the physics.")
    assert text.startswith(f"**the claim**: {head}.") and text.endswith("*Why*: the physics.")
    for c in contexts:
        assert (f"{c.where}: numbers of {c.where}." in text) == (c.holds is not None)


@pytest.mark.parametrize("a, b, holds, word", [
    ([1.0], [1.2, 1.3], True, "holds"), ([1.0], [1.03, 1.3], False, "not distinguishable (within 5 %)"),
    ([1.4], [1.2, 1.3], False, "the reverse"),
])
def test_a_deterministic_context_counts_differences_above_five_percent(a, b, holds, word):
    c = sr.ideal_context("ideal", a, b, fd.DEG, "deg", "sign", "the approximations")
    assert c.holds is holds and c.detail.startswith(word)
    assert f"sign {fd.DEG * a[0]:.4g} deg against the approximations {fd.DEG * min(b):.4g}-{fd.DEG * max(b):.4g} deg" \
        in c.detail
    assert sr.ideal_context("ideal", [], b, 1, "", "x", "y").holds is None
    assert sr.ideal_context("ideal", [math.nan], b, 1, "", "x", "y").holds is None


# ---- the physics sentences ----------------------------------------------------------------------------------------
def test_why_noise_says_where_the_sliding_variable_sits():
    outside = sr.why_noise(mean_ci([0.07, 0.072, 0.071]), 0.01)
    assert "moves by 0.071 rad/s" in outside and "7.1 times the layer's width" in outside and "are sign" in outside
    inside = sr.why_noise(mean_ci([0.004, 0.005]), 0.01)
    assert "inside the layer w = 0.01" in inside
    assert sr.why_noise(None) == ""


def _ideal(gains: dict[str, float], attitude: dict[str, float]) -> fd.IdealComparison:
    runs = {f: Outcome(Case(f, None if f == "sign" else 0.01, 1e-3), "", "ok",
                       metrics={"rmse_attitude_rad": a}) for f, a in attitude.items()}
    return fd.IdealComparison("paper-literal", "x", runs, gains)


def test_why_gain_separates_the_gain_from_the_shape():
    printed = _ideal({"sat": 105, "quasi": 105, "tanh": 6, "erf": 6.128}, {"sat": 1, "quasi": 1, "tanh": 2, "erf": 2})
    confound = sr.why_gain(printed, _ideal({}, {"sat": 1.0, "quasi": 1.0, "tanh": 1.01, "erf": 1.009}))
    assert "tanh 6, erf 6.128 1/s" in confound and "within 1 % of sat" in confound and "the width confound" in confound
    assert "quasi" not in confound.split("1/s", 1)[1]
    shapes = sr.why_gain(printed, _ideal({}, {"sat": 1.0, "tanh": 1.2, "erf": 1.2}))
    assert "still track 20 % from sat: the shapes matter too" in shapes
    worse = sr.why_gain(printed, _ideal({}, {"sat": 1.0, "quasi": 1.1, "tanh": 1.0, "erf": 1.0}))
    assert "tracks 10 % worse than sat" in worse
    better = sr.why_gain(printed, _ideal({}, {"sat": 1.0, "quasi": 0.8, "tanh": 1.0, "erf": 1.0}))
    assert "tracks 20 % better than sat" in better
    assert sr.why_gain(None, printed) == "" and sr.why_gain(printed, _ideal({}, {"sat": 1.0})) == ""


def test_why_width_compares_the_best_widths():
    wider = sr.why_width(5e-4, 1e-3, 0.1, 5.07, 11.5, 20)
    assert "best attitude tracking is at w = 0.001 (2 times the onset 0.0005)" in wider
    assert "5.07 deg of phase margin" in wider and "Ms = 11.5" in wider and "100 times wider" in wider
    same = sr.why_width(5e-4, 1e-3, 1e-3, 5.07, 11.5, 20)
    assert same.endswith("the best width is still w = 0.001.")
    assert sr.why_width(5e-4, None, 0.1, 5, 11, 20) == ""


def test_why_lambda1():
    both = sr.why_lambda1(1e-2, [0.5, 1, 2, 4])
    assert "above the margin at lambda1 = 0.5 and 1 and below it at 2 and 4." in both
    assert sr.why_lambda1(1e-2, [2, 4]).endswith("below the margin at every lambda1 of the sweep.")
    assert sr.why_lambda1(1e-2, [0.5, 1]).endswith("above the margin at every lambda1 of the sweep.")
    assert sr.why_lambda1(1e-2, []) == ""


# ---- conditions against nominal, and the k2 ablation --------------------------------------------------------------
def _ablation_pool(sat_change: float, k2_change: float) -> fd.Pool:
    rows = []
    for cond, ds, dk in (("nominal", 0.0, 0.0), ("corner", sat_change, k2_change)):
        rows += _rows(cond, "sat", 1.0 + ds, spread=1e-3, common=COMMON)
        rows += _rows(cond, fd.ABLATION, 1.0 + dk, spread=1e-3, common=COMMON)
    return fd.Pool(rows)


@pytest.mark.parametrize("sat, k2, outcome, share", [
    (0.0, 0.0, "none", None), (0.05, 0.20, "absorbs", "k2 removes {:.2g} % of the change"),
    (0.18, 0.20, "reduces", "k2 removes {:.2g} % of the change"), (0.20, 0.05, "worsens", "the change is {:.2g} % larger"),
    (0.10, 0.10, "same", None), (-0.05, -0.20, "absorbs", "k2 removes {:.2g} % of the change"),
])
def test_every_outcome_of_the_ablation(sat, k2, outcome, share):
    a = fd.ablation(_ablation_pool(sat, k2), "corner")
    assert a.outcome == outcome
    assert a.with_k2.relative == pytest.approx(sat, abs=0.01) and a.without_k2.relative == pytest.approx(k2, abs=0.01)
    (line,) = sr.ablation_lines([a])
    assert line.startswith(f"**corner**: {sr.ABLATION_WORDS[outcome]}")
    assert f"sat {100 * a.with_k2.relative:+.3g} %" in line
    if share is not None:  # the share the sentence gives is the ablation's own
        assert share.format(100 * abs(a.removed_share)) in line, line
    if k2:
        assert a.removed_share == pytest.approx(1 - abs(sat) / abs(k2), abs=0.05)


def test_why_ablation_gives_the_share_the_integral_removes():
    small = [fd.ablation(_ablation_pool(0.19, 0.20), "corner"), fd.ablation(_ablation_pool(0.18, 0.20), "corner")]
    text = sr.why_ablation(small)
    shares = sorted(100 * a.removed_share for a in small)
    assert f"removes {shares[0]:.2g}-{shares[1]:.2g} % of the change" in text
    assert 3 < shares[0] < shares[1] < 12 and "the high linear gain, not the integral" in text
    most = [fd.ablation(_ablation_pool(0.05, 0.20), "corner")]
    assert sr.why_ablation(most).startswith(f"the integral k2 of the surface removes {100 * most[0].removed_share:.2g} % of")
    assert sr.why_ablation([]) == ""


def test_the_premise_against_the_matched_pid():
    pool = _pool({"sat": 1.0, "PID matched": 0.5})
    p = pool.paired(("nominal", "PID matched"), ("nominal", "sat"), fd.ATTITUDE)
    c = sr.premise_context("CG", p)
    assert c.holds is False and c.detail.startswith("the matched PID tracks better (sat 57.")
    pool = _pool({"sat": 1.0, "PID matched": 1.5})
    c = sr.premise_context("x", pool.paired(("nominal", "PID matched"), ("nominal", "sat"), fd.ATTITUDE))
    assert c.holds is True and c.detail.startswith("sat tracks better")
    pool = _pool({"sat": 1.0, "PID matched": 1.0})
    c = sr.premise_context("x", pool.paired(("nominal", "PID matched"), ("nominal", "sat"), fd.ATTITUDE))
    assert c.holds is True and c.detail.startswith("not distinguishable")


def test_why_matched_and_why_chattering():
    beyond = sr.why_matched(0.0191, mean_ci([0.06, 0.064]))
    assert "2.55 times I lambda1" in beyond and "(Delta/I - lambda1)/lambda2 = 0.309 rad/s" in beyond
    assert "slow pole -0.438 1/s" in beyond and "about 21.1 1/s" in beyond
    within = sr.why_matched(5e-3, None)
    assert within.startswith("a matched torque of 0.005 N m is within I lambda1 = 0.0075 N m") and "noise" not in within
    assert sr.why_matched(0.0, None) == ""
    noise = sr.why_chattering(1.01e5, 1.001, 1.06)
    assert "1.01e+05 times sat's" in noise and "the noise, which every function passes through its gain" in noise
    assert sr.why_chattering(1e5, 3.0, 5.0).endswith("the switching function still sets the chattering.")
    assert sr.why_chattering(math.nan, 1, 1) == ""


def test_why_lambda1_says_whether_the_margin_or_the_gain_did_it():
    alike = sr.why_lambda1(1e-2, [1, 4], mean_ci([0.0058, 0.0062]), mean_ci([0.0059, 0.0061]))
    assert "the saturation level I lambda1, not the linear gain, rejects the gusts." in alike
    apart = sr.why_lambda1(1e-2, [1, 4], mean_ci([0.0058, 0.0062]), mean_ci([0.0099, 0.0101]))
    assert apart.endswith("the linear gain matters too.")


def test_effects_table_marks_what_the_interval_does_not_separate():
    pool = _ablation_pool(0.0, 0.10)
    effects = [fd.effect(pool, "corner", c, fd.ATTITUDE) for c in ("sat", fd.ABLATION)]
    assert not effects[0].significant and effects[1].significant
    table = sr.effects_table(effects)
    assert table[0] == "| condition | sat | sat k2=0 |"
    assert "(n.s.)" in table[2].split("|")[2] and "(n.s.)" not in table[2].split("|")[3]


# ---- the ideal world's wording (compare's report) ------------------------------------------------------------------
def _outcomes(attitude: dict[str, float], position: dict[str, float], tv: dict[str, float]) -> dict[str, Outcome]:
    out = {}
    for f in attitude:
        m = {"rmse_attitude_rad": attitude[f], "rmse_position_m": position[f], "u2_tv_rate": tv[f],
             "u2_sign_changes_per_s": 900.0 if f == "sign" else 0.5, "u3_sign_changes_per_s": 0.5,
             "u4_sign_changes_per_s": 0.5, "u2_power_above_10hz": 0.01, "max_abs_s_phi": math.nan}
        out[f] = Outcome(Case(f, None if f == "sign" else 0.01, 1e-3), "", "ok", metrics=m)
    return out


FIVE = ("sign", "sat", "quasi", "tanh", "erf")


@pytest.mark.parametrize("att, pos, claim1_att, claim1_pos, claim2_att", [
    ((0.9, 1.0, 1.0, 2.0, 2.0), (1, 1, 1, 1, 1), "holds", "not distinguishable (within 5 %)", "holds"),
    ((1.2, 1.0, 1.0, 1.0, 1.0), (2, 1, 1, 1, 1), "does not hold", "does not hold", "not distinguishable (within 5 %)"),
    ((1.0, 2.0, 2.0, 1.0, 1.0), (1, 1, 1, 1, 1), "not distinguishable (within 5 %)", "not distinguishable (within 5 %)",
     "does not hold (the reverse)"),
])
def test_compare_judges_the_tracking_claims_on_attitude_and_position(att, pos, claim1_att, claim1_pos, claim2_att):
    runs = _outcomes(dict(zip(FIVE, att)), dict(zip(FIVE, pos)), dict(zip(FIVE, (15, 1e-4, 1e-4, 1e-4, 1e-4))))
    lines = cr.findings(runs, {"sat": 105, "quasi": 105, "tanh": 105, "erf": 105})
    claim1 = next(t for t in lines if "presented better trajectory tracking" in t)
    assert f"on the attitude **{claim1_att}**" in claim1 and f"on the position **{claim1_pos}**" in claim1
    claim2 = next(t for t in lines if "showed better trajectory tracking" in t)
    assert f"on the attitude **{claim2_att}**" in claim2


@pytest.mark.parametrize("gains, attitude, says", [
    ({"sat": 105, "tanh": 105}, None, "**One gain for every approximation**"),
    ({"sat": 105, "tanh": 6}, {"sat": 1.0, "tanh": 2.0}, "differences of gain, not of shape"),
    ({"sat": 105, "tanh": 117.8}, {"sat": 1.0, "tanh": 1.01}, "still agree within 1 %"),
])
def test_the_gain_note(gains, attitude, says):
    assert says in cr.gain_note(gains, attitude)
    assert cr.gain_note({"sat": 105}) is None


# ---- the linear analysis against the flights -------------------------------------------------------------------------
def test_check_lines_count_agreement_and_name_the_disagreement():
    points = [fd.CheckPoint(0.02, 3e-4, False, 5.5e-4, 1.03, 2.0, "oscillates", True),
              fd.CheckPoint(0.05, 7e-4, True, 6.7e-4, 0.9996, 0.9, "oscillates", False),
              fd.CheckPoint(0.05, 1e-2, True, 6.7e-4, 0.9996, 1e-4, "failed", None)]
    lines = sr.check_lines(fd.MotorCheck(points, [fd.SignCycle(0.02, 47.5, 7.1e-4, (31.25, 500.0), 41.0, 8.8e-4)]))
    text = "\n".join(lines)
    assert "agree at 1 of 2 points: not at w = 0.0007, tau_m = 50 ms" in text and "| **no** |" in text
    assert "describing function 47.5 Hz" in text and "measured 41 Hz" in text and "31.2-500 Hz" in text


# ---- our own earlier claims: the width and the integral --------------------------------------------------------------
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


@pytest.mark.parametrize("ideal, realistic, held", [(7e-4, 0.3, (True, False)), (7e-4, 1e-3, (True, True)),
                                                     (0.01, 0.3, (False, False))])
def test_the_onset_claim_in_each_world(ideal, realistic, held):
    ctx = sr.onset_contexts(ideal, 5.01e-4, _front(realistic))
    assert tuple(c.holds for c in ctx) == held
    assert f"sat's best attitude at w = {ideal:g}, {sr.num(ideal / 5.01e-4)} times the onset" in ctx[0].detail
    assert f"sat's best attitude at w = {realistic:g}" in ctx[1].detail
    assert ("at w = 0.001: w = 0.001 - w = 0.3 = " in ctx[1].detail) == (realistic == 0.3)
    assert sr.onset_contexts(None, 5e-4, fd.WidthFront([], None, {})) == []


def test_the_integral_claim_in_each_world():
    halves = fd.IdealAblation({"sat": {"a": 0.04, "b": -0.05}, "sat k2=0": {"a": 0.10, "b": -0.12}}, [])
    same = fd.IdealAblation({"sat": {"a": 0.10, "b": -0.12}, "sat k2=0": {"a": 0.09, "b": -0.12}}, [])
    (ideal,) = sr.ablation_contexts(halves, [])
    assert ideal.holds and "by -5 to +4 % and sat with k2 = 0's by -12 to +10 %" in ideal.detail
    assert sr.ablation_contexts(same, [])[0].holds is False
    absorbs = [fd.ablation(_ablation_pool(0.05, 0.20), "corner"), fd.ablation(_ablation_pool(0.0, 0.0), "corner")]
    reduces = [fd.ablation(_ablation_pool(0.18, 0.20), "corner")]
    (real,) = sr.ablation_contexts(fd.IdealAblation({}, []), absorbs)
    assert real.holds and real.detail == ("over the 2 inertia corners: the integral absorbs most of it in 1, no "
                                          "measurable effect with or without k2 in 1")
    (real,) = sr.ablation_contexts(fd.IdealAblation({}, []), reduces)
    assert real.holds is False and "removes a small part of it in 1" in real.detail


def test_the_ideal_fronts_sentences():
    def point(fn, w, l1, att, tv, regime="smooth"):
        return fd.FrontPoint(fn, w, l1, 5 + l1 / w, att, tv, regime)

    pts = [point("sat", 5e-4, 1.0, 1e-4, 11.0, "chatters"), point("sat", 1e-3, 1.0, 1.0e-4, 2.0e-4),
           point("sat", 1e-2, 1.0, 1.2e-4, 2.1e-4), point("tanh", 1e-3, 1.0, 1.001e-4, 2.0e-4),
           point("tanh", 1e-2, 1.0, 1.3e-4, 2.1e-4)]
    sign = {1.0: point("sign", math.nan, 1.0, 1.5e-4, 15.0, "chatters")}
    best = {(1.0, "sat"): pts[1], (1.0, "tanh"): pts[3]}
    fr = fd.IdealFronts(pts, sign, {1.0: 5.01e-4}, best, 0.001, 0.004)
    lines = sr.fronts_lines(fd.Findings(None, None, [], fr, None, None, {}, [], [], [], None))
    assert lines[0].startswith("lambda1 = 1 (onset 0.000501 rad/s): the best attitude among the smooth runs is at "
                               "w = 0.001 for sat and tanh (0.00573-0.00574 deg, 2 times the onset); every run at w <= 0.0005 "
                               "chatters (1 runs)")
    assert "TV rate of u2 of 0.0002-0.00021 N m/s" in lines[1] and "(11 N m/s, sign 15 N m/s)" in lines[1]
    assert "at most 0.1 %" in lines[2] and "within 0.4 % of sat's curve" in lines[2]
    best[(1.0, "tanh")] = pts[4]
    lines = sr.fronts_lines(fd.Findings(None, None, [], fr, None, None, {}, [], [], [], None))
    assert "at sat w = 0.001; tanh w = 0.01 (" in lines[0]


@pytest.mark.parametrize("attitude, says", [
    ({1e-3: 1e-4, 1e-2: 2e-4, 1.0: 4e-4}, "attitude tracking is best at w = 0.001 (0.00573 deg) and 4x worse at w = 1"),
    ({1e-3: 4e-4, 1e-2: 2e-4, 1.0: 1e-4}, "attitude tracking is best at the widest, w = 1"),
])
def test_the_grid_findings_say_where_tracking_is_best(built, attitude, says):
    from pathlib import Path

    from orchestrator.engine.system import load_system
    from orchestrator.studies.compare import make_plan

    from .conftest import REPO

    with load_system(REPO / "ssp" / "SystemStructure.ssd") as system:
        plan = make_plan(system, Path("ssp/SystemStructure.ssd"), functions=["sign", "sat"], widths=["1e-3", "1e-2", "1"],
                         steps=["1e-3"])
    outcomes = {}
    for case in {*plan.grid, *plan.comparison}:
        m = {"u2_sign_changes_per_s": 900.0 if case.function == "sign" else 0.5, "u3_sign_changes_per_s": 0.5,
             "u4_sign_changes_per_s": 0.5, "rmse_attitude_rad": attitude.get(case.width, 3e-4),
             "rmse_position_m": 1e-3, "u2_tv_rate": 1e-4}
        outcomes[case] = Outcome(case, "", "ok", metrics=m)
    (sat, sign) = cr.grid_findings(plan, outcomes)
    assert says in sat and "smooth at every width tried" in sat and sign.startswith("**sign, Tc = 1 ms**: chatters")
