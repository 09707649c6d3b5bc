"""Figures of `quadcosim compare`: tracking, the roll torque of each function, a summary, the sensitivity grid.

Built as matplotlib `Figure` objects without pyplot (no global backend or state is changed)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.transforms import blended_transform_factory

from ..studies.compare import CHATTERING_SIGNAL, FUNCTIONS, SIGN, Case, Outcome, Plan, onset_width, pareto_front
from ..studies.metrics import column, realised
from .figures import controls as run_controls
from .figures import save

COLOURS = dict(zip(FUNCTIONS, ("tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple")))
PERIOD_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")

Series = Mapping[str, np.ndarray]


def _paths(series: dict[str, Series]):
    """(function, run, actual x y z, desired x y z) of every run that recorded the plant and the reference."""
    for f, r in series.items():
        p = [column(r, q, ("Plant",)) for q in ("x", "y", "z")]
        d = [column(r, q + "_d", ("Reference",)) for q in ("x", "y", "z")]
        if all(v is not None for v in p + d) and len(r["time"]) >= 2:
            yield f, r, p, d


def tracking(series: dict[str, Series], path: Path) -> Path | None:
    """X-Y path of every function against the reference, and the position error norm over time."""
    fig = Figure(figsize=(11.5, 4.6))
    a, b = fig.subplots(1, 2)
    drawn = False
    for f, r, p, d in _paths(series):
        if not drawn:
            a.plot(d[0], d[1], "k--", lw=1.4, label="desired")
        drawn = True
        a.plot(p[0], p[1], lw=0.9, color=COLOURS.get(f), label=f)
        error = np.sqrt(sum((pi - di) ** 2 for pi, di in zip(p, d)))
        b.plot(r["time"], 1e3 * error, lw=0.8, color=COLOURS.get(f), label=f)
    if not drawn:
        return None
    a.set(xlabel="x [m]", ylabel="y [m]", title="X-Y trajectory", aspect="equal")
    a.legend(fontsize=8)
    b.set(xlabel="time [s]", ylabel="|e_p| [mm]", title="position error")
    b.set_ylim(bottom=0.0)
    b.legend(fontsize=8)
    b.grid(alpha=0.3, which="both")
    return save(fig, path)


def controls(series: dict[str, Series], outcomes: dict[str, Outcome], path: Path,
             zoom_s: float = 0.1) -> Path | None:
    """The realised roll torque of each function: the whole run and a zoom of zoom_s in the middle (Figs 10-14)."""
    torques = {f: realised(r, CHATTERING_SIGNAL) for f, r in series.items()}
    rows = [(f, series[f], u) for f, u in torques.items() if u is not None and len(u) > 1]
    if not rows:
        return None
    fig = Figure(figsize=(11.5, 1.9 * len(rows) + 0.6))
    axes = fig.subplots(len(rows), 2, squeeze=False,
                             gridspec_kw={"width_ratios": [3, 1]})
    for (f, r, u), (whole, zoom) in zip(rows, axes):
        t = r["time"]
        whole.plot(t, 1e3 * u, lw=0.5, color=COLOURS.get(f))
        o = outcomes.get(f)
        tv = f", TV {o.tv_rate():.3g} N m/s" if o is not None and o.ok else ""
        whole.set_ylabel(f"{f}\n{CHATTERING_SIGNAL} [mN m]")
        whole.set_title(f"{f}{tv}", fontsize=9, loc="left")
        mid = t[0] + 0.5 * (t[-1] - t[0])
        m = (t >= mid) & (t <= mid + zoom_s)
        zoom.plot(t[m], 1e3 * u[m], lw=0.8, marker=".", ms=2, color=COLOURS.get(f))
        for ax in (whole, zoom):
            ax.grid(alpha=0.3)
    axes[0, 1].set_title(f"zoom, {1e3 * zoom_s:g} ms", fontsize=9)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    return save(fig, path)


def _zoom_window(t: np.ndarray, width_s: float = 0.1) -> tuple[float, float]:
    mid = t[0] + 0.5 * (t[-1] - t[0])
    return mid, min(t[-1], mid + width_s)


def tracking_3d(series: dict[str, Series], path: Path) -> Path | None:
    """The 3-D path of every function against the reference (the paper's Fig. 5)."""
    fig = Figure(figsize=(7.0, 5.6))
    ax = fig.add_subplot(projection="3d")
    drawn = False
    for f, _r, p, d in _paths(series):
        if not drawn:
            ax.plot(*d, "k--", lw=1.4, label="desired")
        drawn = True
        ax.plot(*p, lw=0.8, color=COLOURS.get(f), label=f)
    if not drawn:
        return None
    ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title="3-D trajectory tracking")
    ax.legend(fontsize=8)
    return save(fig, path)


def _per_axis(series: dict[str, Series], path: Path, title: str, signal, unit: str, scale: float,
              reference: bool = False, label: str = "{}") -> Path | None:
    """Three rows (phi, theta, psi) of `signal(run, axis)` for every function, with a 0.1 s zoom column."""
    axes_names = ("phi", "theta", "psi")
    rows = {f: r for f, r in series.items() if len(r["time"]) > 1 and signal(r, "phi") is not None}
    if not rows:
        return None
    fig = Figure(figsize=(11.5, 7.2))
    axes = fig.subplots(3, 2, sharex="col", gridspec_kw={"width_ratios": [3, 1]})
    for i, a in enumerate(axes_names):
        for f, r in rows.items():
            t, v = r["time"], signal(r, a)
            if v is None:
                continue
            lo, hi = _zoom_window(t)
            m = (t >= lo) & (t <= hi)
            axes[i, 0].plot(t, scale * v, lw=0.7, color=COLOURS.get(f), label=f)
            axes[i, 1].plot(t[m], scale * v[m], lw=0.8, marker=".", ms=1.5, color=COLOURS.get(f))
        if reference:
            r = next(iter(rows.values()))
            d = column(r, a + "_d", ("PositionController", "Reference"))
            if d is not None:
                axes[i, 0].plot(r["time"], scale * d, "k--", lw=1.0, label="desired")
        axes[i, 0].set_ylabel(f"{label.format(a)} [{unit}]")
        for ax in axes[i]:
            ax.grid(alpha=0.3)
    t = next(iter(rows.values()))["time"]
    lo, hi = _zoom_window(t)
    axes[0, 0].set_title(title)
    axes[0, 1].set_title(f"zoom {lo:.2f}-{hi:.2f} s", fontsize=9)
    axes[0, 0].legend(fontsize=7, ncol=3, loc="upper right")
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    for ax in axes[:, 1]:
        ax.locator_params(axis="x", nbins=3)
    return save(fig, path)


def attitude(series: dict[str, Series], path: Path) -> Path | None:
    """Roll, pitch and yaw of every function against the desired angles (the paper's Fig. 7)."""
    return _per_axis(series, path, "attitude", lambda r, a: column(r, a, ("Plant",)), "deg", 180 / math.pi,
                     reference=True)


def attitude_errors(series: dict[str, Series], path: Path) -> Path | None:
    """The attitude errors of every function (the paper's Fig. 8)."""
    def error(r, a):
        actual, desired = column(r, a, ("Plant",)), column(r, a + "_d", ("PositionController", "Reference"))
        if actual is None or desired is None:
            return None
        return np.remainder(actual - desired + np.pi, 2 * np.pi) - np.pi
    return _per_axis(series, path, "attitude errors", error, "deg", 180 / math.pi, label="e_{}")


def sliding_surfaces(series: dict[str, Series], path: Path) -> Path | None:
    """The sliding variables s_phi, s_theta, s_psi of every function (the paper's Fig. 9)."""
    return _per_axis(series, path, "sliding surfaces", lambda r, a: column(r, f"s_{a}"), "rad/s", 1.0,
                     label="s_{}")


def controls_of(function: str, run: Series, path: Path) -> Path | None:
    """u1..u4 of one function with a 0.1 s zoom panel (the paper's Figs 10-14)."""
    t = run["time"]
    if len(t) < 2:
        return None
    fig = run_controls(run, title=f"control signals, {function}", zoom=_zoom_window(t))
    return None if fig is None else save(fig, path)


def summary(plan: Plan, outcomes: dict[Case, Outcome], path: Path) -> Path | None:
    """Bars: 3-D position RMSE and TV rate of the chattering torque (log scale) per function."""
    done = [(c.function, outcomes[c]) for c in plan.comparison if outcomes[c].ok]
    if not done:
        return None
    names = [f for f, _ in done]
    colours = [COLOURS.get(f) for f in names]
    fig = Figure(figsize=(10, 3.8))
    a, b = fig.subplots(1, 2)
    for ax, values, label, scale in ((a, [1e3 * o.position_rmse_m() for _, o in done], "position RMSE [mm]", "linear"),
                                     (b, [o.tv_rate() for _, o in done], f"TV rate of {CHATTERING_SIGNAL} [N m/s]", "log")):
        bars = ax.bar(names, values, color=colours)
        ax.bar_label(bars, labels=[f"{v:.3g}" for v in values], fontsize=8)
        ax.set(ylabel=label, yscale=scale)
        ax.grid(alpha=0.3, axis="y", which="both")
    a.set_title("tracking")
    b.set_title("chattering")
    return save(fig, path)


def sensitivity(plan: Plan, outcomes: dict[Case, Outcome], path: Path) -> Path | None:
    """Chattering (top) and tracking (bottom) against the width, one curve per control period (log-log).

    The dotted vertical lines are the onset estimates w = lambda1 Tc / (2 - lambda2 Tc) of each period,
    the dashed horizontal lines sign at that period; x marks a run that diverged.
    """
    smooth = [f for f in plan.functions if f != SIGN]
    if not plan.grid or not smooth:
        return None
    fig = Figure(figsize=(max(7.0, 3.9 * len(smooth) + 0.6), 7.0), layout="constrained")
    axes = fig.subplots(2, len(smooth), squeeze=False, sharex=True)
    for j, f in enumerate(smooth):
        top, bottom = axes[0, j], axes[1, j]
        for i, p in enumerate(plan.grid_periods):
            colour = PERIOD_COLOURS[i % len(PERIOD_COLOURS)]
            cells = sorted((outcomes[c] for c in plan.grid if c.function == f and c.period == p),
                           key=lambda o: o.case.smooth_width)
            ok = [o for o in cells if o.ok]
            label = f"Tc = {1e3 * p:g} ms"
            top.plot([o.case.smooth_width for o in ok], [o.tv_rate() for o in ok], "o-", ms=4, color=colour, label=label)
            bottom.plot([o.case.smooth_width for o in ok], [1e3 * o.position_rmse_m() for o in ok], "o-", ms=4, color=colour,
                        label=label)
            w_onset = onset_width(p, plan.lambda1, plan.lambda2)
            if math.isfinite(w_onset):
                for ax in (top, bottom):
                    ax.axvline(w_onset, color=colour, ls=":", lw=1.2)
            sign = outcomes.get(Case(SIGN, None, p))
            if sign is not None and sign.ok:
                top.axhline(sign.tv_rate(), color=colour, ls="--", lw=0.8)
                bottom.axhline(1e3 * sign.position_rmse_m(), color=colour, ls="--", lw=0.8)
            failed = [o.case.smooth_width for o in cells if not o.ok]
            for ax in (top, bottom) if failed else ():  # at the top edge: a diverged run has no value
                (marks,) = ax.plot(failed, [0.96] * len(failed), "x", ms=8, mew=2, color=colour,
                                   transform=blended_transform_factory(ax.transData, ax.transAxes))
                marks.set_in_layout(False)
        top.set(title=f, xscale="log", yscale="log")
        bottom.set(xscale="log", yscale="log", xlabel="boundary-layer width w [rad/s]")
        for ax in (top, bottom):
            ax.grid(alpha=0.3, which="both")
    axes[0, 0].set_ylabel(f"TV rate of {CHATTERING_SIGNAL} [N m/s]")
    axes[1, 0].set_ylabel("position RMSE [mm]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    handles += [Line2D([], [], color="k", ls=":"), Line2D([], [], color="k", ls="--"),
                Line2D([], [], color="k", marker="x", ls="none", mew=2)]
    labels += ["onset estimate", "sign", "diverged"]
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 6), fontsize=8, frameon=False)
    fig.suptitle("sensitivity to the boundary-layer width and the control period", fontsize=11)
    return save(fig, path, tight=False)


def pareto_figure(curves: Mapping[str, list[tuple[float, float, str]]], xlabel: str, ylabel: str, title: str,
                  sign: Mapping[str, tuple[float, float]] | None = None) -> Figure | None:
    """Tracking against chattering, one curve per function over its parameter (each point labelled, e.g. with
    its width), the Pareto-optimal points of each curve filled; `sign` adds sign's points (label -> (x, y)).

    Args:
        curves: function -> [(chattering, tracking, label)], in the parameter's order.
    """
    if not any(curves.values()):
        return None
    fig = Figure(figsize=(7.6, 5.6), layout="constrained")
    ax = fig.subplots()
    for f, points in curves.items():
        if not points:
            continue
        xs, ys, labels = zip(*points)
        (line,) = ax.plot(xs, ys, "-", color=COLOURS.get(f.split(",")[0].split()[0]), lw=1.0, alpha=0.8, label=f)
        colour = line.get_color()  # the function's colour, else the next of the cycle
        front = set(pareto_front([(x, y) for x, y, _ in points]))
        for i, (x, y, label) in enumerate(points):
            ax.plot([x], [y], "o", ms=5, color=colour, mfc=colour if i in front else "white")
            ax.annotate(label, (x, y), textcoords="offset points", xytext=(3, 3), fontsize=6, color=colour)
    for i, (label, (x, y)) in enumerate((sign or {}).items()):
        ax.plot([x], [y], "*", ms=11 - 2 * (i % 3), color=COLOURS[SIGN], alpha=1.0 - 0.25 * (i % 3), label=label)
    ax.set(xscale="log", yscale="log", xlabel=xlabel, ylabel=ylabel, title=title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return fig


def pareto(plan: Plan, outcomes: dict[Case, Outcome], path: Path) -> Path | None:
    """Attitude RMSE against the TV rate of the torque over the grid's widths, per function, at the comparison's
    control period (else the grid's first; sensitivity.png shows every period)."""
    smooth = [f for f in plan.functions if f != SIGN]
    if not plan.grid or not smooth or len(plan.grid_widths) < 2:
        return None
    curves, signs = {}, {}
    period = plan.period if plan.period in plan.grid_periods else plan.grid_periods[0]
    for p in (period,):
        for f in smooth:
            cells = sorted((outcomes[c] for c in plan.grid if c.function == f and c.period == p and outcomes[c].ok),
                           key=lambda o: o.case.smooth_width)
            curves[f"{f}, Tc = {1e3 * p:g} ms"] = [(o.tv_rate(), math.degrees(o.attitude_rmse_rad()), f"{o.case.smooth_width:g}")
                                                   for o in cells]
        sign = outcomes.get(Case(SIGN, None, p))
        if sign is not None and sign.ok:
            signs[f"sign, Tc = {1e3 * p:g} ms"] = (sign.tv_rate(), math.degrees(sign.attitude_rmse_rad()))
    fig = pareto_figure(curves, f"chattering: TV rate of {CHATTERING_SIGNAL} [N m/s]", "attitude RMSE [deg]",
                        "Tracking against chattering over the width (filled: Pareto-optimal)", signs)
    return None if fig is None else save(fig, path, tight=False)


def comparison_figures(plan: Plan, outcomes: dict[Case, Outcome], series: dict[str, Series],
                       out_dir: Path) -> dict[str, Path]:
    """Every figure the runs allow, by name: tracking, controls, summary and (with a grid) sensitivity."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    by_function = {c.function: outcomes[c] for c in plan.comparison}
    made = {
        "tracking_3d": tracking_3d(series, out_dir / "tracking_3d.png"),
        "tracking": tracking(series, out_dir / "tracking.png"),
        "attitude": attitude(series, out_dir / "attitude.png"),
        "attitude_errors": attitude_errors(series, out_dir / "attitude_errors.png"),
        "sliding_surfaces": sliding_surfaces(series, out_dir / "sliding_surfaces.png"),
        "controls": controls(series, by_function, out_dir / "controls.png"),
        **{f"controls_{f}": controls_of(f, r, out_dir / f"controls_{f}.png") for f, r in series.items()},
        "summary": summary(plan, outcomes, out_dir / "summary.png"),
        "sensitivity": sensitivity(plan, outcomes, out_dir / "sensitivity.png"),
        "pareto": pareto(plan, outcomes, out_dir / "pareto.png"),
    }
    return {name: p for name, p in made.items() if p is not None}
