"""`quadcosim analyze`: model §18's linear analysis of a system's attitude loop (margins, limit cycles)."""

from __future__ import annotations

import argparse
import math
import shlex
import sys
from pathlib import Path

from .. import api
from ..studies.compare import FUNCTIONS, _numbers
from .verbs import help_of
from .common import parse_parameters


def _fmt(value: float, digits: int = 3) -> str:
    return "-" if not isinstance(value, float) or not math.isfinite(value) else f"{value:.{digits}g}"


def cmd_analyze(args: argparse.Namespace) -> int:
    widths = _numbers(args.widths, "--widths") if args.widths else None
    taus = _numbers(args.motor_time_constants, "--motor-time-constants") if args.motor_time_constants else None
    command = "quadcosim analyze " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if len(sys.argv) > 1 and \
        sys.argv[1] == "analyze" else None

    def flown(flight) -> None:
        m = flight.metrics
        print(f"  flew sign at tau_m = {1e3 * flight.tau_m:g} ms: {m.get('status')}, s_phi cycle "
              f"{_fmt(m.get('s_phi_ripple_frequency_hz', math.nan))} Hz, "
              f"{_fmt(m.get('s_phi_ripple_amplitude_rad_s', math.nan))} rad/s", flush=True)

    result = api.analyze(args.path, parameters=parse_parameters(args.set), widths=widths, motor_time_constants=taus,
                         functions=args.functions, out=Path(args.out), flights=not args.no_flights,
                         plots=not args.no_plots, stop_time=args.stop_time, workers=args.workers, on_flight=flown,
                         command=command, inject=args.inject)
    a = result.analysis
    s = a.setting
    print(f"\n{s.system.name}: roll loop, Tc = {1e3 * s.period_s:g} ms, {s.delay_samples} sample(s) of delay "
          f"(every axis and function in margins.csv)")
    print(f"{'function':>8} {'w':>8} {'tau_m':>7} {'PM [deg]':>9} {'wc [rad/s]':>10} {'GM [dB]':>8} {'Ms':>7} "
          f"{'stable':>7} {'w_crit':>9}")
    shown = s.switching if s.switching != "sign" else "sat"
    for r in a.rows:
        if r["axis"] != "roll" or r["switching"] != shown:
            continue
        print(f"{r['switching']:>8} {r['width']:>8g} {1e3 * r['tau_m']:>5g}ms {_fmt(r['phase_margin_deg']):>9} "
              f"{_fmt(r['crossover_rad_s']):>10} {_fmt(r['gain_margin_db']):>8} {_fmt(r['sensitivity_peak']):>7} "
              f"{str(r['stable']):>7} {_fmt(r['critical_width']):>9}")
    signs = [r for r in a.rows if r["axis"] == "roll" and r["switching"] == "sign"]
    if signs:
        print("\nsign, roll: describing function | exact periodic solutions | measured")
        for r in signs:
            print(f"  tau_m = {1e3 * r['tau_m']:g} ms: {_fmt(r['limit_cycle_frequency_hz'])} Hz, "
                  f"{_fmt(r['limit_cycle_amplitude_rad_s'])} rad/s | periods "
                  f"{_fmt(r['sampled_cycle_family_min_samples'])}-{_fmt(r['sampled_cycle_family_max_samples'])} "
                  f"samples | {_fmt(r['measured_cycle_frequency_hz'])} Hz, "
                  f"{_fmt(r['measured_cycle_amplitude_rad_s'])} rad/s")
    if a.injections:
        print(f"\nmeasured by injection (roll, {a.injections[0]['switching']}): crossover [rad/s] and phase margin "
              "[deg], measured (predicted)")
        for r in a.injections:
            print(f"  w = {r['width']:g}, tau_m = {1e3 * r['tau_m']:g} ms: {r['measured_crossover_rad_s']:.4g} "
                  f"({r['crossover_rad_s']:.4g}), {r['measured_phase_margin_deg']:.2f} ({r['phase_margin_deg']:.2f})"
                  + ("" if r["inside_layer"] else "  |s| left the layer"))
        print(f"wrote {result.injection} ({len(a.injections)} rows)")
    n = len(result.figures)
    print(f"\nwrote {result.margins} ({len(a.rows)} rows), {result.report} and {n} figure{'s' if n != 1 else ''}")
    return 0


EXAMPLES = """examples:
  quadcosim analyze                                       the default system (Fig. 3: no motor block)
  quadcosim analyze RealisticMotors --out results/analyze  the motor block: the sign cycle flown at every tau_m
  quadcosim analyze RealisticMotors --widths 5e-4 1e-3 1e-2 --motor-time-constants 0 0.02 0.05
  quadcosim analyze --set AttitudeController.lambda1_phi=4 --no-flights
  quadcosim analyze RealisticMotors --functions sat --widths 0.01 --inject   the loop gain measured by injection

outputs in --out (default results/analyze):
  margins.csv    per axis, function, width and tau_m: gain, phase and delay margins, crossover, sensitivity
                 peak, poles, critical width, the matched-disturbance and reaching-time bounds, and for sign
                 the describing-function, exact and measured limit cycles
  report.md      the findings per tau_m, with bode.png, nyquist.png, margins.png, limit_cycle.png
  injection.csv  with --inject: per width and tau_m the roll crossover and phase margin measured by injecting a
                 sinusoid at the actuator of the FMI-free loop, and |L|, arg L measured at the predicted crossover
"""


def add_parsers(subparsers) -> None:
    p = subparsers.add_parser(
        "analyze", help=help_of("analyze"),
        description="The ISMC attitude loop of a system, linearised inside the boundary layer and broken at the "
                    "actuator: per axis, switching function, width and motor time constant the gain, phase and delay "
                    "margins, crossover, sensitivity peak, closed-loop poles and critical width; the matched-"
                    "disturbance bound I lambda1 and the reaching-time bound; for sign the describing-function limit "
                    "cycle next to the exact periodic solutions of the sampled loop and the one measured by flying "
                    "the system (needs the `analysis` extra: python-control and scipy).",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("path", nargs="?", help="an .ssd file or .ssp archive, or a shipped system's name (default "
                                           "ssp/SystemStructure.ssd; RealisticMotors has the motor block)")
    p.add_argument("--set", action="append", metavar="COMPONENT.VAR=VALUE",
                   help="a parameter of the loop and of the flights, e.g. --set AttitudeController.lambda1_phi=2")
    p.add_argument("--widths", nargs="+", metavar="W",
                   help="boundary-layer widths [rad/s] (default 3e-4 5e-4 1e-3 2e-3 5e-3 1e-2 3e-2 0.1 1 and the system's)")
    p.add_argument("--motor-time-constants", nargs="+", metavar="T",
                   help="motor time constants tau_m [s] (default 0 0.01 0.02 0.05 and the system's)")
    p.add_argument("--functions", nargs="+", default=list(FUNCTIONS), metavar="NAME",
                   help="switching functions (default: all five)")
    p.add_argument("--no-flights", action="store_true", help="do not fly sign to measure its limit cycle")
    p.add_argument("--stop-time", type=float, default=4.0, metavar="S",
                   help="simulated time of each flight [s]; its last quarter is measured (default 4)")
    p.add_argument("--workers", type=int, metavar="N", help="parallel worker processes for the flights (default 1)")
    p.add_argument("--out", default="results/analyze", metavar="DIR",
                   help="folder for margins.csv, report.md and the figures (default results/analyze)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--inject", action="store_true",
                   help="measure the roll loop gain at crossover by injecting a sinusoid at the actuator of the "
                        "FMI-free loop, per width and tau_m of the system's smooth function (sat for sign), into "
                        "injection.csv (about a second each)")
    p.set_defaults(func=cmd_analyze)
