"""`quadcosim compare`: the ISMC's switching functions side by side (the study of the paper's Sect. 6)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import api
from ..outputs.compare_report import comparison_table, conclusion, grid_findings
from ..studies.compare import DEFAULT_WIDTH, FUNCTIONS, PRESETS, Outcome, Plan
from .verbs import help_of
from .common import parse_limits, parse_parameters


def cmd_compare(args: argparse.Namespace) -> int:
    out = Path(args.out)

    def started(plan: Plan, workers: int) -> None:
        runs = len(plan.cases)
        print(f"compare: {runs} run{'s' if runs > 1 else ''} of {plan.stop_time:g} s on {workers} worker"
              f"{'s' if workers > 1 else ''} ({', '.join(plan.functions)}"
              f"{f'; grid {len(plan.grid_widths)} widths x {len(plan.grid_periods)} periods' if plan.grid else ''})",
              flush=True)

    def finished(outcome: Outcome, done: int, total: int) -> None:
        print(f"[{done:{len(str(total))}d}/{total}] {outcome.case.label()}: {outcome.describe()} "
              f"({outcome.wall_s:.1f} s)", flush=True)

    try:
        result = api.compare(args.path, out=out, report_dir=args.report_dir, plots=not args.no_plots,
                             workers=args.workers, on_start=started, on_outcome=finished, preset=args.preset,
                             match_gain=args.match_gain,
                             functions=args.functions, width=args.width, stop_time=args.stop_time, step=args.step,
                             widths=args.widths or (), steps=args.steps or (), parameters=parse_parameters(args.set),
                             record=args.record or None, limits=parse_limits(args.limit or (), args.no_limits))
    except KeyboardInterrupt:
        print(f"quadcosim: interrupted; the finished runs' results are in {out}/", file=sys.stderr)
        return 130
    plan, outcomes = result.plan, result.outcomes
    print()
    print("\n".join(comparison_table(plan, outcomes)))
    print()
    print("\n".join(conclusion(plan, outcomes)))
    if plan.grid:
        print()
        print("\n".join(grid_findings(plan, outcomes)))
    n = len(result.figures)
    assert result.report is not None  # compare always writes it
    print(f"\nwrote {result.report}, {result.summary} and {n} figure{'s' if n != 1 else ''} in "
          f"{result.report.parent}/; each run's results.csv is in {out}/")
    return 0


EXAMPLES = """examples:
  quadcosim compare                                    the five functions, 30 s each, w = 0.01, Tc = 1 ms
  quadcosim compare --stop-time 5 --out results/compare-short
  quadcosim compare --preset paper-literal --out results/compare-paper
  quadcosim compare --preset paper-literal --match-gain --out results/compare-paper-matched
  quadcosim compare --functions sign sat tanh --widths 1e-4 3e-4 1e-3 1e-2 0.1 --steps 1e-3 1e-2

outputs in --out (default results/compare):
  <function>/results.csv, <function>/metrics.json   every run's recorded outputs and metrics
  grid/<function>_w<W>_Tc<S>/...                    the same for each point of the grid
outputs in --report-dir (default: --out):
  report.md      the table, the figures and a conclusion computed from the numbers
  summary.csv    every run's case, status and metrics
  tracking.png, controls.png, summary.png; sensitivity.png and pareto.png with a grid
"""


def add_parsers(subparsers) -> None:
    p = subparsers.add_parser(
        "compare", help=help_of("compare"),
        description="Fly the helix once per switching function of the ISMC, in parallel, and compare tracking "
                    "(position and attitude RMSE) and chattering of the torques (model §12). The conclusion "
                    "checks the claims of the paper's Sect. 6 against the numbers. With --widths/--steps it also "
                    "runs a sensitivity grid: every smooth function at each width and control period.",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("path", nargs="?", help="an .ssd file or .ssp archive, or a shipped system's name "
                                           "(default ssp/SystemStructure.ssd)")
    p.add_argument("--functions", nargs="+", default=list(FUNCTIONS), metavar="NAME",
                   help="switching functions to compare (default: all five, sign sat quasi tanh erf)")
    p.add_argument("--width", type=float, default=DEFAULT_WIDTH, metavar="W",
                   help="boundary-layer width of sat, quasi, tanh and erf [rad/s] (default 0.01, model §13)")
    p.add_argument("--stop-time", type=float, metavar="S", help="simulated time of each run [s] (default: the file's, 30 s)")
    p.add_argument("--step", type=float, metavar="S",
                   help="control period [s]: both controllers' Tc and the communication step (default: the file's, 1 ms)")
    p.add_argument("--preset", default="default", choices=tuple(PRESETS),
                   help="default: the corrected loop; paper-literal: model §13's reproduction setting (zero desired-"
                        "angle derivatives, no yaw and acceleration feed-forward, tanh and erf with w = 1)")
    p.add_argument("--match-gain", action="store_true",
                   help="run every smooth function at the width that gives it sat's effective gain at --width "
                        "(lambda = lambda2 + lambda1 c/w: erf at 1.128 w), the preset's widths included: the shapes "
                        "compared at one linear gain, and the same for the grid")
    p.add_argument("--widths", nargs="+", metavar="W",
                   help="sensitivity grid: run every smooth function of --functions at each of these widths [rad/s] "
                        "(space- or comma-separated: --widths 1e-4,1e-3,1e-2,1e-1)")
    p.add_argument("--steps", nargs="+", metavar="S",
                   help="sensitivity grid: the control periods [s] (default: --step; e.g. --steps 1e-4,1e-3,1e-2); "
                        "sign runs once per period")
    p.add_argument("--set", action="append", metavar="COMPONENT.VAR=VALUE",
                   help="a parameter or start value for every run, e.g. --set Plant.m=0.78 (repeatable)")
    p.add_argument("--record", action="append", metavar="PATTERN",
                   help="outputs to record in each results.csv (default: every output; the metrics need the plant's, "
                        "the reference's and the controllers' outputs)")
    p.add_argument("--limit", action="append", metavar="PATTERN=MIN:MAX",
                   help="flight limits that end a diverging run, which the table then lists as diverged "
                        "(default: |phi|, |theta| < 90 deg, |x|,|y|,|z| < 1 km)")
    p.add_argument("--no-limits", action="store_true", help="do not check flight limits")
    p.add_argument("--workers", type=int, metavar="N", help="parallel worker processes (default: min(cores, runs))")
    p.add_argument("--out", default="results/compare", metavar="DIR",
                   help="folder for each run's results (DIR/<case>/results.csv) and the report (default: results/compare)")
    p.add_argument("--report-dir", metavar="DIR", help="folder for report.md, summary.csv and the figures (default: --out)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.set_defaults(func=cmd_compare)

