"""The study's report (`quadcosim study`, docs/results/study/report.md): tables, figures, and a conclusion in
which every sentence that states a result is worded from a computed number (orchestrator.studies.findings).

The wording functions take small structures (estimates, paired differences, verdicts) and return text, one
branch per possible outcome; tests/test_study_report.py feeds each branch synthetic numbers. Claims about
the realistic world hold only when the 95 % confidence interval of the paired difference excludes 0 (SPEC
§19); the ideal world is deterministic, so there a difference counts when it exceeds 5 % (compare's TIE).
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

from ..studies.compare import TIE, onset_width
from ..studies.findings import (ATTITUDE, CHATTERING, DEG, METRICS, POSITION, ROTOR_RIPPLE, TORQUE_RIPPLE, TRACKING,
                                Ablation, ClaimSet, Effect, Findings, IdealAblation, IdealComparison, Metric, MotorCheck,
                                Versus, WidthFront)
from ..studies.statistics import Estimate, PairedDifference
from ..studies.study import (ABLATION, CG, CG_OFFSET_M, CONTROLLERS, NOMINAL, PID, SMOOTH, STA, STRONG_TORQUE_GUST_NM,
                             WIDTH, WIND)
from .compare_report import findings as compare_findings
from .compare_report import order_of

INERTIA_NM = 7.5e-3  # Ix = Iy [kg m^2]: I lambda1 per unit lambda1
CG_TORQUE_NM = 0.65 * 9.81 * CG_OFFSET_M  # the CG offset's roll torque at hover thrust, m g cg_y
K1, K2, LAMBDA1, LAMBDA2 = 5.0, 2.0, 1.0, 5.0  # Table 2


# ---- numbers as text -----------------------------------------------------------------------------------------------
def num(value: float, digits: int = 3) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def span(values: Sequence[float], digits: int = 3, scale: float = 1.0) -> str:
    """'0.2-0.4', or '0.3' when the values print alike."""
    lo, hi = num(scale * min(values), digits), num(scale * max(values), digits)
    return lo if lo == hi else f"{lo}-{hi}"


def ci(e: Estimate | None, m: Metric, digits: int = 3) -> str:
    """'0.0841 deg (95 % CI 0.0835 to 0.0847)'; '-' without an estimate."""
    if e is None:
        return "-"
    return f"{num(m.scale * e.mean, digits)} {m.unit} (95 % CI {num(m.scale * e.low, digits)} to {num(m.scale * e.high, digits)})"


def ci_cell(e: Estimate | None, m: Metric, digits: int = 3) -> str:
    """A table cell: '0.0841 ± 0.0006'."""
    if e is None:
        return "-"
    return f"{num(m.scale * e.mean, digits)} ± {num(m.scale * e.half_width, 2)}"


def diff(p: PairedDifference, m: Metric) -> str:
    """'sign - sat = +0.0012 deg (95 % CI -0.0003 to +0.0027)'."""
    d = p.difference
    return (f"{p.a} - {p.b} = {m.scale * d.mean:+.3g} {m.unit} "
            f"(95 % CI {m.scale * d.low:+.3g} to {m.scale * d.high:+.3g})")


def names(items: Sequence[str]) -> str:
    items = list(items)
    if not items:
        return "none"
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


# ---- one claim, paired -------------------------------------------------------------------------------------------
#: the word for each outcome of a Versus (orchestrator.studies.findings), the first group claimed better
OUTCOME_WORDS = {"holds": "holds", "partly": "holds in part", "tie": "not distinguishable",
                 "partly reverse": "does not hold", "reverse": "does not hold (the reverse)", "mixed": "mixed",
                 "missing": "not checked (runs missing)"}


def versus_text(v: Versus) -> str:
    """'**holds**: sign - sat = ...; ...' for a claim that v.a beats v.b on v.metric (lower is better)."""
    m = METRICS[v.metric]
    word = OUTCOME_WORDS[v.outcome]
    if v.outcome == "missing":
        return f"**{word}** on the {m.label}"
    detail = "; ".join(diff(p, m) for p in v.pairs)
    if v.outcome == "partly":
        detail = (f"{names(sorted({p.winner for p in v.wins}))} better than {names(sorted({_loser(p) for p in v.wins}))}, "
                  f"not distinguishable otherwise: " + detail)
    elif v.outcome in ("partly reverse", "reverse", "mixed") and v.losses:
        detail = f"{names(sorted({p.winner for p in v.losses}))} better: " + detail
    return f"**{word}** on the {m.label} ({detail})"


def _loser(p: PairedDifference) -> str:
    return p.b if p.winner == p.a else p.a


def best_text(tracking: Sequence[str], chattering: Sequence[str]) -> str:
    """Claim 5, 'sat and quasi are the best considering both', from the unbeaten sets of a tracking and a
    chattering metric."""
    both = [c for c in tracking if c in chattering]
    if "sat" in both and "quasi" in both:
        if set(both) == {"sat", "quasi"}:
            return "**holds** (sat and quasi are the only ones no other function beats in both)"
        return f"**not distinguishable**: {names(both)} are all unbeaten in both"
    return (f"**does not hold**: unbeaten in both {'is' if len(both) == 1 else 'are'} {names(both)} "
            f"(tracking: {names(tracking)}; chattering: {names(chattering)})")


def claims_lines(c: ClaimSet) -> list[str]:
    """The paper's five claims, and the alternatives against sat, in one realistic condition."""
    lines = []
    lines.append('1. "the sign function presented better trajectory tracking": '
                 + "; ".join(versus_text(c.sign_tracks[m]) for m in TRACKING) + ".")
    lines.append('2. "saturation and quasi-SMC functions showed better trajectory tracking" than tanh and erf: '
                 + "; ".join(versus_text(c.sat_quasi_track[m]) for m in TRACKING) + ".")
    lines.append('3. "the sign function showed the worst case in terms of chattering" (each approximation against '
                 'sign): ' + "; ".join(versus_text(c.sign_chatters[m]) for m in CHATTERING) + ".")
    lines.append('4. "saturation and quasi-SMC functions showed significant chattering reduction" against tanh and '
                 'erf: ' + "; ".join(versus_text(c.sat_quasi_chatter[m]) for m in CHATTERING) + ".")
    parts = []
    for t in TRACKING:
        parts.append(f"with the {METRICS[t].label} {best_text(c.best[t], c.best[TORQUE_RIPPLE])}")
    lines.append('5. "the saturation and quasi-sliding control functions are the best, considering both" (tracking, '
                 'and the torque ripple): ' + "; ".join(parts) + ".")
    for alt, by_metric in c.alternatives.items():
        lines.append(f"* **{alt} against sat**: " + "; ".join(versus_text(by_metric[m]) for m in (*TRACKING, *CHATTERING))
                     + ".")
    return lines


# ---- a claim across contexts ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Context:
    """One place a claim was checked: where, whether it held there (None: not checked), and the numbers."""

    where: str
    holds: bool | None
    detail: str


def category(contexts: Sequence[Context]) -> str:
    """'holds' (everywhere it was checked), 'does not hold' (nowhere), 'depends' (in some), 'not checked'."""
    judged = [c.holds for c in contexts if c.holds is not None]
    if not judged:
        return "not checked"
    if all(judged):
        return "holds"
    if not any(judged):
        return "does not hold"
    return "depends"


def claim_sentence(claim: str, contexts: Sequence[Context], why: str = "") -> str:
    """'**claim**: holds in A and B, not in C. A: ... Why: ...' from the contexts' verdicts."""
    cat = category(contexts)
    held = [c.where for c in contexts if c.holds]
    failed = [c.where for c in contexts if c.holds is False]
    head = {"holds": f"holds ({names(held)})", "does not hold": f"does not hold ({names(failed)})",
            "depends": f"holds in {names(held)}, not in {names(failed)}",
            "not checked": "not checked (the runs are missing)"}[cat]
    text = f"**{claim}**: {head}. " + " ".join(f"{c.where}: {c.detail}." for c in contexts if c.detail)
    return text + (f" *Why*: {why}" if why else "")


def ideal_context(where: str, a: Sequence[float], b: Sequence[float], scale: float, unit: str, a_name: str,
                  b_name: str) -> Context:
    """A deterministic comparison 'a lower than b' (each value of a below each of b by more than 5 %)."""
    if not a or not b or not all(math.isfinite(x) for x in (*a, *b)):
        return Context(where, None, "")
    verdict = order_of(a, b)
    word = {"lower": "holds", "tie": "not distinguishable (within 5 %)", "higher": "the reverse"}[verdict]

    def span(v: Sequence[float]) -> str:
        lo, hi = num(scale * min(v), 4), num(scale * max(v), 4)
        return lo if lo == hi else f"{lo}-{hi}"

    return Context(where, verdict == "lower", f"{word}, {a_name} {span(a)} {unit} against {b_name} {span(b)} {unit}")


def premise_context(where: str, p: PairedDifference) -> Context:
    """The ISMC (sat) against the linear law of its gains (p = PID matched - sat): the premise of sliding-mode control
    holds where the PID does not beat sat."""
    m = METRICS[ATTITUDE]
    means = f"sat {ci(p.b_mean, m)}, the matched PID {ci(p.a_mean, m)}"
    if p.winner == p.a:
        return Context(where, False, f"the matched PID tracks better ({means}; {diff(p, m)})")
    if p.winner == p.b:
        return Context(where, True, f"sat tracks better ({means}; {diff(p, m)})")
    return Context(where, True, f"not distinguishable ({means}; {diff(p, m)})")


def versus_context(where: str, v: Versus | None) -> Context:
    if v is None or v.outcome == "missing":
        return Context(where, None, "")
    return Context(where, v.outcome == "holds", versus_text(v))


# ---- the physics, in a sentence each ------------------------------------------------------------------------------
def why_noise(ripple: Estimate | None, width: float = WIDTH) -> str:
    """Where s sits under sensor noise: outside the boundary layer (the approximations act as sign) or inside."""
    if ripple is None:
        return ""
    r = ripple.mean
    if r > width:
        return (f"under sensor noise the roll sliding variable moves by {num(r)} rad/s (ripple of s_phi with sat), "
                f"{num(r / width)} times the layer's width w = {width:g}: sat, tanh and erf spend most samples on their "
                "saturated branches, where they are sign, and their differences shrink to the noise's.")
    return (f"under sensor noise the roll sliding variable moves by {num(r)} rad/s, inside the layer w = {width:g}: the "
            "approximations stay linear laws of their gains.")


def why_gain(as_printed: IdealComparison | None, matched: IdealComparison | None) -> str:
    """The width confound: the printed widths' gains, and how far tanh and erf (and quasi) track from sat at one gain."""
    if as_printed is None or matched is None:
        return ""
    g = {f: v for f, v in as_printed.gains.items() if f in SMOOTH and math.isfinite(v)}
    att = {f: o.attitude_rmse_rad() for f, o in matched.runs.items() if f in SMOOTH and o.ok}
    if len(g) < 2 or "sat" not in att or not ({"tanh", "erf"} & set(att)):
        return ""
    printed = (f"inside the layer each approximation is the linear law lambda = lambda2 + lambda1 c/w; as printed the "
               f"gains are {', '.join(f'{f} {num(v, 4)}' for f, v in g.items())} 1/s")
    off = max(abs(att[f] / att["sat"] - 1.0) for f in ("tanh", "erf") if f in att)
    if off <= TIE:
        text = (printed + f", and at one gain (sat's lambda for all) tanh and erf track within {100 * off:.2g} % of sat: "
                "their ranking as printed is that of the gains, not of the shapes (the width confound).")
    else:
        text = printed + f"; at one gain tanh and erf still track {100 * off:.2g} % from sat: the shapes matter too."
    if "quasi" in att:
        q = att["quasi"] / att["sat"] - 1.0
        if abs(q) > TIE:
            text += (f" quasi, whose s/(|s| + w) is only half saturated at |s| = w, tracks {100 * abs(q):.2g} % "
                     f"{'worse' if q > 0 else 'better'} than sat at the same gain.")
    return text


def why_width(onset: float, best_ideal: float | None, best_realistic: float | None, pm_deg: float, ms: float,
              tau_ms: float) -> str:
    """Where the width is best, ideal and realistic, with the loop's margin near the onset."""
    if best_ideal is None or best_realistic is None:
        return ""
    text = (f"in the ideal world the best attitude tracking is at w = {best_ideal:g} ({num(best_ideal / onset)} times "
            f"the onset {num(onset)}), where the linear gain is highest; with a {tau_ms:g} ms motor the loop at w = 1e-3 "
            f"keeps {num(pm_deg)} deg of phase margin and a sensitivity peak Ms = {num(ms)}")
    if best_realistic > best_ideal:
        return text + (f", so under noise a high gain amplifies the sensors: the best width is w = {best_realistic:g}, "
                       f"{num(best_realistic / best_ideal)} times wider.")
    return text + f", and under noise the best width is still w = {best_realistic:g}."


def why_ablation(ablations: Sequence[Ablation]) -> str:
    """Why k2 does or does not absorb the inertia errors (their ablations), with the shares it removes."""
    shares = [a.removed_share for a in ablations if math.isfinite(a.removed_share)]
    if not ablations or not shares:
        return ""
    corner = K2 / K1
    lam = LAMBDA2 + LAMBDA1 / WIDTH
    share = f"{span(shares, 2, 100.0)} %"
    if all(a.outcome == "absorbs" for a in ablations):
        return (f"the integral k2 of the surface removes {share} of the change: the inertia error's torque is slow enough "
                f"for it (below k2/k1 = {corner:g} rad/s).")
    return (f"an inertia error makes a torque error Delta I times the desired angular acceleration, which varies with "
            f"the helix (0.5 rad/s) and with every manoeuvre; the surface's integral acts only below k2/k1 = {corner:g} "
            f"rad/s and removes {share} of the change, while the linear gain lambda = {lam:g} 1/s (lambda1/w) acts on "
            "the whole band: what keeps the change at its size is the high linear gain, not the integral.")


def why_matched(disturbance_nm: float, noise_ripple: Estimate | None, inertia: float = INERTIA_NM) -> str:
    """Why a matched disturbance beyond I lambda1 (and sensor noise) weakens the ISMC against a linear law of the
    same gains: where s then sits, and the gain it sees there."""
    if not disturbance_nm > 0.0:
        return ""
    excess = disturbance_nm / inertia - LAMBDA1
    slow = (-K1 + math.sqrt(K1 * K1 - 4.0 * K2)) / 2.0
    lam = LAMBDA2 + LAMBDA1 / WIDTH
    if excess > 0.0:
        text = (f"a constant matched torque of {disturbance_nm:.3g} N m is {num(disturbance_nm / (inertia * LAMBDA1))} "
                f"times I lambda1: it holds s out of the layer at (Delta/I - lambda1)/lambda2 = {num(excess / LAMBDA2)} "
                f"rad/s, where the ISMC's gain on s is lambda2 = {LAMBDA2:g} 1/s instead of {lam:g}, and the attitude "
                f"error decays only with the sliding manifold's slow pole {num(slow)} 1/s (k1 = {K1:g}, k2 = {K2:g}); the "
                "matched PID has the same linear law at every amplitude, and its integral Ki = lambda k2 removes the "
                "torque at once")
    else:
        text = (f"a matched torque of {disturbance_nm:.3g} N m is within I lambda1 = {inertia * LAMBDA1:.3g} N m, "
                "which the switching term rejects")
    if noise_ripple is not None and noise_ripple.mean > WIDTH:
        r = noise_ripple.mean
        text += (f"; under sensor noise s already moves by {num(r)} rad/s, outside the layer, where the ISMC's gain "
                 f"lambda2 + lambda1/|s| is about {num(LAMBDA2 + LAMBDA1 / r)} 1/s")
    return text + "."


def why_chattering(ideal_ratio: float, torque_ratio: float, rotor_ratio: float) -> str:
    """How much more sign chatters than sat: ideal world against the rotors under noise and lag."""
    if not all(math.isfinite(v) for v in (ideal_ratio, torque_ratio, rotor_ratio)):
        return ""
    text = (f"in the ideal world sign's TV rate of u2 is {num(ideal_ratio)} times sat's (a 500 Hz square wave against "
            f"a noise-free signal); with sensor noise and 20 ms motors sign's roll-torque ripple is {num(torque_ratio, 4)} "
            f"times sat's and its rotor-speed ripple {num(rotor_ratio, 3)} times")
    if max(torque_ratio, rotor_ratio) < 2.0:
        return text + ": the noise, which every function passes through its gain, sets the chattering, not the switching function."
    return text + ": the switching function still sets the chattering."


def why_lambda1(gust_nm: float, lambda1_values: Sequence[float], fixed_w: Estimate | None = None,
                fixed_lambda: Estimate | None = None) -> str:
    """The sliding margin I lambda1 against the torque gusts, at the lambda1 levels of the sweep; with sat's two
    variants at the largest lambda1, whether the margin or the linear gain did it."""
    if not lambda1_values:
        return ""
    tail = ""
    if fixed_w is not None and fixed_lambda is not None:
        m = METRICS[ATTITUDE]
        ratio = fixed_lambda.mean / fixed_w.mean
        tail = (f" At lambda1 = {max(lambda1_values):g}, sat at a fixed lambda (a wider layer, the same linear law) tracks "
                f"{ci(fixed_lambda, m)} against {ci(fixed_w, m)} at a fixed w (four times the linear gain)")
        tail += (": the saturation level I lambda1, not the linear gain, rejects the gusts." if abs(ratio - 1.0) <= 0.2
                 else ": the linear gain matters too.")
    above = [v for v in lambda1_values if INERTIA_NM * v > gust_nm]
    below = [v for v in lambda1_values if INERTIA_NM * v <= gust_nm]
    text = (f"the switching term rejects a matched torque only up to I lambda1 = {INERTIA_NM:g} lambda1 N m; the gusts "
            f"have {gust_nm:g} N m RMS")
    if above and below:
        return text + (f", above the margin at lambda1 = {names([f'{v:g}' for v in below])} and below it at "
                       f"{names([f'{v:g}' for v in above])}.") + tail
    if above:
        return text + ", below the margin at every lambda1 of the sweep." + tail
    return text + ", above the margin at every lambda1 of the sweep." + tail


# ---- the sections ---------------------------------------------------------------------------------------------------
def _ideal(f: Findings, setting: str, name: str) -> IdealComparison | None:
    return next((c for c in f.ideal if c.setting == setting and c.name == name), None)


def ideal_table(c: IdealComparison) -> list[str]:
    head = ["function", "w [rad/s]", "lambda [1/s]", "attitude RMSE [deg]", "roll RMSE [deg]", "position RMSE [mm]",
            "TV u2 [N m/s]", "u2 ripple > 10 Hz [N m]", "regime"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for fn, o in c.runs.items():
        w = "-" if o.case.width is None else f"{o.case.width:.4g}"
        if not o.ok:
            lines.append(f"| {fn} | {w} | {num(c.gains.get(fn, math.nan), 4)} | " + " | ".join(["-"] * 5) +
                         f" | {o.describe()} |")
            continue
        m = o.metrics
        lines.append(f"| {fn} | {w} | {num(c.gains.get(fn, math.nan), 4)} | {num(DEG * o.attitude_rmse_rad(), 4)} | "
                     f"{num(DEG * m['rmse_phi_rad'], 4)} | {num(1e3 * o.position_rmse_m(), 4)} | {num(o.tv_rate(), 3)} | "
                     f"{num(m['u2_rms_above_10hz'], 3)} | {o.regime()} |")
    return lines


def ideal_section(f: Findings, setting: str, names_: Sequence[str]) -> list[str]:
    lines = []
    for name in names_:
        c = _ideal(f, setting, name)
        if c is None or not c.runs:
            continue
        lines += [f"### {setting}, {name}", "", *ideal_table(c), ""]
        lines += [f"* {t}" if not t[0].isdigit() else f"   {t}"
                  for t in compare_findings(c.runs, c.gains, paper_literal=setting == "paper-literal")]
        lines.append("")
    return lines


def fronts_lines(f: Findings) -> list[str]:
    fr = f.fronts
    lines = []
    for l1 in sorted(fr.onset):
        best = {fn: p for (lam1, fn), p in fr.best.items() if lam1 == l1}
        if not best:
            continue
        onset = fr.onset[l1]
        widths = sorted({p.width for p in best.values()})
        att = [p.attitude for p in best.values()]
        where = (f"w = {widths[0]:g} for {names(list(best))}" if len(widths) == 1 else
                 "; ".join(f"{fn} w = {p.width:g}" for fn, p in best.items()))
        text = (f"lambda1 = {l1:g} (onset {num(onset)} rad/s): the best attitude among the smooth runs is at {where} "
                f"({span(att, scale=DEG)} deg, {span([w / onset for w in widths])} times the onset)")
        chat = [p for p in fr.points if p.lambda1 == l1 and p.regime == "chatters"]
        if chat:
            text += f"; every run at w <= {max(p.width for p in chat):g} chatters ({len(chat)} runs)"
        lines.append(text + ".")
    smooth_tv = [p.chattering for p in fr.points if p.regime == "smooth"]
    chat_tv = [p.chattering for p in fr.points if p.regime == "chatters"]
    if smooth_tv:
        text = (f"Above the onset every run has a TV rate of u2 of {span(smooth_tv)} N m/s: the "
                "width changes the tracking, not the chattering, so the narrowest layer that does not chatter is best in "
                "both (no trade-off in the ideal world)")
        if chat_tv:
            text += (f"; below the onset the torque switches like sign's ({span(chat_tv)} N m/s, "
                     f"sign {num(max(p.chattering for p in fr.sign.values()))} N m/s)" if fr.sign else "")
        lines.append(text + ".")
    if fr.points:
        lines.append(f"At one (lambda1, w) sat, quasi and tanh differ by at most {100 * fr.spread_at_equal_gain:.2g} % in "
                     f"attitude RMSE; every smooth point lies within {100 * fr.off_sat_curve:.2g} % of sat's curve of "
                     "attitude RMSE against the effective gain lambda: the fronts are one front, on which the width "
                     "only chooses the gain.")
    return lines


def check_lines(check: MotorCheck) -> list[str]:
    lines = ["| tau_m [ms] | w [rad/s] | critical w [rad/s] | spectral radius | predicted | s_phi ripple / w | measured | agrees |",
             "|---|---|---|---|---|---|---|---|"]
    for p in check.points:
        lines.append(f"| {1e3 * p.tau_m:g} | {p.width:g} | {num(p.critical_width)} | {num(p.spectral_radius, 5)} | "
                     f"{'stable' if p.predicted_stable else 'unstable'} | {num(p.ripple_over_width)} | {p.regime} | "
                     f"{'-' if p.agrees is None else 'yes' if p.agrees else '**no**'} |")
    lines.append("")
    wrong = [p for p in check.points if p.agrees is False]
    text = (f"The prediction (unstable inside the layer) and the flight (s_phi's ripple in the last quarter above "
            f"0.5 w) agree at {check.agreeing} of {check.judged} points")
    if wrong:
        text += (": not at " + names([f"w = {p.width:g}, tau_m = {1e3 * p.tau_m:g} ms (spectral radius "
                                      f"{num(p.spectral_radius, 5)})" for p in wrong]) + ", next to the boundary")
    lines.append(text + ".")
    for c in check.cycles:
        if math.isfinite(c.measured_frequency_hz):
            lines.append(f"sign at tau_m = {1e3 * c.tau_m:g} ms: describing function {num(c.df_frequency_hz)} Hz, "
                         f"{num(c.df_amplitude_rad_s)} rad/s; measured {num(c.measured_frequency_hz)} Hz, "
                         f"{num(c.measured_amplitude_rad_s)} rad/s (sqrt 2 x RMS of s_phi); the exact periodic solutions "
                         f"span {num(c.family_hz[0])}-{num(c.family_hz[1])} Hz.")
    return lines


def condition_table(f: Findings, condition: str,
                    metrics: Sequence[str] = (ATTITUDE, "rmse_phi_rad", POSITION, TORQUE_RIPPLE, ROTOR_RIPPLE,
                                              "rotor_ripple_frequency_hz", "rotor_tv_rate_rad_s2",
                                              "u2_command_tv_rate", "s_phi_ripple_amplitude_rad_s",
                                              "saturation_share")) -> list[str]:
    head = ["controller", "runs"] + [f"{METRICS[m].label} [{METRICS[m].unit}]" for m in metrics]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in CONTROLLERS:
        if not f.pool.has(condition, c):
            continue
        n, bad = f.pool.runs(condition, c), len(f.pool.failures(condition, c))
        cells = [c, f"{n - bad}" + (f" ({bad} failed)" if bad else "")]
        cells += [ci_cell(f.pool.estimate(condition, c, m), METRICS[m], 3) for m in metrics]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def effects_table(effects: Sequence[Effect]) -> list[str]:
    conds = list(dict.fromkeys(e.condition for e in effects))
    ctrls = [c for c in CONTROLLERS if any(e.controller == c for e in effects)]
    lines = ["| condition | " + " | ".join(ctrls) + " |", "|" + "---|" * (len(ctrls) + 1)]
    for cond in conds:
        cells = []
        for c in ctrls:
            e = next((e for e in effects if e.condition == cond and e.controller == c), None)
            if e is None or e.difference is None:
                cells.append("-")
                continue
            d, nom = e.difference.difference, e.difference.b_mean.mean
            mark = "" if e.significant else " (n.s.)"
            cells.append(f"{100 * d.mean / nom:+.3g} % [{100 * d.low / nom:+.3g}, {100 * d.high / nom:+.3g}]{mark}")
        lines.append(f"| {cond} | " + " | ".join(cells) + " |")
    return lines


ABLATION_WORDS = {"absorbs": "the integral absorbs most of it", "reduces": "the integral removes a small part of it",
                  "worsens": "the integral makes it worse", "same": "the same with and without k2",
                  "none": "no measurable effect with or without k2"}


def ablation_phrase(a: Ablation) -> str:
    """What the integral k2 does to one mismatch's effect, with the share it removes."""
    share = a.removed_share
    if a.outcome in ("absorbs", "reduces"):
        return f"{ABLATION_WORDS[a.outcome]} (k2 removes {100 * share:.2g} % of the change)"
    if a.outcome == "worsens":
        return f"{ABLATION_WORDS[a.outcome]} (the change is {100 * -share:.2g} % larger with k2)"
    return ABLATION_WORDS[a.outcome]


def ablation_lines(ablations: Sequence[Ablation]) -> list[str]:
    lines = []
    for a in ablations:
        m = METRICS[ATTITUDE]
        parts = [f"**{a.condition}**: {ablation_phrase(a)}"]
        for e in (a.with_k2, a.without_k2):
            if e.difference is not None:
                parts.append(f"{e.controller} {100 * e.relative:+.3g} % ({diff(e.difference, m)})")
        if a.contrast is not None:
            parts.append(f"difference of the changes {m.scale * a.contrast.mean:+.3g} {m.unit} (95 % CI "
                         f"{m.scale * a.contrast.low:+.3g} to {m.scale * a.contrast.high:+.3g})")
        lines.append("; ".join(parts) + ".")
    return lines


def lambda1_lines(f: Findings) -> list[str]:
    m = METRICS[ATTITUDE]
    lines = ["| controller | lambda1 [rad/s^2] | w [rad/s] | I lambda1 [N m] | attitude RMSE [deg] | against lambda1 = 1 | failed |",
             "|---|---|---|---|---|---|---|"]
    for p in sorted(f.lambda1, key=lambda p: (p.kind, p.lambda1)):
        vs = diff(p.versus_one, m) if p.versus_one is not None else "-"
        lines.append(f"| {p.kind} | {p.lambda1:g} | {'-' if p.width is None else f'{p.width:g}'} | {p.bound_Nm:.3g} | "
                     f"{ci_cell(p.estimate, m)} | {vs} | {p.failed} |")
    return lines


def width_lines(f: Findings) -> list[str]:
    fr = f.width_front
    m = METRICS[ATTITUDE]
    lines = ["| w [rad/s] | attitude RMSE [deg] | roll-torque ripple [mN m] | against the best |", "|---|---|---|---|"]
    for p in fr.points:
        vs = diff(fr.against_best[p.label], m) if p.label in fr.against_best else ("best" if p is fr.best else "-")
        lines.append(f"| {p.width:g} | {ci_cell(p.attitude, m)} | {ci_cell(p.ripple, METRICS[TORQUE_RIPPLE])} | {vs} |")
    return lines


# ---- the conclusion -------------------------------------------------------------------------------------------------
def _margin_row(rows: Iterable[dict[str, Any]], width: float, tau: float) -> dict[str, Any] | None:
    return next((r for r in rows if r["axis"] == "roll" and r["switching"] == "sat" and r["tau_m"] == tau
                 and math.isclose(r["width"], width)), None)


#: "just above the onset": within this factor of it
NEAR_ONSET = 3.0


def onset_contexts(best_ideal_width: float | None, onset: float, front: WidthFront) -> list[Context]:
    """Our earlier claim "tracking is best just above the discrete onset" (within NEAR_ONSET times it), in the ideal
    world (sat's best width over the ideal front) and under noise and lag (the realistic front of sat)."""
    ctx = []
    if best_ideal_width is not None:
        ratio = best_ideal_width / onset
        ctx.append(Context("ideal world", ratio <= NEAR_ONSET,
                           f"sat's best attitude at w = {best_ideal_width:g}, {num(ratio)} times the onset {num(onset)}"))
    if front.best is not None:
        near = [p for p in front.points if p.width <= NEAR_ONSET * onset]
        best_near = front.best.width <= NEAR_ONSET * onset
        detail = f"sat's best attitude at w = {front.best.width:g} ({ci(front.best.attitude, METRICS[ATTITUDE])})"
        if near and not best_near and near[0].label in front.against_best:
            detail += f"; at w = {near[0].width:g}: {diff(front.against_best[near[0].label], METRICS[ATTITUDE])}"
        ctx.append(Context("realistic world", best_near, detail))
    return ctx


def ablation_contexts(ideal: IdealAblation, inertia: Sequence[Ablation]) -> list[Context]:
    """Our earlier claim "the integral sliding surface absorbs the inertia error": in the ideal world when k2 halves
    every corner's change at least; under realism when it absorbs most of it at every corner that changes at all."""
    ctx = []
    if ideal.changes.get("sat") and ideal.changes.get(ABLATION):
        w, wo = ideal.changes["sat"], ideal.changes[ABLATION]
        halved = [c for c in w if c in wo and abs(w[c]) <= Ablation.MOST * abs(wo[c])]
        ctx.append(Context("ideal world", len(halved) == len(w),
                           f"the corners move sat's attitude RMSE by {100 * min(w.values()):+.3g} to "
                           f"{100 * max(w.values()):+.3g} % and sat with k2 = 0's by {100 * min(wo.values()):+.3g} to "
                           f"{100 * max(wo.values()):+.3g} %"))
    if inertia:
        counts = {k: sum(a.outcome == k for a in inertia) for k in ABLATION_WORDS}
        ctx.append(Context("realistic world", counts["absorbs"] == len(inertia) - counts["none"] and counts["absorbs"] > 0,
                           f"over the {len(inertia)} inertia corners: "
                           + ", ".join(f"{ABLATION_WORDS[k]} in {n}" for k, n in counts.items() if n)))
    return ctx


def conclusion(f: Findings, margins: Sequence[dict[str, Any]]) -> dict[str, list[str]]:
    """'holds' / 'does not hold' / 'depends' / 'not checked' -> the claims' sentences, each from the numbers."""
    printed, matched = _ideal(f, "paper-literal", "as printed"), _ideal(f, "paper-literal", "gain-matched")
    nominal, wind = f.claims.get(NOMINAL), f.claims.get(WIND)
    out: dict[str, list[str]] = {"holds": [], "does not hold": [], "depends": [], "not checked": []}

    def add(claim: str, contexts: Sequence[Context], why: str = "") -> None:
        out[category(contexts)].append(claim_sentence(claim, contexts, why))

    def ideal_values(c: IdealComparison | None, fns: Sequence[str], metric: str) -> list[float]:
        if c is None:
            return []
        return [o.metrics.get(metric, math.nan) for fn, o in c.runs.items() if fn in fns and o.ok]

    sat_ripple = f.pool.estimate(NOMINAL, "sat", "s_phi_ripple_amplitude_rad_s")
    # claim 1
    add('Claim 1, "sign tracks better"', [
        ideal_context("ideal, paper-literal (attitude)", ideal_values(printed, ["sign"], ATTITUDE),
                      ideal_values(printed, SMOOTH, ATTITUDE), DEG, "deg", "sign", "the approximations"),
        versus_context("realistic (attitude)", nominal.sign_tracks[ATTITUDE] if nominal else None),
        versus_context("realistic with gusts (attitude)", wind.sign_tracks[ATTITUDE] if wind else None)],
        why_noise(sat_ripple))
    # claim 2
    add('Claim 2, "sat and quasi track better than tanh and erf"', [
        ideal_context("ideal, paper-literal as printed (attitude)", ideal_values(printed, ["sat", "quasi"], ATTITUDE),
                      ideal_values(printed, ["tanh", "erf"], ATTITUDE), DEG, "deg", "sat and quasi", "tanh and erf"),
        ideal_context("ideal, paper-literal gain-matched (attitude)", ideal_values(matched, ["sat", "quasi"], ATTITUDE),
                      ideal_values(matched, ["tanh", "erf"], ATTITUDE), DEG, "deg", "sat and quasi", "tanh and erf"),
        versus_context("realistic (attitude)", nominal.sat_quasi_track[ATTITUDE] if nominal else None)],
        why_gain(printed, matched))
    # claim 3
    add('Claim 3, "sign chatters most"', [
        ideal_context("ideal, paper-literal (TV rate of u2)", ideal_values(printed, SMOOTH, "u2_tv_rate"),
                      ideal_values(printed, ["sign"], "u2_tv_rate"), 1.0, "N m/s", "the approximations", "sign"),
        versus_context("realistic (rotor-speed ripple)", nominal.sign_chatters[ROTOR_RIPPLE] if nominal else None)],
        why_chattering(_ratio(ideal_values(printed, ["sign"], "u2_tv_rate"), ideal_values(printed, ["sat"], "u2_tv_rate")),
                       _pool_ratio(f, NOMINAL, "sign", "sat", TORQUE_RIPPLE),
                       _pool_ratio(f, NOMINAL, "sign", "sat", ROTOR_RIPPLE)))
    # claim 4
    add('Claim 4, "sat and quasi reduce chattering more than tanh and erf"', [
        ideal_context("ideal, paper-literal as printed (TV rate of u2)", ideal_values(printed, ["sat", "quasi"], "u2_tv_rate"),
                      ideal_values(printed, ["tanh", "erf"], "u2_tv_rate"), 1.0, "N m/s", "sat and quasi", "tanh and erf"),
        ideal_context("ideal, paper-literal gain-matched (TV rate of u2)",
                      ideal_values(matched, ["sat", "quasi"], "u2_tv_rate"), ideal_values(matched, ["tanh", "erf"], "u2_tv_rate"),
                      1.0, "N m/s", "sat and quasi", "tanh and erf"),
        versus_context("realistic (torque ripple)", nominal.sat_quasi_chatter[TORQUE_RIPPLE] if nominal else None)])
    # our own claim: the best width is just above the onset
    fr = f.fronts
    best_ideal = fr.best.get((1.0, "sat"))
    onset = fr.onset.get(1.0, onset_width(1e-3, LAMBDA1, LAMBDA2))
    front = f.width_front
    row = _margin_row(margins, 1e-3, 0.02)
    ctx = onset_contexts(best_ideal.width if best_ideal else None, onset, front)
    add('"Tracking is best just above the discrete onset"', ctx,
        why_width(onset, best_ideal.width if best_ideal else None, front.best.width if front.best else None,
                  row["phase_margin_deg"] if row else math.nan, row["sensitivity_peak"] if row else math.nan, 20.0))
    # our own claim: the integral sliding surface absorbs the inertia error
    inertia = [a for a in f.ablations if a.condition.startswith("inertia")]
    ctx = ablation_contexts(f.ideal_ablation, inertia)
    add('"The integral sliding surface absorbs the inertia error"', ctx, why_ablation(inertia))
    # the robustness study: sign holds attitude best in gusts
    if wind is not None:
        add('"In gusts sign holds attitude best"', [versus_context("realistic with gusts", wind.sign_tracks[ATTITUDE])],
            why_noise(f.pool.estimate(WIND, "sat", "s_phi_ripple_amplitude_rad_s")))
    # SPEC §18: the sliding margin
    ctx = []
    for kind in ("sign", "sat, fixed w", "sat, fixed lambda"):
        top = max((p for p in f.lambda1 if p.kind == kind and p.versus_one is not None), key=lambda p: p.lambda1,
                  default=None)
        if top is not None:
            ctx.append(Context(f"{kind}, lambda1 = {top.lambda1:g} against 1", top.versus_one.winner == top.versus_one.a,
                               diff(top.versus_one, METRICS[ATTITUDE])))
    top = max((p.lambda1 for p in f.lambda1), default=None)
    at_top = {p.kind: p.estimate for p in f.lambda1 if p.lambda1 == top}
    add('"A larger lambda1 (a sliding margin I lambda1 above the disturbance) rejects torque gusts better"', ctx,
        why_lambda1(STRONG_TORQUE_GUST_NM, sorted({p.lambda1 for p in f.lambda1}), at_top.get("sat, fixed w"),
                    at_top.get("sat, fixed lambda")))
    # the premise of sliding-mode control, against the linear law with the same gains
    ctx = []
    for cond, c in f.claims.items():
        if PID in c.alternatives and c.alternatives[PID][ATTITUDE].pairs:
            ctx.append(premise_context(cond, c.alternatives[PID][ATTITUDE].pairs[0]))
    add('"The sliding mode makes the ISMC track the attitude at least as well as the linear law of the same gains (the '
        'matched PID)"', ctx, why_matched(CG_TORQUE_NM, sat_ripple))
    ctx = [versus_context(f"{cond} ({METRICS[ATTITUDE].label})", c.alternatives[STA][ATTITUDE])
           for cond, c in f.claims.items() if STA in c.alternatives]
    add(f'"{STA} tracks the attitude better than the ISMC with sat"', ctx)
    return out


def _ratio(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] / b[0] if a and b and b[0] else math.nan


def _pool_ratio(f: Findings, condition: str, a: str, b: str, metric: str) -> float:
    ea, eb = f.pool.estimate(condition, a, metric), f.pool.estimate(condition, b, metric)
    return ea.mean / eb.mean if ea is not None and eb is not None and eb.mean else math.nan


CATEGORY_TITLES = {"holds": "What holds", "does not hold": "What does not hold",
                   "depends": "What depends on the conditions", "not checked": "Not checked"}


# ---- the report --------------------------------------------------------------------------------------------------------
def write_tables(f: Findings, out_dir: Path) -> dict[str, Path]:
    """realistic_summary.csv (means and CIs per condition, controller and metric) and paired.csv (every paired
    difference the claims use)."""
    out_dir = Path(out_dir)
    summary = out_dir / "realistic_summary.csv"
    with open(summary, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["condition", "controller", "metric", "runs", "failed", "mean", "ci_low", "ci_high", "std"])
        for cond in f.pool.conditions():
            for c in f.pool.controllers(cond):
                for m in METRICS:
                    e = f.pool.estimate(cond, c, m)
                    w.writerow([cond, c, m, f.pool.runs(cond, c), len(f.pool.failures(cond, c)),
                                *(("", "", "", "") if e is None else (repr(e.mean), repr(e.low), repr(e.high), repr(e.std)))])
    paired = out_dir / "paired.csv"
    with open(paired, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["condition", "claim", "metric", "a", "b", "n", "mean_difference", "ci_low", "ci_high", "verdict"])
        for cond, c in f.claims.items():
            groups = [("sign tracks better", c.sign_tracks), ("sat, quasi track better", c.sat_quasi_track),
                      ("sign chatters most", c.sign_chatters), ("sat, quasi chatter less", c.sat_quasi_chatter),
                      *((f"{alt} against sat", by) for alt, by in c.alternatives.items())]
            for claim, by_metric in groups:
                for m, v in by_metric.items():
                    for p in v.pairs:
                        d = p.difference
                        w.writerow([cond, claim, m, p.a, p.b, d.n, repr(d.mean), repr(d.low), repr(d.high), p.verdict])
        for e in f.effects:
            if e.difference is not None:
                d = e.difference.difference
                w.writerow([e.condition, "against nominal", e.metric, f"{e.controller} {e.condition}",
                            f"{e.controller} nominal", d.n, repr(d.mean), repr(d.low), repr(d.high), e.difference.verdict])
    return {"summary": summary, "paired": paired}


def _figure(figures: dict[str, Path], key: str, caption: str, out_dir: Path) -> list[str]:
    return [f"![{caption}]({os.path.relpath(figures[key], out_dir)})", ""] if key in figures else []


def write_report(f: Findings, margins: Sequence[dict[str, Any]], out_dir: Path, figures: dict[str, Path],
                 tables: dict[str, Path], command: str) -> Path:
    """out_dir/report.md."""
    run = f.run
    out_dir = Path(out_dir)
    total = sum(r.total for r in run.results.values())
    failed = sum(sum(1 for row in r.text_rows if row["status"] != "ok") for r in run.results.values())
    lines = [
        "# The paper's claims, examined: margins, statistics, realism",
        "",
        "Written by `quadcosim study`; every number and every sentence that states a result is computed from the runs "
        "(each part's `results.csv`) and from `margins.csv`.",
        "",
        "```text", command, "```", "",
        f"{total} runs in {len(run.results)} parts ({failed} did not finish){', the quick version' if run.plan.quick else ''}: "
        f"the realistic world (`ssp/Realistic.ssd` and its variants: allocation, 20 ms motors, sensor noise, the "
        f"smoothness-4 helix) with {run.plan.seeds} seeds per condition, the same seeds for every controller (paired); "
        "means with 95 % confidence intervals (Student's t); a claim \"A beats B\" holds only when the CI of the paired "
        "difference A - B excludes 0 (SPEC §19). The ideal world (Fig. 3) is deterministic: there a difference counts "
        f"when it exceeds {100 * TIE:g} %. Chattering is measured at the rotors in physical units (SPEC §19): the roll "
        "torque's ripple (RMS above 10 Hz, N m), the rotor-speed ripple amplitude (sqrt 2 x RMS above 10 Hz, rad/s), its "
        "frequency and the rotors' TV rate.",
        "",
        "## Conclusion",
        "",
    ]
    for cat, items in conclusion(f, margins).items():
        if items:
            lines += [f"### {CATEGORY_TITLES[cat]}", "", *(f"* {t}" for t in items), ""]

    lines += ["## 1. Our reproduction of the paper: the paper-literal setting (ideal world)", "",
              "SPEC §13: zero desired-angle derivatives, no yaw and acceleration feed-forward; the paper's printed tanh(s) "
              "and erf(s) are w = 1 (as printed); gain-matched runs every approximation at sat's effective gain "
              "lambda = 105 1/s (erf at w = 1.128 x 0.01).", "",
              *ideal_section(f, "paper-literal", ("as printed", "gain-matched")),
              "## 2. Our extension: the default setting (ideal world)", "",
              "The corrected loop of SPEC (derivative filter, yaw and acceleration feed-forward), every approximation at "
              "w = 0.01 (erf's lambda is then 117.8), and gain-matched.", "",
              *ideal_section(f, "default", ("at one width", "gain-matched")),
              "## 3. Tracking against chattering: Pareto fronts over w and lambda1 (ideal world)", "",
              "Fig. 3, default setting, the smoothness-4 helix (so that the reference's jerk steps do not set the "
              "chattering floor), 10 s per run.", "",
              *_figure(figures, "pareto_ideal", "Pareto fronts at lambda1 = 1", out_dir),
              *_figure(figures, "pareto_ideal_lambda1", "sat's front at each lambda1", out_dir),
              *(f"* {t}" for t in fronts_lines(f)), "",
              "## 4. The linear loop with the motor block: margins, and the flights that check them", "",
              "`margins.csv` is `quadcosim analyze RealisticMotors` (every axis, function, width and tau_m); the checking "
              "flights fly `ssp/RealisticMotors.ssd` from a 0.02 rad roll error.", "",
              *_figure(figures, "margins", "Phase margin and sensitivity peak against the width", out_dir),
              *_figure(figures, "bode", "Bode diagram", out_dir), *_figure(figures, "nyquist", "Nyquist diagram", out_dir),
              *_figure(figures, "limit_cycle", "The sign limit cycle: predicted and measured", out_dir),
              *check_lines(f.check), "",
              "## 5. Under realistic conditions: the five functions, the k2 = 0 ablation, STA and matched PID", ""]
    for cond, title in ((NOMINAL, "sensor noise and 20 ms motors"), (CG, "a centre-of-gravity offset of 3 mm (a constant 1.9e-2 N m, 2.5 I "
                                                     "lambda1)"), (WIND, "gusty wind (moderate, torque gusts 2.5e-3 N m RMS)")):
        if cond not in f.claims:
            continue
        lines += [f"### {cond}: {title}", "", *condition_table(f, cond), "", *claims_lines(f.claims[cond]), ""]
    lines += [*_figure(figures, "realistic", "Means with 95 % CIs per controller and condition", out_dir),
              "## 6. lambda1 and the sliding margin, under torque gusts of "
              f"{STRONG_TORQUE_GUST_NM:g} N m RMS", "",
              "sat at a fixed width raises its linear gain with lambda1; sat at a fixed lambda (w = lambda1/100) keeps "
              "the linear law and only widens the layer's saturation level I lambda1.", "",
              *lambda1_lines(f), "", *_figure(figures, "lambda1", "Attitude RMSE against lambda1", out_dir),
              "## 7. Mismatches, the centre-of-gravity offset and the k2 = 0 ablation", "",
              "Each cell: the change of the attitude RMSE against nominal on the same seeds, with its 95 % CI (n.s.: "
              "the CI includes 0).", "",
              *effects_table(f.effects), "", *(f"* {t}" for t in ablation_lines(f.ablations)), "",
              *_figure(figures, "mismatch", "Mismatches against nominal", out_dir),
              "## 8. The width under realistic conditions", "", *width_lines(f), "",
              *_figure(figures, "pareto_realistic", "sat over the width under noise and lag", out_dir),
              "## How this was computed", ""]
    for s in run.sessions:
        whose = ("of this process only (the cluster's workers are not counted)" if s.get("scheduler") else
                 "of this process and its workers")
        lines.append(f"* `{s.get('command') or 'quadcosim study'}`: {s.get('wall_s', 0):.0f} s wall, "
                     f"{s.get('cpu_s', 0):.0f} s CPU {whose}, executor {s.get('executor')}"
                     f"{', scheduler ' + s['scheduler'] if s.get('scheduler') else ''} on {s.get('cores')} cores "
                     f"(load average {s.get('load_average_at_start')} at the start, {s.get('load_average_at_end')} at the "
                     "end: the machine was shared).")
    lines += ["", "| part | system | cases | not ok |", "|---|---|---|---|"]
    for name, r in run.results.items():
        lines.append(f"| [`{name}/`]({name}/results.csv) | `{r.spec.system.name}` | {r.total} | "
                     f"{sum(1 for row in r.text_rows if row['status'] != 'ok')} |")
    lines += ["", "Each part is a sweep: `quadcosim sweep <part>/sweep.toml --out <part> --resume` repeats it alone. "
              f"Tables: [`margins.csv`](margins.csv), [`{tables['summary'].name}`]({tables['summary'].name}) (means and CIs), "
              f"[`{tables['paired'].name}`]({tables['paired'].name}) (every paired difference).", ""]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
