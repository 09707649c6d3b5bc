"""`quadcosim evaluate`: score anyone's attitude-controller FMU through the study's scenarios, beside the ISMC,
the STA, the matched PID, the LQG and INDI, and write scorecard.md, scorecard.csv and its figures."""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from .. import api
from ..errors import InputError
from .common import add_executor_options
from .verbs import help_of

EXAMPLES = """examples:
  quadcosim evaluate --print-map-template MyController.fmu > my.toml    a map of its names, pre-filled where they are ours
  quadcosim evaluate MyController.fmu --map my.toml --out results/mine   the full scorecard (10 seeds, 10 s flights)
  quadcosim evaluate MyController.fmu --map my.toml --quick --out q      fewer scenarios, 2 seeds, 2 s flights
  quadcosim evaluate MyController.fmu --map my.toml --out results/mine --resume   continue after an interruption
  quadcosim evaluate MyController.fmu --scheduler tcp://10.0.0.5:8786 --out results/mine   on a Dask cluster
  quadcosim evaluate lqg --baselines results/builtin --out results/lqg     a built-in controller against the other four
  quadcosim evaluate Other.fmu --baselines results/builtin --out results/other   reuses the built-in runs there
built-in controllers (as CONTROLLER): ismc-sat, sta, pid-matched, lqg, indi

outputs in --out: scorecard.md, scorecard.csv, scorecard_rmse_position_m.png,
scorecard_rotor_ripple_amplitude_rad_s.png, system/Candidate.ssd (the loop it flew in), and one folder per
controller with its sweep.toml and results.csv (`quadcosim sweep` repeats one alone).
"""


def cmd_evaluate(args: argparse.Namespace) -> int:
    if args.print_map_template:
        print(api.evaluate_map_template(Path(args.print_map_template)), end="")
        return 0
    if args.controller is None:
        raise InputError("evaluate: give the controller's FMU or a built-in controller's name "
                         "(or --print-map-template FMU)")
    if args.out is None:
        raise InputError("evaluate: give --out DIR, the folder of the scorecard")
    words = ["quadcosim", "evaluate"] + [shlex.quote(a) for a in sys.argv[2:]] if len(sys.argv) > 1 and \
        sys.argv[1] == "evaluate" else None
    started = time.perf_counter()

    def part_done(label, result) -> None:
        print(f"[{time.perf_counter() - started:6.0f} s] {label}: {result.total} runs ({result.ran} ran, "
              f"{result.skipped} kept, {result.failed} did not finish)", flush=True)

    isolate = True if args.isolate_all else (False if args.no_isolate else None)
    result = api.evaluate(Path(args.controller), map=args.map, seeds=args.seeds, quick=args.quick,
                          scheduler=args.scheduler, workers=args.workers, out=Path(args.out),
                          executor="serial" if args.serial else None, resume=args.resume, isolate=isolate,
                          progress=not args.quiet, command=" ".join(words) if words else None,
                          baselines=args.baselines, on_part=part_done)
    run = result.run
    better = [c for c in result.comparisons if c.decision == "a better"]
    worse = [c for c in result.comparisons if c.decision == "b better"]
    print(f"\n{run.candidate}: better in {len(better)}, worse in {len(worse)} of {len(result.comparisons)} paired "
          f"comparisons; {len(result.failures)} runs did not finish")
    margins = run.margins.get(run.candidate)
    if margins is not None:
        print(f"roll loop through the co-simulation: {margins}" if isinstance(margins, str) else
              f"roll loop through the co-simulation: phase margin {margins.phase_margin_deg:.2f} deg at "
              f"{margins.crossover_rad_s:.4g} rad/s, gain margin {margins.gain_margin_db:.2f} dB at "
              f"{margins.phase_crossover_rad_s:.4g} rad/s")
    for f in result.failures[:10]:
        at = "" if f.time_s is None else f" at t = {f.time_s:g} s"
        print(f"  {f.controller}, {f.scenario}, seed {f.seed}: {f.status}{at}")
    print(f"wrote {result.scorecard}, {result.table.name} and {len(result.figures)} figures in "
          f"{result.scorecard.parent}/ ({run.wall_s:.0f} s)")
    return 0


def add_parsers(subparsers) -> None:
    p = subparsers.add_parser(
        "evaluate", help=help_of("evaluate"),
        description="Put an attitude-controller FMU (FMI 2.0 or 3.0, from any tool) in the AttitudeController's "
                    "place in the realistic loop and fly the scenario suite (nominal, sensor noise, torque gusts, a "
                    "CG offset, mass and inertia mismatch one at a time, a large initial roll, a climb that "
                    "saturates the allocator, sample periods of 1, 2, 5 and 10 ms) with paired seeds through the "
                    "sweep machinery, beside the ISMC (sat), the STA, the matched PID, the LQG and INDI; then write "
                    "the scorecard with 95 % CIs on the paired differences and the study's decision rule. A map "
                    "file names its inputs, outputs and sample-period parameter where they differ from ours.",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("controller", nargs="?", metavar="CONTROLLER",
                   help="the candidate's .fmu, or a built-in controller (ismc-sat, sta, pid-matched, lqg, indi)")
    p.add_argument("--map", metavar="MAP.toml", help="its names where they differ from ours (see --print-map-template)")
    p.add_argument("--print-map-template", metavar="CONTROLLER",
                   help="print a map file for this FMU, pre-filled where its names are ours; run nothing")
    p.add_argument("--seeds", type=int, default=10, metavar="N", help="paired seeds per scenario (default 10)")
    p.add_argument("--quick", action="store_true", help="fewer scenarios, 2 seeds and 2 s flights (CI)")
    p.add_argument("--out", metavar="DIR", help="the scorecard's folder")
    add_executor_options(p)
    p.add_argument("--baselines", metavar="DIR",
                   help="keep the built-in controllers' sweeps in DIR (not in --out) and reuse their finished runs")
    p.add_argument("--resume", action="store_true", help="keep the cases already in each controller's results.csv")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--isolate-all", action="store_true",
                       help="every FMU in a process of its own (default: only those quadcosim did not build)")
    group.add_argument("--no-isolate", action="store_true",
                       help="no FMU in a process of its own, the candidate's neither (faster; a crash ends quadcosim)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_evaluate)
