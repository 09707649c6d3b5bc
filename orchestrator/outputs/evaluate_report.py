"""The scorecard of `quadcosim evaluate`: scorecard.md, scorecard.csv and its figures, from an EvaluationRun.

Per scenario, each controller's mean of every score metric with its 95 % confidence interval over the seeds whose
runs finished; the candidate's paired differences against each built-in controller with their intervals and the
study's decision (orchestrator.studies.statistics: the equivalence margin, Holm across the scorecard); and every
run that did not finish, with its scenario, seed and time.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..studies.evaluate import DECIDED_METRICS, SCORE_METRICS, EvaluationRun
from ..studies.margins import CosimMargins
from ..studies.metrics import STUDY_METRICS
from ..studies.statistics import Estimate, mean_ci
from .figures import save

#: how the scorecard shows each metric: (its title, the factor to its unit, the unit)
SHOWN = {"rmse_position_m": ("position RMSE", 1e3, "mm"),
         "rmse_attitude_clean_rad": ("attitude RMSE vs the noise-free command", 180.0 / math.pi, "deg"),
         "max_attitude_error_rad": ("largest attitude error", 180.0 / math.pi, "deg"),
         "rotor_ripple_amplitude_rad_s": ("rotor-speed ripple", 1.0, "rad/s"),
         "u2_rms_above_10hz": ("roll torque above 10 Hz (RMS)", 1e3, "mN m"),
         "saturation_share": ("allocator saturation share", 100.0, "%")}


#: what the metrics that STUDY_METRICS does not describe are (LoopMetrics' own)
MEANING = {"max_attitude_error_rad": "the largest attitude error over the run, against the commanded angles [rad]",
           "u2_rms_above_10hz": "RMS above 10 Hz of the roll torque the plant receives (u2_realised; the command "
                                "where there is none) [N m], model §19"}


def estimates(run: EvaluationRun) -> dict[tuple[str, str, str], Estimate | float]:
    """(controller, scenario, metric) -> its mean with CI over the finished seeds (a bare mean for one seed, NaN for
    none)."""
    out: dict[tuple[str, str, str], Estimate | float] = {}
    for name, result in run.results.items():
        rows = result.rows
        for scenario in run.scenarios:
            for metric in SCORE_METRICS:
                x = [float(r[metric]) for r in rows if r["scenario"] == scenario and r["status"] == "ok"
                     and math.isfinite(float(r[metric]))]
                if len(x) >= 2 and np.ptp(x) > 0:
                    out[(name, scenario, metric)] = mean_ci(x, what=f"{name} {scenario} {metric}")
                else:
                    out[(name, scenario, metric)] = float(np.mean(x)) if x else math.nan
    return out


def _mean(e: Estimate | float) -> float:
    return e.mean if isinstance(e, Estimate) else e


def _show(e: Estimate | float, factor: float) -> str:
    if isinstance(e, Estimate):
        return f"{factor * e.mean:.4g} [{factor * e.low:.4g}, {factor * e.high:.4g}]"
    return "—" if not math.isfinite(e) else f"{factor * e:.4g}"


def write_csv(run: EvaluationRun, path: Path) -> Path:
    """scorecard.csv: one row per (scenario, controller, metric): n, mean, CI, and the candidate's paired
    difference against that controller with its CI and decision."""
    values = estimates(run)
    decided = {(c.scenario, c.b, c.metric): c for c in run.comparisons}  # type: ignore[attr-defined]
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["scenario", "controller", "metric", "n", "mean", "ci_low", "ci_high", "difference_mean",
                    "difference_ci_low", "difference_ci_high", "decision", "holm_p"])
        for scenario in run.scenarios:
            for name in run.results:
                for metric in SCORE_METRICS:
                    e = values[(name, scenario, metric)]
                    c = decided.get((scenario, name, metric))
                    d = c.difference if c is not None else None
                    w.writerow([scenario, name, metric, e.n if isinstance(e, Estimate) else
                                sum(1 for r in run.rows(name) if r["scenario"] == scenario and r["status"] == "ok"),
                                repr(_mean(e)), repr(e.low) if isinstance(e, Estimate) else "",
                                repr(e.high) if isinstance(e, Estimate) else "",
                                "" if c is None else repr(c.mean_difference), "" if d is None else repr(d.low),
                                "" if d is None else repr(d.high), "" if c is None else c.decision,
                                "" if c is None or c.adjusted_p is None else f"{c.adjusted_p:.3g}"])
    return path


def scenario_figure(run: EvaluationRun, metric: str) -> Figure:
    """One metric across the scenarios: a bar per controller with its 95 % interval, the candidate first."""
    values = estimates(run)
    title, factor, unit = SHOWN[metric]
    names = list(run.results)
    fig = Figure(figsize=(max(8.0, 0.75 * len(run.scenarios) * len(names) / 3), 4.2))
    ax = fig.add_subplot()
    width = 0.8 / len(names)
    x = np.arange(len(run.scenarios))
    for i, name in enumerate(names):
        es = [values[(name, s, metric)] for s in run.scenarios]
        means = np.array([factor * _mean(e) for e in es])
        low = np.array([factor * (e.mean - e.low) if isinstance(e, Estimate) else 0.0 for e in es])
        high = np.array([factor * (e.high - e.mean) if isinstance(e, Estimate) else 0.0 for e in es])
        ax.bar(x + (i - (len(names) - 1) / 2) * width, means, width, yerr=[low, high], capsize=2,
               label=name, color="black" if i == 0 else None, alpha=1.0 if i == 0 else 0.8)
    finite = [factor * _mean(values[(n, s, metric)]) for n in names for s in run.scenarios]
    finite = [v for v in finite if math.isfinite(v)]
    if finite and min(finite) > 0 and max(finite) > 30 * min(finite):  # mm next to metres: a log scale
        ax.set_yscale("log")
    ax.set_xticks(x, run.scenarios, rotation=30, ha="right")
    ax.set_ylabel(f"{title} [{unit}]")
    beside = "the other built-in controllers" if run.builtin else "the built-in controllers"
    ax.set_title(f"{run.candidate} beside {beside}: {title} (95 % CI over {run.seeds} seeds)")
    ax.legend(fontsize=8, ncol=3)
    ax.grid(axis="y", alpha=0.3)
    return fig


def _cost(run: EvaluationRun) -> str:
    total, ran = sum(r.total for r in run.results.values()), sum(r.ran for r in run.results.values())
    if ran == total:
        return f"{total} runs in {run.wall_s:.0f} s"
    return f"{total} runs, of which this command flew {ran} in {run.wall_s:.0f} s (the others kept from an earlier one)"


def write_scorecard(run: EvaluationRun, command: str | None = None) -> tuple[Path, Path, list[Path]]:
    """Write scorecard.md, scorecard.csv and the figures (scorecard_<metric>.png) into run.out.

    Returns: (scorecard.md, scorecard.csv, the figures)."""
    out = run.out
    table = write_csv(run, out / "scorecard.csv")
    figures = [save(scenario_figure(run, m), out / f"scorecard_{m}.png") for m in ("rmse_position_m",
                                                                                   "rotor_ripple_amplitude_rad_s")]
    values = estimates(run)
    lines = [f"# Scorecard of {run.candidate}", ""]
    if command:
        lines += [f"`{command}`", ""]
    period = f"its sample period `{run.sample_period}`" if run.sample_period else "no sample-period parameter (it "\
        "runs at the communication step in the period scenarios)"
    where = (f"{run.candidate}, one of the five built-in controllers, flew on its own wind system (the realistic loop, "
             "the wind calm but for the torque gusts)" if run.builtin else
             f"{run.candidate} flew in the AttitudeController's place in the realistic loop (RealisticWind.ssd, the "
             "wind calm but for the torque gusts)")
    beside = "beside the other four" if run.builtin else "beside the five built-in controllers"
    lines += [f"{where}, {len(run.scenarios)} scenarios x {run.seeds} paired seeds of "
              f"{run.stop_time:g} s{' (quick)' if run.quick else ''}, {beside} on the "
              f"same seeds; {period}. {_cost(run)}.", "",
              "Each cell: the mean over the seeds whose runs finished, with its 95 % confidence interval (Student's "
              "t; a bare number where the runs do not vary). Lower is better for every metric.", ""]
    for metric in SCORE_METRICS:
        title, factor, unit = SHOWN[metric]
        lines += [f"## {title} [{unit}]", "", f"`{metric}`: {STUDY_METRICS.get(metric) or MEANING.get(metric, metric)}", "",
                  "| scenario | " + " | ".join(run.results) + " |", "|---" * (len(run.results) + 1) + "|"]
        for scenario in run.scenarios:
            lines.append(f"| {scenario} | " + " | ".join(_show(values[(n, scenario, metric)], factor)
                                                      for n in run.results) + " |")
        lines.append("")
    lines += ["## Paired differences and decisions", "",
              f"{run.candidate} minus each {'other ' if run.builtin else ''}built-in controller, per scenario, over the seeds both finished: the mean "
              "difference with its 95 % CI, and the study's decision rule (a difference inside 5 % of the smaller "
              f"mean is *equivalent*; Holm's correction over the {len(run.comparisons)} comparisons of this "
              "scorecard; *undecided* where the test does not reject at 5 %).", ""]
    for metric in DECIDED_METRICS:
        title, factor, unit = SHOWN[metric]
        lines += [f"### {title} [{unit}]", "", "| scenario | vs | difference | decision |", "|---|---|---|---|"]
        for c in run.comparisons:
            if c.metric != metric:  # type: ignore[attr-defined]
                continue
            d = c.difference
            diff = f"{factor * c.mean_difference:+.4g}" + (f" [{factor * d.low:+.4g}, {factor * d.high:+.4g}]"
                                                           if d is not None else "")
            verdict = {"a better": f"**{run.candidate} better**", "b better": f"{c.b} better"}.get(c.decision,
                                                                                                  c.decision)
            lines.append(f"| {c.scenario} | {c.b} | {diff} | {verdict} |")  # type: ignore[attr-defined]
        lines.append("")
    lines += ["## Black-box margins of the roll loop", "",
              "Measured through the co-simulation alone: the LoopInjection block between the controller and the "
              "allocator adds a sinusoid to the roll torque (RealisticInjection.ssd: the motor block, exact "
              "measurements, about hover with the position loop open), and L = -U_c / U_applied is read from its "
              "inputs and outputs; secant iterations find where |L| = 1 and where arg L = -180 deg (model §18). "
              "Nothing of the controller's equations is used.", "",
              "| controller | gain crossover [rad/s] | phase margin [deg] | phase crossover [rad/s] | gain margin [dB] |",
              "|---|---|---|---|---|"]
    for name, m in run.margins.items():
        if isinstance(m, CosimMargins):
            lines.append(f"| {name} | {m.crossover_rad_s:.4g} | {m.phase_margin_deg:.4g} | "
                         f"{m.phase_crossover_rad_s:.4g} | {m.gain_margin_db:.4g} |")
        else:
            lines.append(f"| {name} | not found: {m.replace('|', '/')[:200]} | | | |")
    lines += ["", "## Runs that did not finish", ""]
    if run.failures:
        lines += ["| controller | scenario | seed | status | at t [s] | message |", "|---|---|---|---|---|---|"]
        for f in run.failures:
            t = f.time_s
            lines.append(f"| {f.controller} | {f.scenario} | {f.seed} | {f.status} | "
                         f"{'' if t is None else f'{t:g}'} | {f.message.replace('|', '/')[:300]} |")
    else:
        lines.append("None: every run of every controller finished.")
    lines += ["", "## Figures", ""] + [f"![{p.stem}]({p.name})" for p in figures] + [""]
    md = out / "scorecard.md"
    md.write_text("\n".join(lines), encoding="utf-8")
    return md, table, figures
