"""Figures of a closed-loop run: tracking (3-D and X-Y), attitude and its errors, sliding variables, controls.

Each function returns a matplotlib `Figure` (None when the recorded columns do not allow it), built
without pyplot: no global backend or state is changed, so a notebook's own plots stay as they are.
`run_figures` saves every figure of `quadcosim run`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np
from matplotlib.figure import Figure

from ..studies.metrics import column, is_flight, realised, wrap

AXES = ("x", "y", "z")
ANGLES = (("phi", "roll"), ("theta", "pitch"), ("psi", "yaw"))


def save(fig: Figure, path: Path, tight: bool = True) -> Path:
    """Write `fig` to `path` (the format from its suffix) at the reports' resolution."""
    if tight:
        fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def tracking_3d(results: Mapping[str, np.ndarray], title: str = "3-D trajectory tracking") -> Figure | None:
    p = [column(results, a, ("Plant",)) for a in AXES]
    r = [column(results, a + "_d", ("Reference",)) for a in AXES]
    if any(v is None for v in p + r):
        return None
    fig = Figure(figsize=(6.4, 5.2))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*r, "k--", lw=1.2, label="desired")
    ax.plot(*p, lw=1.0, label="quadrotor")
    ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title=title)
    ax.legend()
    return fig


def tracking_xy(results: Mapping[str, np.ndarray], title: str = "X-Y trajectory tracking") -> Figure | None:
    x, y = column(results, "x", ("Plant",)), column(results, "y", ("Plant",))
    xd, yd = column(results, "x_d", ("Reference",)), column(results, "y_d", ("Reference",))
    if any(v is None for v in (x, y, xd, yd)):
        return None
    t = results["time"]
    fig = Figure(figsize=(10, 4.4))
    (a, b) = fig.subplots(1, 2)
    a.plot(xd, yd, "k--", lw=1.2, label="desired")
    a.plot(x, y, lw=1.0, label="quadrotor")
    a.set(xlabel="x [m]", ylabel="y [m]", title=title, aspect="equal")
    a.legend()
    for name, actual, desired in (("x", x, xd), ("y", y, yd), ("z", column(results, "z", ("Plant",)),
                                                               column(results, "z_d", ("Reference",)))):
        if actual is not None and desired is not None:
            b.plot(t, 1e3 * (actual - desired), lw=0.9, label=f"e_{name}")
    b.set(xlabel="time [s]", ylabel="position error [mm]", title="position errors")
    b.legend()
    b.grid(alpha=0.3)
    return fig


def attitude(results: Mapping[str, np.ndarray]) -> Figure | None:
    t = results["time"]
    fig = Figure(figsize=(11, 7.5))
    axes = fig.subplots(3, 2, sharex=True)
    found = False
    for i, (a, label) in enumerate(ANGLES):
        actual = column(results, a, ("Plant",))
        desired = column(results, a + "_d", ("PositionController", "Reference"))
        if actual is None or desired is None:
            continue
        found = True
        axes[i, 0].plot(t, np.degrees(desired), "k--", lw=1.1, label=f"{a}_d")
        axes[i, 0].plot(t, np.degrees(actual), lw=0.9, label=a)
        axes[i, 0].set(ylabel=f"{label} [deg]")
        axes[i, 0].legend(loc="upper right")
        axes[i, 1].plot(t, np.degrees(wrap(actual - desired)), lw=0.8, color="tab:red")
        axes[i, 1].set(ylabel=f"e_{a} [deg]")
        for ax in axes[i]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_title("attitude")
    axes[0, 1].set_title("attitude errors")
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    if not found:
        return None
    return fig


def sliding_variables(results: Mapping[str, np.ndarray]) -> Figure | None:
    t = results["time"]
    series = [(a, column(results, f"s_{a}")) for a, _ in ANGLES]
    series = [(a, s) for a, s in series if s is not None]
    if not series:
        return None
    fig = Figure(figsize=(9, 2.3 * len(series)))
    axes = fig.subplots(len(series), 1, sharex=True, squeeze=False)
    for ax, (a, s) in zip(axes[:, 0], series):
        ax.plot(t, s, lw=0.8)
        ax.set(ylabel=f"s_{a} [rad/s]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_title("sliding variables")
    axes[-1, 0].set_xlabel("time [s]")
    return fig


def controls(results: Mapping[str, np.ndarray], title: str = "control signals",
             zoom: tuple[float, float] | None = None) -> Figure | None:
    """u1..u4 as realised by the rotors (commanded where no realised value is recorded), with a zoom column."""
    t = results["time"]
    names = ("u1", "u2", "u3", "u4")
    units = ("N", "N m", "N m", "N m")
    series = [realised(results, n) for n in names]
    if all(s is None for s in series):
        return None
    if zoom is None and len(t) > 1:
        mid = t[0] + 0.5 * (t[-1] - t[0])
        zoom = (mid, min(t[-1], mid + 0.1))
    fig = Figure(figsize=(11, 8))
    axes = fig.subplots(4, 2, sharex="col", gridspec_kw={"width_ratios": [3, 1]})
    for i, (n, u, s) in enumerate(zip(names, units, series)):
        if s is None:
            continue
        axes[i, 0].plot(t, s, lw=0.6)
        axes[i, 0].set(ylabel=f"{n} [{u}]")
        if zoom is not None:
            m = (t >= zoom[0]) & (t <= zoom[1])
            axes[i, 1].plot(t[m], s[m], lw=0.8, marker=".", ms=2)
        for ax in axes[i]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_title(title)
    if zoom is not None:
        axes[0, 1].set_title(f"zoom {zoom[0]:.2f}-{zoom[1]:.2f} s")
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    for ax in axes[:, 1]:
        ax.locator_params(axis="x", nbins=3)  # a narrow panel: few ticks that do not overlap
    return fig


def rotor_speeds(results: Mapping[str, np.ndarray]) -> Figure | None:
    """The four rotor speeds (the plant's, after the motors where there are motors), with a 0.1 s zoom."""
    t = results["time"]
    speeds = [s for i in range(1, 5) if (s := column(results, f"Omega{i}", ("Plant", "Motors"))) is not None]
    if len(speeds) < 4 or len(t) < 2:
        return None
    commanded = [column(results, f"Omega{i}_cmd", ("Allocator",)) for i in range(1, 5)]
    fig = Figure(figsize=(11, 4.2))
    whole, zoom = fig.subplots(1, 2, gridspec_kw={"width_ratios": [3, 1]})
    mid = t[0] + 0.5 * (t[-1] - t[0])
    m = (t >= mid) & (t <= mid + 0.1)
    for i, (w, c) in enumerate(zip(speeds, commanded), start=1):
        (line,) = whole.plot(t, w, lw=0.8, label=f"Omega{i}")
        zoom.plot(t[m], w[m], lw=0.9, marker=".", ms=2, color=line.get_color())
        if c is not None:
            zoom.plot(t[m], c[m], lw=0.7, ls="--", color=line.get_color())
    whole.set(xlabel="time [s]", ylabel="rotor speed [rad/s]",
              title="rotor speeds" + (" (dashed in the zoom: commanded by the allocator)" if commanded[0] is not None else ""))
    whole.legend(fontsize=8, ncol=4)
    zoom.set(xlabel="time [s]", title=f"zoom {mid:.2f}-{mid + 0.1:.2f} s")
    zoom.locator_params(axis="x", nbins=3)
    for ax in (whole, zoom):
        ax.grid(alpha=0.3)
    return fig


def measured_against_true(results: Mapping[str, np.ndarray]) -> Figure | None:
    """What the sensors measured against the plant's true state (position and attitude), when there are sensors."""
    t = results["time"]
    candidates = [(a, column(results, a, ("Sensors",)) if f"Sensors.{a}" in results else None,
                   column(results, a, ("Plant",))) for a in ("x", "y", "z", "phi", "theta", "psi")]
    pairs = [(a, meas, true) for a, meas, true in candidates if meas is not None and true is not None]
    if not pairs or len(t) < 2:
        return None
    fig = Figure(figsize=(11, 2.0 * len(pairs) + 0.6))
    axes = fig.subplots(len(pairs), 2, sharex="col", squeeze=False, gridspec_kw={"width_ratios": [3, 1]})
    mid = t[0] + 0.5 * (t[-1] - t[0])
    m = (t >= mid) & (t <= mid + 0.1)
    for (a, meas, true), (whole, zoom) in zip(pairs, axes):
        scale, unit = (180 / np.pi, "deg") if a in ("phi", "theta", "psi") else (1.0, "m")
        for ax, sel in ((whole, slice(None)), (zoom, m)):
            ax.plot(t[sel], scale * meas[sel], lw=0.6, color="tab:orange", label="measured")
            ax.plot(t[sel], scale * true[sel], lw=0.9, color="k", label="true")
            ax.grid(alpha=0.3)
        whole.set_ylabel(f"{a} [{unit}]")
    axes[0, 0].set_title("measured (Sensors) against true (Plant)")
    axes[0, 0].legend(fontsize=8, loc="upper right")
    axes[0, 1].set_title(f"zoom {mid:.2f}-{mid + 0.1:.2f} s", fontsize=9)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    for ax in axes[:, 1]:
        ax.locator_params(axis="x", nbins=3)
    return fig


#: the figures of `quadcosim run`, by file name
RUN_FIGURES = {"tracking_3d.png": tracking_3d, "tracking_xy.png": tracking_xy, "attitude.png": attitude,
               "sliding_variables.png": sliding_variables, "controls.png": controls, "rotors.png": rotor_speeds,
               "measurements.png": measured_against_true}


def outputs(results: Mapping[str, np.ndarray], most: int = 12) -> Figure | None:
    """Any system's recorded number outputs over time, one panel each (the first `most`); steps for the
    Integer and Boolean ones."""
    t = results["time"]
    names = [n for n, v in results.items() if n != "time" and v.dtype != object][:most]
    if not names or len(t) < 1:
        return None
    fig = Figure(figsize=(9, 1.7 * len(names) + 0.8))
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, names):
        v = results[name]
        if v.dtype.kind in "biu":
            ax.step(t, v.astype(float), where="post", lw=1.0)
        else:
            ax.plot(t, v, lw=0.9)
        ax.set_ylabel(name, rotation=0, ha="right", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].set_title("recorded outputs" + (f" (the first {most})" if len(names) == most else ""))
    axes[-1].set_xlabel("time [s]")
    return fig


def run_figures(results: Mapping[str, np.ndarray], out_dir: Path) -> list[Path]:
    """Save every figure of `quadcosim run` that the recorded columns allow into `out_dir`; their paths:
    the flight's figures for the quadrotor, else a plot of the recorded outputs."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if not is_flight(results):
        fig = outputs(results)
        return [] if fig is None else [save(fig, out_dir / "outputs.png")]
    made = []
    for name, figure in RUN_FIGURES.items():
        fig = figure(results)
        if fig is not None:
            made.append(save(fig, out_dir / name))
    return made
