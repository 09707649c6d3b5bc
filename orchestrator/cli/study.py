"""`quadcosim study`: the paper's claims examined: every part of the study through the sweep machinery,
the linear analysis, and docs/results/study/report.md with its figures, tables and computed conclusion."""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from .. import api
from .common import add_executor_options, add_isolation_options, isolation_options
from .verbs import help_of

EXAMPLES = """examples:
  quadcosim study --out docs/results/study                      the whole study (about 2700 runs; 2 cores: see the report)
  quadcosim study --quick --out results/study-quick             the same parts, 3 seeds and short flights (CI)
  quadcosim study --out docs/results/study --resume             continue after an interruption (finished cases are kept)
  quadcosim study --out docs/results/study --report-only        rewrite the report from the results already there
  quadcosim study --out docs/results/study --summary            print the summary (the README's block) of that study
  quadcosim study --scheduler tcp://10.0.0.5:8786 --out docs/results/study   on an existing Dask cluster

outputs in --out: report.md (the summary and the conclusion, computed), margins.csv, realistic_summary.csv,
paired.csv (every comparison with its raw and Holm p), the figures (noise_paths.png, pareto_ideal.png,
pareto_ideal_lambda1.png, pareto_realistic.png, realistic.png, lambda1.png, mismatch.png, margins.png, bode.png,
nyquist.png, limit_cycle.png, fronts.png), study.json (times, and the summary's data), and one folder per part with its
sweep.toml and results.csv.
"""


def cmd_study(args: argparse.Namespace) -> int:
    if args.summary:
        print(api.study_summary(Path(args.out)), end="")
        return 0
    words = ["quadcosim", "study"] + [shlex.quote(a) for a in sys.argv[2:]] if len(sys.argv) > 1 and \
        sys.argv[1] == "study" else None
    command = " ".join(words) if words else None
    started = time.perf_counter()

    def part_done(part, result) -> None:
        print(f"[{time.perf_counter() - started:6.0f} s] {part.name}: {result.total} cases ({result.ran} ran, "
              f"{result.skipped} kept, {result.failed} not ok) in {result.wall_seconds:.0f} s", flush=True)

    isolate, step_timeout = isolation_options(args)
    result = api.study(Path(args.out), quick=args.quick, scheduler=args.scheduler, workers=args.workers,
                       executor="serial" if args.serial else None, resume=args.resume, report_only=args.report_only,
                       progress=not args.quiet, command=command, on_part=part_done, isolate=isolate or None,
                       step_timeout=step_timeout)
    run = result.run
    print()
    for category, sentences in result.conclusion.items():
        for sentence in sentences:
            claim = sentence.split("**", 2)[1] if sentence.count("**") >= 2 else sentence[:80]
            print(f"{category:>14}: {claim}")
    print(f"\nwrote {result.report}, {result.margins}, {len(result.figures)} figures and "
          f"{', '.join(p.name for p in result.tables.values())} in {result.report.parent}/ "
          f"({run.wall_s:.0f} s wall, {run.cpu_s:.0f} s CPU of this process and its local workers)")
    return 0


def add_parsers(subparsers) -> None:
    p = subparsers.add_parser(
        "study", help=help_of("study"),
        description="Run the study of the paper's claims (model §18-§20) through the sweep machinery: the comparison "
                    "in the ideal world (paper-literal and default, gain-matched, Pareto fronts), the linear analysis "
                    "against flights with the motor block, and the realistic world (motors, sensor noise and where it "
                    "enters, gusts, one mismatch at a time, a CG offset, lambda1, the control period, large errors, "
                    "the k2 = 0 ablation, STA and matched PID) with 20 seeds per condition, paired across "
                    "controllers; then write report.md with a summary and a conclusion computed from the numbers "
                    "(needs the `analysis` extra; `sweep` for --scheduler).",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="the same parts with 3 seeds, short flights and fewer levels")
    p.add_argument("--out", default="results/study", metavar="DIR", help="the study's folder (default results/study)")
    add_executor_options(p)
    p.add_argument("--resume", action="store_true", help="keep the cases already in each part's results.csv")
    p.add_argument("--report-only", action="store_true", help="write the report from the results in --out; run nothing")
    p.add_argument("--summary", action="store_true",
                   help="print the summary of the study in --out (from its study.json: the README's block); run nothing")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_isolation_options(p)
    p.set_defaults(func=cmd_study)
