"""Figures of the study (`quadcosim study`): Pareto fronts, the realistic comparison with its confidence
intervals, the lambda1 sweep and the mismatches. matplotlib `Figure` objects, built without pyplot."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from ..studies.findings import ATTITUDE, DEG, METRICS, POSITION, ROTOR_RIPPLE, TORQUE_RIPPLE, Findings
from ..studies.statistics import Estimate
from ..studies.study import CG, CONTROLLERS, NOMINAL, SMOOTH, WIND
from .compare_figures import COLOURS, pareto_figure
from .figures import save

CONTROLLER_COLOURS = {**COLOURS, "sat k2=0": "tab:cyan", "STA": "tab:brown", "PID matched": "tab:gray"}


def _err(e: Estimate | None, scale: float) -> tuple[float, float, float]:
    """(mean, lower error, upper error) for errorbar; NaN without an estimate."""
    if e is None:
        return math.nan, 0.0, 0.0
    return scale * e.mean, scale * (e.mean - e.low), scale * (e.high - e.mean)


def pareto_ideal(f: Findings, lambda1: float = 1.0) -> Figure | None:
    """The ideal world's fronts at one lambda1: attitude RMSE against the TV rate of u2 over the width, per function."""
    curves = {fn: [(p.chattering, DEG * p.attitude, f"{p.width:g}") for p in
                   sorted((p for p in f.fronts.points if p.lambda1 == lambda1 and p.function == fn and
                           p.regime in ("smooth", "chatters")), key=lambda p: p.width)] for fn in SMOOTH}
    sign = f.fronts.sign.get(lambda1)
    signs = {"sign": (sign.chattering, DEG * sign.attitude)} if sign is not None and sign.regime != "failed" else {}
    return pareto_figure(curves, "chattering: TV rate of u2 [N m/s]", "attitude RMSE [deg]",
                         f"Ideal world, lambda1 = {lambda1:g}: attitude against chattering over w (filled: Pareto-optimal)",
                         signs)


def pareto_ideal_lambda1(f: Findings, function: str = "sat") -> Figure | None:
    """One function's front at every lambda1 of the study (and sign's point at each)."""
    lambdas = sorted({p.lambda1 for p in f.fronts.points})
    curves = {f"{function}, lambda1 = {l1:g}": [(p.chattering, DEG * p.attitude, f"{p.width:g}") for p in sorted(
        (p for p in f.fronts.points if p.lambda1 == l1 and p.function == function and p.regime in ("smooth", "chatters")),
        key=lambda p: p.width)] for l1 in lambdas}
    signs = {f"sign, lambda1 = {l1:g}": (p.chattering, DEG * p.attitude) for l1, p in f.fronts.sign.items()
             if p.regime != "failed"}
    fig = pareto_figure(curves, "chattering: TV rate of u2 [N m/s]", "attitude RMSE [deg]",
                        f"Ideal world: the front of {function} over w at each lambda1", signs)
    return fig


def pareto_realistic(f: Findings) -> Figure | None:
    """sat over the width under noise and lag: attitude RMSE against the roll-torque ripple, means with 95 % CIs,
    with the other controllers' nominal points."""
    pts = [p for p in f.width_front.points if p.attitude is not None and p.ripple is not None]
    if not pts:
        return None
    fig = Figure(figsize=(7.6, 5.6), layout="constrained")
    ax = fig.subplots()
    xs = [_err(p.ripple, 1e3) for p in pts]
    ys = [_err(p.attitude, DEG) for p in pts]
    ax.errorbar([x[0] for x in xs], [y[0] for y in ys], xerr=np.array([x[1:] for x in xs]).T,
                yerr=np.array([y[1:] for y in ys]).T, fmt="o-", color=COLOURS["sat"], label="sat over w", capsize=3)
    for p, x, y in zip(pts, xs, ys):
        ax.annotate(f"w={p.width:g}", (x[0], y[0]), textcoords="offset points", xytext=(4, 4), fontsize=7)
    for c in CONTROLLERS:
        if c == "sat" or not f.pool.has(NOMINAL, c):
            continue
        x = _err(f.pool.estimate(NOMINAL, c, TORQUE_RIPPLE), 1e3)
        y = _err(f.pool.estimate(NOMINAL, c, ATTITUDE), DEG)
        ax.errorbar([x[0]], [y[0]], xerr=[[x[1]], [x[2]]], yerr=[[y[1]], [y[2]]], fmt="s",
                    color=CONTROLLER_COLOURS.get(c), label=f"{c} (w = 0.01)" if c in COLOURS and c != "sign" else c,
                    capsize=3)
    ax.set(xscale="log", xlabel="roll-torque ripple at the rotors, RMS above 10 Hz [mN m]",
           ylabel="attitude RMSE [deg]", title="Realistic world (motors 20 ms, sensor noise): the width, 95 % CIs")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return fig


FAMILY_COLOURS = {"ISMC": COLOURS["sat"], "PID": "tab:gray", "STA": "tab:brown", "LQG": "tab:purple", "INDI": "k"}


def fronts_figure(f: Findings) -> Figure | None:
    """The iso-chattering fronts: position RMSE and clean attitude RMSE against the rotor-speed ripple (log axes),
    one curve per family over its parameter with 95 % CIs, INDI a point; the levels Pareto-optimal among every
    family filled, the others open."""
    fr = f.iso
    if fr is None:
        return None
    fig = Figure(figsize=(11.5, 5.2), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, metric in zip(axes, (POSITION, ATTITUDE)):
        m = METRICS[metric]
        joint = set(fr.joint.get(metric, []))
        for family, levels in fr.levels.items():
            pts = [(lv, lv.estimate(fr.ripple_metric), lv.estimate(metric)) for lv in levels]
            pts = [(lv, x, y) for lv, x, y in pts if x is not None and y is not None]
            if not pts:
                continue
            colour = FAMILY_COLOURS.get(family)
            xs, ys = [_err(x, 1.0) for _, x, _ in pts], [_err(y, m.scale) for _, _, y in pts]
            single = len(pts) == 1
            ax.errorbar([x[0] for x in xs], [y[0] for y in ys], xerr=np.array([x[1:] for x in xs]).T,
                        yerr=np.array([y[1:] for y in ys]).T, fmt="*" if single else "-", color=colour, capsize=2,
                        lw=1.0, ms=12 if single else 0, label=f"{family}" + ("" if single else f" ({len(pts)} levels)"))
            for (lv, _, _), x, y in zip(pts, xs, ys):
                if not single:
                    filled = (family, lv.label) in joint
                    ax.plot([x[0]], [y[0]], "o", ms=5, color=colour, mfc=colour if filled else "white")
                ax.annotate(lv.label.split(" ", 1)[-1] if not single else "", (x[0], y[0]), textcoords="offset points",
                            xytext=(3, 3), fontsize=6, color=colour)
        ax.set(xscale="log", yscale="log", xlabel="rotor-speed ripple (sqrt 2 x RMS above 10 Hz) [rad/s]",
               ylabel=f"{m.label} [{m.unit}]")
        plain = FuncFormatter(lambda v, _: f"{v:g}")  # 0.6, 1, 2 rather than 6 x 10^-1
        ax.xaxis.set_major_formatter(plain)
        ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}" if f"{v:g}"[0] in "25" else ""))
        ax.yaxis.set_major_formatter(plain)
        ax.yaxis.set_minor_formatter(plain)
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=7)
    fig.suptitle("Iso-chattering fronts, realistic world: means with 95 % CIs (filled: Pareto-optimal among all)",
                 fontsize=10)
    return fig


def realistic(f: Findings, conditions: Sequence[str] = (NOMINAL, CG, WIND),
              metrics: Sequence[str] = (POSITION, ATTITUDE, ROTOR_RIPPLE, TORQUE_RIPPLE)) -> Figure | None:
    """Means with 95 % CIs of each controller, one column per condition, one row per metric."""
    conds = [c for c in conditions if c in f.pool.conditions()]
    if not conds:
        return None
    fig = Figure(figsize=(4.3 * len(conds) + 0.5, 2.6 * len(metrics) + 0.6), layout="constrained")
    axes = fig.subplots(len(metrics), len(conds), squeeze=False)
    for j, cond in enumerate(conds):
        present = [c for c in CONTROLLERS if f.pool.has(cond, c)]
        for i, name in enumerate(metrics):
            m = METRICS[name]
            ax = axes[i, j]
            vals = [_err(f.pool.estimate(cond, c, name), m.scale) for c in present]
            ax.bar(range(len(present)), [v[0] for v in vals], yerr=np.array([v[1:] for v in vals]).T, capsize=3,
                   color=[CONTROLLER_COLOURS.get(c, "0.5") for c in present])
            ax.set_xticks(range(len(present)), present, rotation=35, fontsize=7, ha="right")
            ax.grid(alpha=0.3, axis="y")
            if j == 0:
                ax.set_ylabel(f"{m.label} [{m.unit}]", fontsize=8)
            if i == 0:
                ax.set_title(cond, fontsize=10)
    fig.suptitle("Realistic world: means over the seeds with 95 % confidence intervals", fontsize=11)
    return fig


def lambda1_figure(f: Findings) -> Figure | None:
    """Attitude RMSE (top) and rotor-speed ripple (bottom) against lambda1, one column per condition, one line per
    controller kind (95 % CIs)."""
    conds = list(dict.fromkeys(p.condition for p in f.lambda1))
    if not conds:
        return None
    fig = Figure(figsize=(3.6 * len(conds) + 0.6, 6.2), layout="constrained")
    axes = fig.subplots(2, len(conds), squeeze=False)
    colours = {"sign": COLOURS["sign"], "sat, fixed w": COLOURS["sat"], "sat, fixed lambda": "tab:cyan"}
    for j, cond in enumerate(conds):
        here = [p for p in f.lambda1 if p.condition == cond]
        for kind in dict.fromkeys(p.kind for p in here):
            pts = [p for p in here if p.kind == kind]
            if kind == "sat, fixed lambda":  # lambda1 = 1 is the fixed-width run
                pts += [p for p in here if p.kind == "sat, fixed w" and p.lambda1 == 1.0]
            pts.sort(key=lambda p: p.lambda1)
            for i, (key, scale) in enumerate((("attitude", DEG), ("rotor_ripple", 1.0))):
                e = [_err(getattr(p, key), scale) for p in pts]
                axes[i, j].errorbar([p.lambda1 for p in pts], [v[0] for v in e],
                                    yerr=np.array([v[1:] for v in e]).T if e else None, fmt="o-", capsize=3,
                                    color=colours.get(kind), label=kind)
        axes[0, j].set_title(cond, fontsize=9)
        for i, key in enumerate(("attitude", "rotor_ripple")):
            positive = any(getattr(p, key) is not None and getattr(p, key).mean > 0.0 for p in here)
            axes[i, j].set(xscale="log", yscale="log" if positive else "linear")
            axes[i, j].grid(alpha=0.3, which="both")
        axes[1, j].set_xlabel("lambda1 [rad/s^2] (I lambda1 = 7.5e-3 lambda1 N m)", fontsize=8)
    axes[0, 0].set_ylabel("attitude RMSE [deg]")
    axes[1, 0].set_ylabel("rotor-speed ripple [rad/s]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("lambda1: the margin against the gain, and its cost at the rotors (95 % CIs)", fontsize=10)
    return fig


def mismatch_figure(f: Findings) -> Figure | None:
    """Each mismatch's effect on the attitude RMSE, relative to nominal on the same seeds (95 % CI), per controller."""
    effects = [e for e in f.effects if e.difference is not None and e.metric == ATTITUDE]
    if not effects:
        return None
    conds = list(dict.fromkeys(e.condition for e in effects))
    ctrls = [c for c in CONTROLLERS if any(e.controller == c for e in effects)]
    fig = Figure(figsize=(max(7.0, 0.9 * len(conds) * max(1, len(ctrls)) / 2.5 + 2), 4.8), layout="constrained")
    ax = fig.subplots()
    width = 0.8 / max(1, len(ctrls))
    for k, c in enumerate(ctrls):
        xs, ys, lo, hi = [], [], [], []
        for i, cond in enumerate(conds):
            e = next((e for e in effects if e.condition == cond and e.controller == c), None)
            if e is None:
                continue
            d = e.difference
            assert d is not None  # an effect is its comparison with the nominal condition
            nominal = d.b_mean
            xs.append(i + (k - (len(ctrls) - 1) / 2) * width)
            ys.append(100 * d.mean_difference / nominal)
            ci = d.difference
            lo.append(100 * (d.mean_difference - ci.low) / nominal if ci is not None else 0.0)
            hi.append(100 * (ci.high - d.mean_difference) / nominal if ci is not None else 0.0)
        ax.bar(xs, ys, width=width, yerr=[lo, hi], capsize=2, color=CONTROLLER_COLOURS.get(c, "0.5"), label=c)
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_xticks(range(len(conds)), conds, rotation=30, ha="right", fontsize=8)
    ax.set(ylabel="change of the attitude RMSE against nominal [%]",
           title="One mismatch at a time, and the CG offset: paired against nominal (95 % CIs)")
    ax.set_yscale("symlog", linthresh=10.0)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7, ncol=3)
    return fig


def noise_figure(f: Findings) -> Figure | None:
    """The roll-torque ripple of each sensor case (95 % CIs), after the fix and before it, with the model's
    predictions."""
    n = f.noise
    if n is None or not n.cases:
        return None
    sensors = list(dict.fromkeys(c.sensors for c in n.cases))
    omegas = sorted({c.omega_f for c in n.cases}, reverse=True)
    fig = Figure(figsize=(8.0, 4.8), layout="constrained")
    ax = fig.subplots()
    width = 0.8 / len(omegas)
    for k, w in enumerate(omegas):
        xs, ys, lo, hi, pred = [], [], [], [], []
        for i, name in enumerate(sensors):
            c = n.case(name, w)
            e = c.estimates.get(TORQUE_RIPPLE) if c is not None else None
            if c is None or e is None:
                continue
            x = i + (k - (len(omegas) - 1) / 2) * width
            mean, low, high = _err(e, 1e3)
            xs.append(x)
            ys.append(mean)
            lo.append(low)
            hi.append(high)
            if c.predicted is not None:
                pred.append((x, 1e3 * c.predicted.torque_ripple_Nm))
        ax.bar(xs, ys, width=width, yerr=[lo, hi], capsize=2, label=f"omega_f = {w:g} rad/s")
        if pred:
            ax.plot(*zip(*pred), "k_", ms=14, mew=2, label="predicted" if k == 0 else None)
    ax.set_xticks(range(len(sensors)), sensors, rotation=30, ha="right", fontsize=8)
    ax.set(ylabel="roll-torque ripple, RMS above 10 Hz [mN m]",
           title="Where the noise enters: one sensor group off at a time (sat, w = 0.01)")
    ax.grid(alpha=0.3, axis="y", which="both")
    ax.legend(fontsize=7)
    return fig


def study_figures(f: Findings, out_dir: Path) -> dict[str, Path]:
    """Every figure of the report, by name (pareto_ideal, pareto_ideal_lambda1, pareto_realistic, realistic,
    lambda1, mismatch, noise_paths, fronts), written to out_dir."""
    out_dir = Path(out_dir)
    made = {}
    for name, fig in (("pareto_ideal", pareto_ideal(f)), ("pareto_ideal_lambda1", pareto_ideal_lambda1(f)),
                      ("pareto_realistic", pareto_realistic(f)), ("realistic", realistic(f)),
                      ("lambda1", lambda1_figure(f)), ("mismatch", mismatch_figure(f)),
                      ("noise_paths", noise_figure(f)), ("fronts", fronts_figure(f))):
        if fig is not None:
            made[name] = save(fig, out_dir / f"{name}.png", tight=False)
    return made
