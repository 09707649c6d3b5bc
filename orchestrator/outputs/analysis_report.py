"""The linear analysis for people (`quadcosim analyze`, model §18): margins.csv, Bode and Nyquist diagrams, the
margins against the width, the sign limit cycle predicted and measured, and a short report.

Figures are matplotlib `Figure` objects built without pyplot; every sentence of the report comes from the
rows of margins.csv.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
from matplotlib.figure import Figure

from ..studies.analysis import INJECTION_COLUMNS, Analysis, Flight, agrees
from ..studies.linear import (MARGINS_COLUMNS, AxisLoop, axis_loop, frequency_response, loop_margins, open_loop,
                              sweep_frequencies)
from .figures import save

TAU_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink")


def _label(loop: AxisLoop) -> str:
    parts = [loop.switching if loop.switching == "sign" else f"{loop.switching} w={loop.width:g}"]
    parts.append(f"Tc={1e3 * loop.period_s:g} ms" if loop.discrete else "continuous")
    parts.append(f"tau_m={1e3 * loop.tau_m:g} ms")
    if loop.delay_samples:
        parts.append(f"+{loop.delay_samples} sample delay")
    return ", ".join(parts)


def bode_figure(loops: Sequence[AxisLoop], labels: Sequence[str] | None = None, points: int = 2000,
                injected: Sequence[tuple[AxisLoop, Any]] = ()) -> Figure:
    """Bode diagram of L for each loop (magnitude and phase against frequency, crossovers marked), with the loop gains
    measured by injection (`injected`: (loop, injection.LoopGainMeasurement) pairs) as crosses on their loop's curve.

    Returns a matplotlib Figure (no pyplot state); save it with fig.savefig(path).
    """
    labels = list(labels) if labels is not None else [_label(lp) for lp in loops]
    fig = Figure(figsize=(8.0, 6.5), layout="constrained")
    mag, ph = fig.subplots(2, 1, sharex=True)
    for loop, label in zip(loops, labels):
        omega = sweep_frequencies(loop, points)
        Lw = frequency_response(open_loop(loop), omega)
        line, = mag.semilogx(omega, 20 * np.log10(np.abs(Lw)), label=label)
        phase = np.degrees(np.unwrap(np.angle(Lw)))
        phase -= 360.0 * math.ceil((phase[0] + 180.0) / 360.0)  # the low end (three integrators) at -270 deg
        ph.semilogx(omega, phase, color=line.get_color())
        m = loop_margins(loop)
        if math.isfinite(m.crossover_rad_s):
            mag.plot([m.crossover_rad_s], [0.0], "o", color=line.get_color())
        shots = [g for lp, g in injected if lp == loop]
        if shots:
            w = [g.omega_rad_s for g in shots]
            measured_phase = np.degrees(np.angle([g.measured for g in shots]))
            # on the curve's branch: the same unwrapped phase as the model's at that frequency, within 180 deg
            model = np.interp(np.log(w), np.log(omega), phase)
            measured_phase = measured_phase + 360.0 * np.round((model - measured_phase) / 360.0)
            mag.plot(w, [g.measured_gain_db for g in shots], "x", ms=9, mew=2, color=line.get_color(),
                     label=f"measured by injection ({len(shots)})")
            ph.plot(w, measured_phase, "x", ms=9, mew=2, color=line.get_color())
    mag.axhline(0.0, color="0.5", lw=0.8)
    ph.axhline(-180.0, color="0.5", lw=0.8)
    mag.set_ylabel("|L| [dB]")
    ph.set_ylabel("phase of L [deg]")
    ph.set_xlabel("frequency [rad/s]")
    mag.set_ylim(-60, 120)
    mag.legend(fontsize=7)
    mag.set_title("Attitude loop broken at the actuator (model §18)")
    return fig


def nyquist_figure(loops: Sequence[AxisLoop], labels: Sequence[str] | None = None, points: int = 4000,
                   radius: float = 3.0) -> Figure:
    """Nyquist diagram of L near the critical point -1 (within `radius`), with the unit circle.

    Returns a matplotlib Figure (no pyplot state).
    """
    labels = list(labels) if labels is not None else [_label(lp) for lp in loops]
    fig = Figure(figsize=(6.5, 6.0), layout="constrained")
    ax = fig.subplots()
    t = np.linspace(0, 2 * math.pi, 361)
    ax.plot(np.cos(t), np.sin(t), color="0.7", lw=0.8)
    ax.plot([-1.0], [0.0], "k+", ms=12)
    for loop, label in zip(loops, labels):
        Lw = frequency_response(open_loop(loop), sweep_frequencies(loop, points))
        Lw = np.where(np.abs(Lw) <= 4 * radius, Lw, np.nan)
        line, = ax.plot(Lw.real, Lw.imag, label=label)
        ax.plot(Lw.real, -Lw.imag, color=line.get_color(), ls=":", lw=0.8)
    ax.set_xlim(-radius, radius)
    ax.set_ylim(-radius, radius)
    ax.set_aspect("equal")
    ax.set_xlabel("Re L")
    ax.set_ylabel("Im L")
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title("Nyquist diagram near -1 (solid: w > 0)")
    return fig


# ---- margins.csv -------------------------------------------------------------------------------------------
def _cell(value: Any) -> str:
    """A CSV cell: numbers as plain literals (numpy's types as Python's: repr(np.float64(1.0)) is not a number)."""
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return "" if math.isnan(value) else repr(float(value))
    return str(value)


def _write_table(rows: Iterable[dict[str, Any]], columns: Sequence[str], path: Path) -> Path:
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_cell(row.get(c)) for c in columns])
    return path


def write_margins(rows: Iterable[dict[str, Any]], path: Path) -> Path:
    """margins.csv: one row per axis, function, width, period and tau_m, the columns of MARGINS_COLUMNS
    (empty where a figure does not apply: the linear margins of sign, the limit cycle of a smooth function)."""
    return _write_table(rows, MARGINS_COLUMNS, path)


def write_injection(rows: Iterable[dict[str, Any]], path: Path) -> Path:
    """injection.csv: the roll loop gain measured by sinusoid injection, the columns of INJECTION_COLUMNS."""
    return _write_table(rows, INJECTION_COLUMNS, path)


def injection_findings(rows: Sequence[dict[str, Any]]) -> list[str]:
    """One sentence per row of injection.csv: measured against predicted at the crossover."""
    return [f"{r['switching']} w = {r['width']:g}, tau_m = {1e3 * r['tau_m']:g} ms: crossover "
            f"{r['measured_crossover_rad_s']:.4g} rad/s measured ({r['crossover_rad_s']:.4g} predicted), phase margin "
            f"{r['measured_phase_margin_deg']:.2f} deg ({r['phase_margin_deg']:.2f}); at the predicted crossover "
            f"|L| = {r['measured_gain_db']:+.4f} dB, arg L = {r['measured_phase_deg']:.2f} deg "
            f"({r['predicted_phase_deg']:.2f})" + ("" if r["inside_layer"] else " (|s| left the layer: not linear)")
            for r in rows]


def read_margins(path: Path) -> list[dict[str, Any]]:
    """The rows of a margins.csv with numbers as floats (NaN where empty) and the flags as booleans."""
    out = []
    with open(path, newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            typed: dict[str, Any] = {}
            for k, v in row.items():
                if v in ("True", "False"):
                    typed[k] = v == "True"
                elif k in ("axis", "switching", "regime", "poles"):
                    typed[k] = v
                else:
                    try:
                        typed[k] = float(v) if v != "" else math.nan
                    except ValueError:
                        typed[k] = v
            out.append(typed)
    return out


# ---- the analysis' own figures -----------------------------------------------------------------------------------
def _smooth_name(analysis: Analysis) -> str:
    name = analysis.setting.switching
    return name if name != "sign" else "sat"


def _roll(rows: Sequence[dict[str, Any]], switching: str, tau: float) -> list[dict[str, Any]]:
    return sorted((r for r in rows if r["axis"] == "roll" and r["switching"] == switching and r["tau_m"] == tau),
                  key=lambda r: r["width"])


def margins_figure(rows: Sequence[dict[str, Any]], switching: str = "sat") -> Figure | None:
    """Phase margin (top) and sensitivity peak (bottom) of the roll loop against the width, one line per tau_m;
    x marks a width at which the loop inside the layer is unstable, the dotted lines its critical width."""
    taus = sorted({r["tau_m"] for r in rows if r["axis"] == "roll" and r["switching"] == switching})
    if not taus:
        return None
    fig = Figure(figsize=(7.5, 6.5), layout="constrained")
    pm_ax, ms_ax = fig.subplots(2, 1, sharex=True)
    for i, tau in enumerate(taus):
        colour = TAU_COLOURS[i % len(TAU_COLOURS)]
        cells = _roll(rows, switching, tau)
        stable = [r for r in cells if r["stable"]]
        unstable = [r for r in cells if not r["stable"]]
        label = f"tau_m = {1e3 * tau:g} ms"
        pm_ax.plot([r["width"] for r in stable], [r["phase_margin_deg"] for r in stable], "o-", ms=4, color=colour,
                   label=label)
        ms_ax.plot([r["width"] for r in stable], [r["sensitivity_peak"] for r in stable], "o-", ms=4, color=colour)
        if unstable:
            pm_ax.plot([r["width"] for r in unstable], [0.0] * len(unstable), "x", ms=8, mew=2, color=colour)
        crit = cells[0]["critical_width"] if cells else math.nan
        if math.isfinite(crit) and crit > 0:
            for ax in (pm_ax, ms_ax):
                ax.axvline(crit, color=colour, ls=":", lw=1.0)
    ms_ax.axhline(2.0, color="0.5", lw=0.8, ls="--")
    pm_ax.axhline(0.0, color="0.5", lw=0.8)
    pm_ax.set(xscale="log", ylabel="phase margin [deg]",
              title=f"roll loop with {switching}: margins against the boundary-layer width (x: unstable)")
    ms_ax.set(xscale="log", yscale="log", xlabel="boundary-layer width w [rad/s]",
              ylabel="sensitivity peak Ms (dashed: 2)")
    for ax in (pm_ax, ms_ax):
        ax.grid(alpha=0.3, which="both")
    pm_ax.legend(fontsize=8)
    return fig


def limit_cycle_figure(rows: Sequence[dict[str, Any]], period_s: float) -> Figure | None:
    """Sign's roll limit cycle against tau_m: the describing function, the cycle a run of the sampled linear loop
    reaches, the range of the exact family of periodic solutions, and the co-simulation's measurement."""
    cells = sorted((r for r in rows if r["axis"] == "roll" and r["switching"] == "sign"), key=lambda r: r["tau_m"])
    if not cells:
        return None
    fig = Figure(figsize=(9.5, 3.8), layout="constrained")
    f_ax, a_ax = fig.subplots(1, 2)
    x = [1e3 * r["tau_m"] for r in cells]
    lo = [1.0 / (r["sampled_cycle_family_max_samples"] * period_s) for r in cells]
    hi = [1.0 / (r["sampled_cycle_family_min_samples"] * period_s) for r in cells]
    f_ax.fill_between(x, lo, hi, color="0.85", label="exact family (every cycle)")
    for ax, key, scale in ((f_ax, "frequency_hz", 1.0), (a_ax, "amplitude_rad_s", 1e3)):
        ax.plot(x, [scale * r[f"limit_cycle_{key}"] for r in cells], "o-", label="describing function")
        ax.plot(x, [scale * r[f"sampled_cycle_{key}"] for r in cells], "s--", label="sampled loop, from 0.1 rad")
        measured = [(xi, scale * r[f"measured_cycle_{key}"]) for xi, r in zip(x, cells)
                    if math.isfinite(r.get(f"measured_cycle_{key}", math.nan))]
        if measured:
            ax.plot(*zip(*measured), "k*", ms=10, label="co-simulation")
        ax.set_xlabel("motor time constant tau_m [ms]")
        ax.grid(alpha=0.3, which="both")
    f_ax.set(ylabel="frequency of s_phi [Hz]", yscale="log", title="sign: limit-cycle frequency")
    a_ax.set(ylabel="amplitude of s_phi [mrad/s]", title="sign: limit-cycle amplitude")
    f_ax.legend(fontsize=7)
    return fig


def loops_shown(analysis: Analysis) -> list[AxisLoop]:
    """The roll loops drawn in the Bode and Nyquist diagrams: the system's smooth function at its width for
    every tau_m, and at w = 1e-3 (near the onset) for the largest tau_m when that width was analysed."""
    s = analysis.setting
    name = _smooth_name(analysis)
    loops = [axis_loop("roll", name, s.width, s.period_s, tau, parameters=s.nominal, plant=s.plant,
                       gains=s.gains["roll"], delay_samples=s.delay_samples) for tau in analysis.motor_time_constants]
    narrow = [w for w in analysis.widths if w < s.width]
    if narrow:
        w = min(narrow, key=lambda v: abs(math.log(v / 1e-3)))
        loops.append(axis_loop("roll", name, w, s.period_s, max(analysis.motor_time_constants), parameters=s.nominal,
                               plant=s.plant, gains=s.gains["roll"], delay_samples=s.delay_samples))
    return loops


def analysis_figures(analysis: Analysis, out_dir: Path, injected: Sequence[tuple[AxisLoop, Any]] = ()) -> dict[str, Path]:
    """bode.png (with the `injected` measurements), nyquist.png, margins.png and (with sign) limit_cycle.png in
    out_dir."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    loops = loops_shown(analysis)
    made = {"bode": save(bode_figure(loops, injected=injected), out_dir / "bode.png", tight=False),
            "nyquist": save(nyquist_figure(loops), out_dir / "nyquist.png", tight=False)}
    fig = margins_figure(analysis.rows, _smooth_name(analysis))
    if fig is not None:
        made["margins"] = save(fig, out_dir / "margins.png", tight=False)
    fig = limit_cycle_figure(analysis.rows, analysis.setting.period_s)
    if fig is not None:
        made["limit_cycle"] = save(fig, out_dir / "limit_cycle.png", tight=False)
    return made


# ---- the report --------------------------------------------------------------------------------------------------
def _g(value: float, digits: int = 3) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def margins_findings(rows: Sequence[dict[str, Any]], switching: str, width: float) -> list[str]:
    """One sentence per tau_m on the roll loop of `switching` at `width`: its margins, or that it is unstable, and
    below which width it is unstable."""
    lines = []
    for tau in sorted({r["tau_m"] for r in rows if r["axis"] == "roll" and r["switching"] == switching}):
        row = next((r for r in _roll(rows, switching, tau) if math.isclose(r["width"], width)), None)
        if row is None:
            continue
        head = f"tau_m = {1e3 * tau:g} ms, w = {width:g} rad/s (lambda = {row['lambda_eff']:.4g} 1/s): "
        if row["stable"]:
            text = (f"stable, phase margin {row['phase_margin_deg']:.3g} deg at {row['crossover_rad_s']:.3g} rad/s, "
                    f"delay margin {1e3 * row['delay_margin_s']:.3g} ms, sensitivity peak Ms = "
                    f"{row['sensitivity_peak']:.3g}" + (" (above 2: a poorly damped loop)"
                                                        if row["sensitivity_peak"] > 2 else ""))
        else:
            text = ("unstable inside the layer" + ("; s leaves it and the flight oscillates in a bounded band"
                                                   if row["stable_outside_layer"] else "; the flight diverges"))
        crit = row["critical_width"]
        text += f"; unstable below w = {crit:.3g} rad/s" if math.isfinite(crit) and crit > 0 else ""
        lines.append(head + text + ".")
    return lines


def cycle_findings(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Per tau_m, sign's predicted roll limit cycle next to the measured one (where flown)."""
    lines = []
    for r in sorted((r for r in rows if r["axis"] == "roll" and r["switching"] == "sign"), key=lambda r: r["tau_m"]):
        text = (f"tau_m = {1e3 * r['tau_m']:g} ms: describing function {_g(r['limit_cycle_frequency_hz'])} Hz, "
                f"amplitude {_g(r['limit_cycle_amplitude_rad_s'])} rad/s; the exact periodic solutions have periods "
                f"{_g(r['sampled_cycle_family_min_samples'])}-{_g(r['sampled_cycle_family_max_samples'])} samples")
        f_m, a_m = r.get("measured_cycle_frequency_hz", math.nan), r.get("measured_cycle_amplitude_rad_s", math.nan)
        if math.isfinite(f_m) and math.isfinite(a_m):
            f_p, a_p = r["limit_cycle_frequency_hz"], r["limit_cycle_amplitude_rad_s"]
            text += (f"; measured {_g(f_m)} Hz, {_g(a_m)} rad/s (the describing function is "
                     f"{100 * (f_p / f_m - 1):+.0f} % in frequency, {100 * (a_p / a_m - 1):+.0f} % in amplitude)")
        else:
            text += "; not flown"
        lines.append(text + ".")
    return lines


def check_table(checks: Sequence[tuple[dict[str, Any], Flight]]) -> list[str]:
    """A table of predicted against measured regimes: (margins row, its flight) pairs."""
    lines = ["| tau_m [ms] | function | w [rad/s] | predicted | spectral radius | s_phi ripple / w | measured | agrees |",
             "|---|---|---|---|---|---|---|---|"]
    for row, flight in checks:
        amp = flight.metrics.get("s_phi_ripple_amplitude_rad_s", math.nan)
        ratio = amp / flight.width if flight.width and math.isfinite(amp) else math.nan
        verdict = agrees(bool(row["stable"]), flight.regime)
        lines.append(f"| {1e3 * flight.tau_m:g} | {flight.switching} | "
                     f"{'-' if flight.width is None else f'{flight.width:g}'} | "
                     f"{'stable' if row['stable'] else 'unstable'} | {_g(row['spectral_radius'], 5)} | {_g(ratio)} | "
                     f"{flight.regime} | {'-' if verdict is None else 'yes' if verdict else '**no**'} |")
    return lines


def write_analysis_report(analysis: Analysis, out_dir: Path, figures: dict[str, Path], command: str) -> Path:
    """out_dir/report.md: the loop, the findings per tau_m, the sign limit cycle and the figures."""
    s = analysis.setting
    name = _smooth_name(analysis)
    lines = ["# Linear analysis of the attitude loop (model §18)", "",
             "Written by `quadcosim analyze`; every number comes from `margins.csv` beside this file.", "",
             "```text", command, "```", "",
             f"System `{s.system.name}`: ISMC `{s.attitude}` ({s.switching}, w = {s.width:g} rad/s), Tc = "
             f"{1e3 * s.period_s:g} ms, roll gains k1 = {s.gains['roll'].k1:g}, k2 = {s.gains['roll'].k2:g}, "
             f"lambda1 = {s.gains['roll'].lambda1:g}, lambda2 = {s.gains['roll'].lambda2:g}; "
             + (f"motor block `{s.motors}` (tau_m = {1e3 * s.tau_m:g} ms in the system)" if s.motors else "no motor block")
             + f"; {s.delay_samples} sample{'s' if s.delay_samples != 1 else ''} of delay. Widths "
             f"{', '.join(f'{w:g}' for w in analysis.widths)} rad/s, tau_m "
             f"{', '.join(f'{1e3 * t:g}' for t in analysis.motor_time_constants)} ms. The motor is the continuous lag "
             "behind a hold that our `MotorDynamics` realises (it hands the plant the exact mean thrust over each "
             "period).", ""]
    if s.notes:
        lines += ["Not modelled: " + "; ".join(s.notes) + ".", ""]
    lines += ["## Margins", "", *(f"* {t}" for t in margins_findings(analysis.rows, name, s.width)), ""]
    for key, caption in (("margins", "Phase margin and sensitivity peak against the width"),
                         ("bode", "Bode diagram of the loop broken at the actuator"),
                         ("nyquist", "Nyquist diagram near -1")):
        if key in figures:
            lines += [f"![{caption}]({os.path.relpath(figures[key], out_dir)})", ""]
    if analysis.injections:
        lines += ["## The loop gain measured by injection", "",
                  "A sinusoid added to the roll torque command of the FMI-free loop (the code's ISMC, allocator, "
                  "motor and plant, no linear model), L = -U_c/U_applied from the steady state "
                  "(`injection.csv`; orchestrator/studies/injection.py):", "",
                  *(f"* {t}" for t in injection_findings(analysis.injections)), ""]
    if any(r["switching"] == "sign" for r in analysis.rows):
        lines += ["## The sign limit cycle", "", *(f"* {t}" for t in cycle_findings(analysis.rows)), ""]
        if "limit_cycle" in figures:
            lines += [f"![The sign limit cycle]({os.path.relpath(figures['limit_cycle'], out_dir)})", ""]
    path = Path(out_dir) / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
