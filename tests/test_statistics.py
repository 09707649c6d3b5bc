"""model §19 (orchestrator/studies/statistics.py): confidence intervals and paired verdicts on synthetic samples
of known statistics, and the physical chattering measures on signals of known ripple."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from orchestrator.studies import statistics as st

DT = 1e-3


# ---- means and confidence intervals ------------------------------------------------------------------------
def test_mean_ci_is_the_student_t_interval():
    x = np.array([0.31, 0.29, 0.35, 0.30, 0.28, 0.33])
    e = st.mean_ci(x)
    low, high = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert (e.low, e.high) == pytest.approx((low, high), rel=1e-12)
    assert e.mean == pytest.approx(x.mean()) and e.n == 6 and e.std == pytest.approx(x.std(ddof=1))
    assert e.half_width == pytest.approx(stats.t.ppf(0.975, 5) * x.std(ddof=1) / math.sqrt(6))


def test_the_95_percent_interval_covers_the_true_mean_95_percent_of_the_time():
    rng = np.random.default_rng(2024)
    mu, sigma, n, trials = 3.0, 0.7, 20, 4000
    covered = sum(st.mean_ci(rng.normal(mu, sigma, n)).excludes(mu) is False for _ in range(trials))
    # binomial standard deviation sqrt(0.95 0.05 / 4000) = 0.0034: +-4 of them
    assert covered / trials == pytest.approx(0.95, abs=0.014)


def test_mean_ci_refuses_what_it_cannot_estimate():
    with pytest.raises(ValueError, match="at least 2"):
        st.mean_ci([1.0])
    with pytest.raises(ValueError, match="sample 2 is nan"):
        st.mean_ci([1.0, 2.0, math.nan])
    with pytest.raises(ValueError, match="confidence"):
        st.mean_ci([1.0, 2.0], confidence=95)


# ---- paired differences --------------------------------------------------------------------------------------
def _paired(rng, n: int, delta: float, seed_sigma: float = 1.0, own_sigma: float = 0.05):
    """Controller A and B on n seeds: a shared seed effect (a gust) plus a small own scatter; B worse by delta."""
    seed_effect = rng.normal(0.0, seed_sigma, n)
    a = 10.0 + seed_effect + rng.normal(0.0, own_sigma, n)
    b = 10.0 + delta + seed_effect + rng.normal(0.0, own_sigma, n)
    return a, b


def test_pairing_finds_a_difference_that_the_seed_scatter_hides():
    rng = np.random.default_rng(7)
    a, b = _paired(rng, 20, delta=0.1)
    d = st.paired_difference(a, b, "sat", "sign")
    assert d.difference.mean == pytest.approx(-0.1, abs=0.05)
    assert d.difference.high < 0.0
    assert d.winner == "sat" and d.verdict == "sat beats sign"
    # unpaired, the two means' intervals overlap almost entirely: the shared gusts dominate
    assert d.a_mean.high > d.b_mean.low and d.b_mean.high > d.a_mean.low
    # higher is better (a margin): the same numbers make sign the winner
    assert st.paired_difference(a, b, "sat", "sign", lower_is_better=False).winner == "sign"


def test_no_difference_gives_no_verdict_and_the_test_level_is_five_percent():
    rng = np.random.default_rng(11)
    verdicts = []
    for _ in range(2000):
        a, b = _paired(rng, 20, delta=0.0)
        d = st.paired_difference(a, b, "A", "B")
        # the interval excludes 0 exactly when the paired t test rejects at 5 %
        p = stats.ttest_rel(a, b).pvalue
        assert d.difference.excludes(0.0) == (p < 0.05)
        verdicts.append(d.winner)
    false_claims = sum(w is not None for w in verdicts) / len(verdicts)
    assert false_claims == pytest.approx(0.05, abs=0.015)
    assert st.paired_difference([1.0, 2.0, 3.0], [1.1, 1.9, 3.0]).verdict == "A and B not distinguishable"


def test_family_wise_intervals_keep_false_claims_below_five_percent_over_all_pairs():
    rng = np.random.default_rng(5)
    names = [f"c{i}" for i in range(7)]  # the five functions, the STA and the matched PID: 21 pairs
    any_false = {False: 0, True: 0}
    trials = 300
    for _ in range(trials):
        seed_effect = rng.normal(0.0, 1.0, 20)
        samples = {n: 10.0 + seed_effect + rng.normal(0.0, 0.05, 20) for n in names}
        for family_wise in (False, True):
            found = st.paired_comparisons(samples, family_wise=family_wise)
            assert len(found) == 21
            any_false[family_wise] += any(c.winner is not None for c in found)
    assert any_false[False] / trials > 0.4  # 1 - 0.95^21 = 0.66 if the pairs were independent
    assert any_false[True] / trials < 0.05 + 0.03
    wide = st.paired_comparisons({"a": [1.0, 2.0, 3.0], "b": [1.5, 2.4, 3.6]}, family_wise=True)
    assert wide[0].difference.confidence == 0.95  # one pair: no widening


def test_paired_comparisons_and_pairing_by_seed():
    rows = [{"controller": c, "seed": s, "rmse": base + off}
            for s, base in enumerate([1.0, 2.0, 1.5, 3.0, 2.5])
            for c, off in (("sat", 0.0), ("sign", 0.2), ("sta", 0.1))]
    table = st.pair_by_seed(reversed(rows), "rmse")
    assert list(table["sat"]) == [1.0, 2.0, 1.5, 3.0, 2.5]  # ordered by seed whatever the row order
    comparisons = st.paired_comparisons(table)
    # controllers in the order they first appear (the rows were reversed: sta, sign, sat)
    assert [(c.a, c.b) for c in comparisons] == [("sta", "sign"), ("sta", "sat"), ("sign", "sat")]
    by_pair = {(c.a, c.b): c for c in comparisons}
    assert by_pair["sign", "sat"].difference.mean == pytest.approx(0.2)
    assert by_pair["sign", "sat"].difference.std == pytest.approx(0.0, abs=1e-12)  # a constant offset: exact
    assert by_pair["sign", "sat"].verdict == "sat beats sign"
    with pytest.raises(ValueError, match=r"'sta' has no run for seed 4"):
        st.pair_by_seed([r for r in rows if not (r["controller"] == "sta" and r["seed"] == 4)], "rmse")
    with pytest.raises(ValueError, match="seed 0 twice"):
        st.pair_by_seed(rows + rows[:1], "rmse")
    with pytest.raises(ValueError, match="row 0 has no 'tv'"):
        st.pair_by_seed(rows, "tv")
    with pytest.raises(ValueError, match="same seeds"):
        st.paired_difference([1.0, 2.0, 3.0], [1.0, 2.0])


# ---- physical chattering ---------------------------------------------------------------------------------------
def test_rotor_ripple_of_a_known_sinusoid():
    t = np.arange(0.0, 4.0, DT)
    A, f = 1.5, 50.0  # rad/s, Hz
    hover = 225.7
    omega = hover + 0.3 * t + A * np.sin(2 * math.pi * f * t)  # a slow trend (the climb) plus the ripple
    assert st.ripple_amplitude(omega, DT) == pytest.approx(A, rel=1e-3)
    assert st.dominant_frequency(omega, DT, 10.0) == pytest.approx(f, abs=1.0 / 4.0)
    steady = hover + A * np.sin(2 * math.pi * f * t)
    tv = st.physical_chattering(DT, rotor_speeds=[steady]).rotor_tv_rate_rad_s2
    assert tv == pytest.approx(4 * A * f, rel=2e-3)  # 4 A per period


def test_physical_chattering_picks_the_worst_rotor_and_the_torque_ripple():
    t = np.arange(0.0, 2.0, DT)
    square = 7.5e-3 * np.sign(np.sin(2 * math.pi * 125.0 * t + 0.1))  # u2 of sign: +-I lambda1, all above 10 Hz
    rotors = [225.7 + a * np.sin(2 * math.pi * f * t) for a, f in ((0.1, 40.0), (0.9, 80.0), (0.2, 20.0), (0.0, 1.0))]
    alpha = np.where(t < 0.5, 0.8, 1.0)
    c = st.physical_chattering(DT, square, rotors, alpha)
    assert c.torque_ripple_rms_Nm == pytest.approx(7.5e-3, rel=1e-3)
    assert c.rotor_ripple_amplitude_rad_s == pytest.approx(0.9, rel=1e-3)
    assert c.rotor_ripple_frequency_hz == pytest.approx(80.0, abs=0.5)
    assert c.saturation_share == pytest.approx(0.25)
    calm = st.physical_chattering(DT, np.full_like(t, 1e-3), [np.full_like(t, 225.7)], np.ones_like(t))
    assert calm.torque_ripple_rms_Nm == 0.0 and calm.rotor_ripple_amplitude_rad_s == 0.0
    assert math.isnan(calm.rotor_ripple_frequency_hz) and calm.rotor_tv_rate_rad_s2 == 0.0
    assert calm.saturation_share == 0.0


def test_physical_chattering_from_recorded_results():
    t = np.arange(0.0, 1.0, DT)
    results = {"time": t, "Plant.u2_realised": 1e-3 * np.sin(2 * math.pi * 100.0 * t),
               "AttitudeController.u2": np.zeros_like(t), "Allocator.alpha": np.ones_like(t)}
    for i in range(1, 5):
        results[f"Motors.Omega{i}"] = 225.7 + 0.5 * i * np.sin(2 * math.pi * 30.0 * t)
        results[f"Plant.Omega{i}"] = np.full_like(t, 225.7)  # the motors' outputs win over the plant's
    c = st.physical_chattering_of(results)
    assert c.torque_ripple_rms_Nm == pytest.approx(1e-3 / math.sqrt(2), rel=1e-3)
    assert c.rotor_ripple_amplitude_rad_s == pytest.approx(2.0, rel=1e-3)
    assert c.rotor_ripple_frequency_hz == pytest.approx(30.0, abs=1.0)
    assert c.saturation_share == 0.0
    no_rotors = st.physical_chattering_of({k: v for k, v in results.items() if "Omega" not in k})
    assert math.isnan(no_rotors.rotor_ripple_amplitude_rad_s)


# ---- one decision rule for both worlds -------------------------------------------------------------------------------
def test_a_deterministic_comparison_is_the_ideal_worlds_five_percent_rule():
    """One run each: the rule decides exactly, by the margin of 5 % of the smaller mean."""
    better = st.compare_paired([1.005], [1.115], "sign", "quasi")
    assert better.claim == "a better" and better.decision == "a better" and better.winner == "sign"
    assert better.p == 0.0 and better.difference is None and better.n == 1
    assert better.relative == pytest.approx((1.005 - 1.115) / 1.005)
    tie = st.compare_paired([1.005], [1.048], "sign", "sat")  # 4.3 %: within the margin
    assert tie.decision == "equivalent" and tie.equivalent and tie.winner is None and tie.margin == pytest.approx(0.05025)
    worse = st.compare_paired([1.2], [1.0], "sign", "sat")
    assert worse.decision == "b better" and worse.winner == "sat" and worse.loser == "sign"
    higher = st.compare_paired([1.2], [1.0], "a", "b", lower_is_better=False)  # a margin: higher is better
    assert higher.winner == "a"


def test_the_margin_keeps_a_significant_one_percent_difference_from_counting():
    """The issue's case: 20 seeds, a 1 % difference that excludes 0 is equivalent under the 5 % margin, not 'the
    reverse'; 8 % is a difference."""
    rng = np.random.default_rng(3)
    seed_effect = rng.normal(0.0, 0.02, 20)
    sat = 0.114 + seed_effect + rng.normal(0.0, 1e-4, 20)
    sign = sat * 1.01
    c = st.compare_paired(sign, sat, "sign", "sat")
    assert c.difference.excludes(0.0)  # significant ...
    assert c.claim == "equivalent" and c.decision == "equivalent" and c.p_equivalent < 1e-6  # ... and within 5 %
    far = st.compare_paired(sat * 1.08, sat, "sign", "sat")
    assert far.decision == "b better" and far.p_b_better < 1e-6


def test_the_one_sided_tests_and_tost_against_scipy():
    rng = np.random.default_rng(9)
    a = 10.0 + rng.normal(0.0, 0.4, 12)
    b = a - 0.3 + rng.normal(0.0, 0.2, 12)  # a worse by 3 %: inside the margin of 0.05 x min(mean)
    c = st.compare_paired(a, b, "a", "b")
    d = a - b
    delta = 0.05 * min(a.mean(), b.mean())
    assert c.margin == pytest.approx(delta)
    upper = stats.ttest_1samp(d, delta, alternative="less").pvalue  # H1: d < +delta
    lower = stats.ttest_1samp(d, -delta, alternative="greater").pvalue  # H1: d > -delta
    assert c.p_equivalent == pytest.approx(max(upper, lower), rel=1e-9)
    # a difference's direction is read from the estimate: two-sided, twice the one-sided p
    assert c.p_a_better == pytest.approx(min(1.0, 2 * stats.ttest_1samp(d, -delta, alternative="less").pvalue), rel=1e-9)
    assert c.p_b_better == pytest.approx(min(1.0, 2 * stats.ttest_1samp(d, delta, alternative="greater").pvalue),
                                         rel=1e-9)


def test_holm_adjusts_the_family_and_decisions_follow_it():
    """Holm's step-down p against a hand computation; a claim whose raw p passes but whose adjusted p does not is
    undecided."""
    rng = np.random.default_rng(4)
    base = 1.0 + rng.normal(0.0, 0.05, 20)
    made = [st.compare_paired(base * k + rng.normal(0.0, s, 20), base, f"c{i}", "ref")
            for i, (k, s) in enumerate(((0.80, 0.01), (0.90, 0.04), (0.935, 0.05), (1.0, 0.001), (1.2, 0.01)))]
    raw = [c.p for c in made]
    order = np.argsort(raw)
    m = len(raw)
    expected = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * raw[i]))
        expected[i] = running
    st.holm(made)
    assert [c.adjusted_p for c in made] == pytest.approx(list(expected))
    for c in made:
        assert (c.decision != "undecided") == (c.adjusted_p < st.ALPHA)
    flip = [c for c in made if c.p < st.ALPHA <= c.adjusted_p]
    for c in flip:
        assert c.decision == "undecided"


def test_false_claims_stay_below_alpha_across_a_family_with_holm():
    """Seven equal controllers, 21 pairs, 200 studies: with Holm the chance of any false 'A better' stays at the
    level; without, it is several times that."""
    rng = np.random.default_rng(12)
    names = [f"c{i}" for i in range(7)]
    raw_false = holm_false = 0
    trials = 200
    for _ in range(trials):
        seed_effect = rng.normal(0.0, 1.0, 20)
        samples = {n: 10.0 + seed_effect + rng.normal(0.0, 0.3, 20) for n in names}
        # a tiny margin makes the test the plain 'better' test: the hardest case for false claims
        family = [st.compare_paired(samples[a], samples[b], a, b, margin_share=0.0)
                  for i, a in enumerate(names) for b in names[i + 1:]]
        raw_false += any(c.claim != "equivalent" and c.p < st.ALPHA for c in family)
        st.holm(family)
        holm_false += any(c.winner is not None for c in family)
    assert raw_false / trials > 0.15
    assert holm_false / trials < st.ALPHA + 0.04
