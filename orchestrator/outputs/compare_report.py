"""The report of a comparison of the switching functions: the tables, report.md, summary.csv, and a
conclusion in which every sentence comes from the numbers of the runs (orchestrator.studies.compare)."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Iterable, Sequence

from ..studies.compare import (CHATTER_REVERSALS, CHATTERING_SIGNAL, FUNCTIONS, SIGN, SMOOTH, TIE, TORQUES, Case,
                               Outcome, Plan, ms, onset_width)


def _g(value: float, digits: int = 4) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def _names(names: Sequence[str]) -> str:
    names = list(names)
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def best_group(values: dict[str, float]) -> list[str]:
    """The names whose value is within TIE of the smallest."""
    low = min(values.values())
    return [n for n, v in values.items() if v <= low * (1.0 + TIE)]


def order_of(a: Sequence[float], b: Sequence[float]) -> str:
    """'lower' if every a is below every b by more than TIE, 'higher' for the reverse, else 'tie'."""
    if max(a) * (1.0 + TIE) < min(b):
        return "lower"
    if min(a) > max(b) * (1.0 + TIE):
        return "higher"
    return "tie"


def _span(values: Sequence[float], scale: float = 1.0, unit: str = "") -> str:
    lo, hi = min(values) * scale, max(values) * scale
    return (f"{lo:.4g}" if f"{lo:.4g}" == f"{hi:.4g}" else f"{lo:.4g}-{hi:.4g}") + (f" {unit}" if unit else "")


def plan_gains(plan: Plan) -> dict[str, float]:
    """Each compared function's effective gain lambda = lambda2 + lambda1 c / w [1/s] (NaN for sign)."""
    return {c.function: plan.gain(c) for c in plan.comparison}


def conclusion(plan: Plan, outcomes: dict[Case, Outcome]) -> list[str]:
    """Bullet points computed from the comparison's numbers, one per finding and per claim of Sect. 6."""
    runs = {c.function: outcomes[c] for c in plan.comparison}
    return findings(runs, plan_gains(plan), paper_literal=plan.preset_name == "paper-literal")


DEG = 180.0 / math.pi
VERDICT_LOWER = {"lower": "holds", "tie": "not distinguishable (within 5 %)", "higher": "does not hold"}


def gain_note(gains: dict[str, float], attitude: dict[str, float] | None = None) -> str | None:
    """Whether the smooth functions ran at one effective gain, and (with their attitude RMSE) whether the gains'
    differences showed in the tracking (None when fewer than two of them ran)."""
    smooth = {f: g for f, g in gains.items() if f in SMOOTH and math.isfinite(g)}
    if len(smooth) < 2:
        return None
    text = ", ".join(f"{f} {g:.4g}" for f, g in smooth.items())
    if max(smooth.values()) <= (1.0 + TIE) * min(smooth.values()):
        return (f"**One gain for every approximation** (lambda = {text} 1/s): what differs between them is the shape of "
                "sw(s) outside its linear part.")
    head = (f"**The approximations ran at different gains**: inside the boundary layer each one is the linear law "
            f"lambda = lambda2 + lambda1 c / w, here {text} 1/s")
    tracked = [v for f, v in (attitude or {}).items() if f in smooth and math.isfinite(v)]
    if len(tracked) >= 2 and max(tracked) <= (1.0 + TIE) * min(tracked):
        return head + (f"; their attitude RMSEs still agree within {100 * (max(tracked) / min(tracked) - 1):.2g} %: at "
                       "these gains the tracking does not depend on the gain.")
    return head + (". Their tracking differences are differences of gain, not of shape (the width confound); "
                   "`--match-gain` runs them at one lambda.")


def findings(runs: dict[str, Outcome], gains: dict[str, float], paper_literal: bool = False,
             with_claims: bool = True) -> list[str]:
    """The conclusion of one comparison: {function: its run} at the effective gains `gains` (function -> lambda);
    `with_claims` ends it with the paper's claims judged by the 5 % rule on groups (the study judges them per pair)."""
    ok = {f: o for f, o in runs.items() if o.ok}
    lines: list[str] = []
    for f, o in runs.items():
        if not o.ok:
            lines.append(f"**{f}** did not finish: {o.describe()}.")
    if not ok:
        return lines + ["No run finished: nothing to compare."]
    attitude = {f: o.attitude_rmse_rad() for f, o in ok.items()}
    track = {f: o.position_rmse_m() for f, o in ok.items()}
    chatter = {f: o.tv_rate() for f, o in ok.items()}

    def ranked(values: dict[str, float], scale: float, unit: str, what: str) -> str:
        if not all(math.isfinite(v) for v in values.values()):
            return f"**{what}**: not measured in every run."
        best = best_group(values)
        rest = sorted((f for f in values if f not in best), key=values.__getitem__)
        text = (f"{_names(best)} {'is' if len(best) == 1 else 'are'} best "
                f"({_span([values[f] for f in best], scale, unit)}{', equal within 5 %' if len(best) > 1 else ''})")
        if rest:
            low = min(values[f] for f in best)
            text += "; then " + ", ".join(f"{f} {values[f] * scale:.4g} {unit} ({values[f] / low:.3g}x)" for f in rest)
        return f"**{what}**: {text}."

    lines.append(ranked(attitude, DEG, "deg", "Tracking of the attitude (RMSE of the attitude error, the paper's Figs 7-8)"))
    lines.append(ranked(track, 1e3, "mm", "Tracking of the position (3-D RMSE)"))
    lines.append(ranked(chatter, 1.0, "N m/s", f"Chattering (TV rate of {CHATTERING_SIGNAL})"))
    smooth = [f for f in SMOOTH if f in ok]
    if any(f not in best_group(chatter) for f in smooth):
        lines[-1] = lines[-1][:-1] + _not_chattering(ok, smooth) + "."
    note = gain_note({f: g for f, g in gains.items() if f in ok}, attitude)
    if note:
        lines.append(note)
    inside = [f for f in smooth if math.isfinite(ok[f].max_abs_s_phi) and (w := ok[f].case.width)
              and ok[f].max_abs_s_phi < w]
    if len(smooth) > 1 and inside == smooth and len({ok[f].case.width for f in smooth}) == 1:
        ratios = [ok[f].max_abs_s_phi / ok[f].case.smooth_width for f in smooth]
        lines.append(f"Why the approximations are alike here: the roll sliding variable never left the boundary "
                     f"layer (max |s_phi|/w = {_span(ratios)}), where each of them is close to its linear part "
                     f"(slope 1/w, erf 1.128/w), so they act as nearly the same linear law.")
    if paper_literal:
        xs = [ok[f].metrics["rmse_x_m"] for f in ok]
        ys = [ok[f].metrics["rmse_y_m"] for f in ok]
        zs = [ok[f].metrics["rmse_z_m"] for f in ok]
        lines.append(f"**Paper-literal PD lag** (model §13 expects about 0.18 m RMSE): per-axis RMSE x {_span(xs, 1, 'm')}, "
                     f"y {_span(ys, 1, 'm')}, z {_span(zs, 1, 'm')}; 3-D {_span(list(track.values()), 1, 'm')}. "
                     "Without acceleration feed-forward the PD alone follows the circle with a lag, the same for every "
                     "attitude controller: the position cannot tell the switching functions apart, the attitude can.")
    if with_claims:
        lines.append("**The claims of the paper's Sect. 6**, checked on these runs (tracking on the attitude, as the "
                     "paper argues from its Figs 7-8, and on the position):")
        lines += [f"{i}. {text}" for i, text in enumerate(claims(ok, attitude, track, chatter), start=1)]
    return lines


def _not_chattering(ok: dict[str, Outcome], names: Sequence[str]) -> str:
    """A note for TV differences between runs of which none chatters ('' if one does or one is missing)."""
    runs = [ok[n] for n in names if n in ok]
    if len(runs) < len(names) or any(o.regime() != "smooth" for o in runs):
        return ""
    reversals = [o.metrics[f"{CHATTERING_SIGNAL}_sign_changes_per_s"] for o in runs]
    high = [100 * o.metrics[f"{CHATTERING_SIGNAL}_power_above_10hz"] for o in runs]
    return (f"; but none of {_names(names)} chatters ({CHATTERING_SIGNAL}'s increments reverse sign "
            f"{_span(reversals)} times per second, {_span(high)} % of its power is above 10 Hz): the difference is the "
            "size of the slow torque swings, not chattering")


def claims(ok: dict[str, Outcome], attitude: dict[str, float], track: dict[str, float],
           chatter: dict[str, float]) -> list[str]:
    """The five claims of Sect. 6, each judged on these numbers (function -> value of the ok runs)."""
    def need(*names: str) -> str | None:
        missing = [n for n in names if n not in ok]
        return f"not checked: needs {_names(missing)}, which did not run or did not finish" if missing else None

    metrics = (("attitude", attitude, DEG, "deg"), ("position", track, 1e3, "mm"))
    out = []
    quote = '"the sign function presented better trajectory tracking and small error signal"'
    others = [f for f in SMOOTH if f in ok]
    if SIGN not in ok or not others:
        out.append(f"{quote}: {need(SIGN, *SMOOTH) or 'not checked'}.")
    else:
        parts = []
        for name, values, scale, unit in metrics:
            word = VERDICT_LOWER[order_of([values[SIGN]], [values[f] for f in others])]
            parts.append(f"on the {name} **{word}** (sign {values[SIGN] * scale:.4g} {unit}, the approximations "
                         f"{_span([values[f] for f in others], scale, unit)})")
        out.append(f"{quote}: {'; '.join(parts)}.")

    def pairs(quote: str, judged: Sequence[tuple[str, dict[str, float], float, str]], chattering: bool) -> str:
        missing = need("sat", "quasi", "tanh", "erf")
        if missing:
            return f"{quote}: {missing}."
        parts = []
        tie = True
        for name, values, scale, unit in judged:
            a, b = [values["sat"], values["quasi"]], [values["tanh"], values["erf"]]
            verdict = order_of(a, b)
            tie = tie and verdict == "tie"
            word = {"lower": "holds", "tie": "not distinguishable (within 5 %)",
                    "higher": "does not hold (the reverse)"}[verdict]
            parts.append(f"on the {name} **{word}** (sat and quasi {_span(a, scale, unit)}, tanh and erf "
                         f"{_span(b, scale, unit)})")
        note = _not_chattering(ok, SMOOTH) if chattering and not tie else ""
        return f"{quote}: {'; '.join(parts)}{note}."

    out.append(pairs('"saturation and quasi-SMC functions showed better trajectory tracking", tanh and erf only '
                     '"satisfactory"', metrics, False))
    quote = '"the sign function showed the worst case in terms of chattering"'
    if SIGN not in ok or not others:
        out.append(f"{quote}: {need(SIGN, *SMOOTH) or 'not checked'}.")
    else:
        verdict = order_of([chatter[SIGN]], [chatter[f] for f in others])
        word = {"higher": "holds", "tie": "not distinguishable (within 5 %)", "lower": "does not hold"}[verdict]
        ratio = chatter[SIGN] / max(chatter[f] for f in others) if max(chatter[f] for f in others) > 0 else math.inf
        out.append(f"{quote}: **{word}**: TV({CHATTERING_SIGNAL}) of sign {chatter[SIGN]:.4g} N m/s, "
                   f"{ratio:.3g}x the largest of the approximations ({_span([chatter[f] for f in others], 1, 'N m/s')}).")
    out.append(pairs('"the saturation and quasi-SMC functions showed significant chattering reduction, while tanh '
                     'and error functions showed satisfactory chattering reduction"',
                     [(f"chattering (TV rate of {CHATTERING_SIGNAL})", chatter, 1.0, "N m/s")], True))
    quote = '"the saturation and quasi-sliding control functions are the best, considering both"'
    missing = need(*FUNCTIONS)
    if missing:
        out.append(f"{quote}: {missing}.")
    else:
        parts = []
        for name, values, _, _ in metrics:
            both = [f for f in FUNCTIONS if f in best_group(values) and f in best_group(chatter)]
            if "sat" in both and "quasi" in both:
                word = "holds" if set(both) == {"sat", "quasi"} else f"not distinguishable: {_names(both)} are all best in both"
            else:
                word = f"does not hold: best in both is {_names(both) if both else 'no single function'}"
            parts.append(f"with the {name} **{word}** (best {name}: {_names(best_group(values))})")
        split = any(f not in best_group(chatter) for f in SMOOTH)
        out.append(f"{quote}: {'; '.join(parts)}; least chattering: {_names(best_group(chatter))}"
                   f"{_not_chattering(ok, SMOOTH) if split else ''}.")
    return out


def grid_findings(plan: Plan, outcomes: dict[Case, Outcome]) -> list[str]:
    """Per smooth function and period: where chattering starts, against the onset estimate."""
    lines = []
    for f in (f for f in plan.functions if f != SIGN):
        for p in plan.grid_periods:
            cells = sorted((outcomes[c] for c in plan.grid if c.function == f and c.period == p),
                           key=lambda o: o.case.smooth_width)
            estimate = onset_width(p, plan.lambda1, plan.lambda2)
            chat = [o.case.smooth_width for o in cells if o.regime() == "chatters"]
            smooth = [o.case.smooth_width for o in cells if o.regime() == "smooth"]
            bad = [o for o in cells if not o.ok]
            text = f"**{f}, Tc = {ms(p)}** (onset estimate {estimate:.3g} rad/s): "
            if chat and smooth:
                above = [w for w in smooth if w > max(chat)]
                if above:
                    lo, hi = max(chat), min(above)
                    fits = ("consistent with the estimate" if lo < estimate <= hi else
                            "not consistent with the estimate" if math.isfinite(estimate) else "no estimate to compare")
                    text += f"chatters up to w = {lo:g}, smooth from w = {hi:g}: {fits}"
                    if any(w < lo for w in smooth):
                        text += " (but smooth at some smaller widths, too)"
                else:
                    text += f"smooth at w = {_names([f'{w:g}' for w in smooth])} but chatters at the larger w = {max(chat):g}"
            elif smooth:
                text += f"smooth at every width tried (w >= {min(smooth):g})"
                text += "; the estimate lies below the grid" if estimate < min(smooth) else "; the estimate is inside the smooth range, so it is not confirmed here"
            elif chat:
                text += f"chatters at every width tried (w <= {max(chat):g})"
                text += "; the estimate lies above the grid" if estimate > max(chat) else "; the estimate is inside the chattering range, so it is not confirmed here"
            else:
                text += "no run finished"
            calm = [o for o in cells if o.regime() == "smooth"]
            if len(calm) > 1:
                widest = max(calm, key=lambda o: o.case.smooth_width)
                for what, value, scale, unit in (("attitude", Outcome.attitude_rmse_rad, DEG, "deg"),
                                                 ("position", Outcome.position_rmse_m, 1e3, "mm")):
                    best = min(calm, key=value)
                    if widest is not best:
                        text += (f"; among the smooth runs {what} tracking is best at w = {best.case.smooth_width:g} "
                                 f"({scale * value(best):.4g} {unit}) and {value(widest) / value(best):.3g}x "
                                 f"worse at w = {widest.case.smooth_width:g}")
                    else:
                        text += f"; among the smooth runs {what} tracking is best at the widest, w = {widest.case.smooth_width:g}"
            for o in bad:
                text += f"; w = {o.case.smooth_width:g} {o.describe()}"
            lines.append(text + ".")
    for p in plan.grid_periods:
        case = Case(SIGN, None, p)
        if case in outcomes:
            lines.append(f"**sign, Tc = {ms(p)}**: {outcomes[case].describe()}.")
    return lines


def comparison_table(plan: Plan, outcomes: dict[Case, Outcome]) -> list[str]:
    head = ["function", "w [rad/s]", "lambda [1/s]", "attitude RMSE [deg]", "roll RMSE [deg]", "position RMSE [mm]",
            "max \\|e_p\\| [mm]",
            *(f"TV {u} [N m/s]" for u in TORQUES), f"{CHATTERING_SIGNAL} ripple > 10 Hz [N m]",
            "rotor-speed ripple [rad/s]", f"{CHATTERING_SIGNAL} power > 10 Hz [%]",
            f"Δ{CHATTERING_SIGNAL} sign changes [1/s]", "max \\|s_phi\\|/w", "regime"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for case in plan.comparison:
        o = outcomes[case]
        w = "-" if case.width is None else f"{case.width:g}"
        lam = _g(plan.gain(case))
        if not o.ok:
            lines.append(f"| {case.function} | {w} | {lam} | " + " | ".join(["-"] * (len(head) - 4)) + f" | {o.describe()} |")
            continue
        m = o.metrics
        lines.append("| " + " | ".join([
            case.function, w, lam, _g(DEG * o.attitude_rmse_rad()), _g(math.degrees(m["rmse_phi_rad"])),
            _g(1e3 * o.position_rmse_m()), _g(1e3 * m["max_position_error_m"]), *(_g(o.tv_rate(u)) for u in TORQUES),
            _g(m.get(f"{CHATTERING_SIGNAL}_rms_above_10hz", math.nan), 3),
            _g(m.get("rotor_ripple_amplitude_rad_s", math.nan), 3),
            _g(100 * m.get(f"{CHATTERING_SIGNAL}_power_above_10hz", math.nan), 3),
            _g(m.get(f"{CHATTERING_SIGNAL}_sign_changes_per_s", math.nan)),
            "-" if case.width is None else _g(o.max_abs_s_phi / case.width, 3), o.regime()]) + " |")
    return lines


def grid_table(plan: Plan, outcomes: dict[Case, Outcome]) -> list[str]:
    head = ["function", "w [rad/s]", "Tc [ms]", "onset estimate [rad/s]", "attitude RMSE [deg]", "position RMSE [mm]",
            f"TV {CHATTERING_SIGNAL} [N m/s]", f"Δ{CHATTERING_SIGNAL} sign changes [1/s]", "regime"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for case in sorted(plan.grid, key=Case.key):
        o = outcomes[case]
        lines.append("| " + " | ".join([
            case.function, "-" if case.width is None else f"{case.width:g}", f"{1e3 * case.period:g}",
            _g(onset_width(case.period, plan.lambda1, plan.lambda2), 3), _g(DEG * o.attitude_rmse_rad()),
            _g(1e3 * o.position_rmse_m()),
            _g(o.tv_rate()), _g(o.metrics.get(f"{CHATTERING_SIGNAL}_sign_changes_per_s", math.nan)),
            o.regime() if o.ok else o.describe()]) + " |")
    return lines


def write_summary(path: Path, outcomes: Iterable[Outcome], plan: Plan) -> Path:
    """Every run's case, status and metrics, one row per run (the numbers behind the report)."""
    outcomes = sorted(outcomes, key=lambda o: o.case.key())
    metric_names: list[str] = []
    for o in outcomes:
        metric_names += [k for k in o.metrics if k not in metric_names]
    head = ["function", "width", "period_s", "status", "regime", "failed_at_s", "message", "position_rmse_m",
            "max_abs_s_phi", "onset_width", "rows", "wall_s", "results"]
    head += [m for m in metric_names if m not in head]
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(head)
        for o in outcomes:
            c = o.case
            writer.writerow([c.function, "" if c.width is None else repr(c.width), repr(c.period), o.status, o.regime(),
                             "" if o.failed_at_s is None else repr(o.failed_at_s), o.message,
                             repr(o.position_rmse_m()), repr(o.max_abs_s_phi),
                             repr(onset_width(c.period, plan.lambda1, plan.lambda2)), o.rows, f"{o.wall_s:.3f}", o.csv,
                             *(repr(o.metrics.get(k, math.nan)) for k in head[13:])])
    return path


def write_report(plan: Plan, outcomes: dict[Case, Outcome], report_dir: Path, figures: dict[str, Path]) -> Path:
    p = plan
    lines = [
        "# The ISMC's switching functions compared",
        "",
        "Written by `quadcosim compare`; every number below is computed from the runs' own results files.",
        "",
        "```text",
        p.command(),
        "```",
        "",
        f"System `{p.path}`, {p.stop_time:g} s of the model §10 helix per run, control period {ms(p.period)} "
        f"(both controllers' `Tc` and the communication step), boundary-layer width {p.width:g} rad/s"
        + (f" ({', '.join(f'{f} {w:g}' for f, w in p.preset.widths.items())} by the preset)" if p.preset.widths else "")
        + f"; preset `{p.preset_name}`: {p.preset.description}"
        + ("; gain-matched: every approximation at the width that gives it sat's effective gain lambda = "
           f"{p.gain(next(c for c in p.comparison if c.function != SIGN)):.4g} 1/s (erf at 1.128 w)"
           if p.match_gain and any(c.function != SIGN for c in p.comparison) else "")
        + ". Chattering is measured on the realised torques "
        f"(model §12), and in physical units (model §19): the roll torque's ripple (RMS above 10 Hz) and the rotor-speed "
        f"ripple (sqrt 2 x RMS above 10 Hz, the largest rotor); TV rate = sum \\|Δu\\| / T; a run *chatters* when a "
        f"torque's increments reverse sign more than "
        f"{CHATTER_REVERSALS:g} times per sample. Results of each run: `{Path(plan.csv(p.comparison[0])).parent.parent}/<function>/results.csv`.",
        "",
        "## Comparison",
        "",
        *comparison_table(p, outcomes),
        "",
    ]
    captions = [("summary", "Position RMSE and chattering per function"),
                ("tracking_3d", "3-D trajectory tracking (cf. the paper's Fig. 5)"),
                ("tracking", "X-Y trajectory and position error (cf. Fig. 6)"),
                ("attitude", "Attitude against the desired angles, with a 0.1 s zoom (cf. Fig. 7)"),
                ("attitude_errors", "Attitude errors (cf. Fig. 8)"),
                ("sliding_surfaces", "Sliding surfaces (cf. Fig. 9)"),
                ("controls", f"Roll torque {CHATTERING_SIGNAL} of each function (whole run and a 0.1 s zoom)")]
    captions += [(f"controls_{f}", f"Control signals u1-u4 with {f} (cf. Figs 10-14)") for f in p.functions]
    for key, caption in captions:
        if key in figures:
            lines += [f"![{caption}]({os.path.relpath(figures[key], report_dir)})", ""]
    lines += ["## Conclusion", "", *(f"   {line}" if line[0].isdigit() else f"* {line}" for line in conclusion(p, outcomes)),
              ""]
    if p.grid:
        lines += [
            "## Sensitivity to the width and the control period",
            "",
            f"Every smooth function of the comparison at w = {', '.join(f'{w:g}' for w in p.grid_widths)} rad/s and "
            f"Tc = {', '.join(ms(q) for q in p.grid_periods)}; sign once per period. Onset estimate (model §13): "
            f"w = lambda1 Tc / (2 - lambda2 Tc) with lambda1 = {p.lambda1:g}, lambda2 = {p.lambda2:g}. "
            f"Results of each run: `{Path(plan.csv(p.comparison[0])).parent.parent}/grid/<case>/results.csv` "
            "(the points shared with the comparison are its runs).",
            "",
            *grid_table(p, outcomes),
            "",
        ]
        if "sensitivity" in figures:
            lines += [f"![Chattering against width]({os.path.relpath(figures['sensitivity'], report_dir)})", ""]
        if "pareto" in figures:
            lines += [f"![Attitude tracking against chattering over the width, per function (Pareto fronts)]"
                      f"({os.path.relpath(figures['pareto'], report_dir)})", ""]
        lines += [*(f"* {line}" for line in grid_findings(p, outcomes)), ""]
    path = report_dir / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


