"""`quadcosim sweep SPEC.toml`: every case of a parameter sweep on Dask (or serially), a row per case, a report."""

from __future__ import annotations

import argparse
import math
import os
import sys
import textwrap
from pathlib import Path

from .. import api, project
from .verbs import help_of
from ..errors import InputError
from ..ssp.literals import format_literal
from ..studies.cases import cases_of
from ..studies.metrics import metric_names
from ..studies.spec import read_spec
from .common import add_isolation_options, isolation_options

EXAMPLES = """examples:
  quadcosim sweep ssp/sweeps/quick.toml --out results/quick
  quadcosim sweep quick                                                      # the same file, by name
  quadcosim sweep ssp/sweeps/robustness.toml --out results/robustness        # 200 cases, minutes
  quadcosim sweep ssp/sweeps/robustness.toml --out results/robustness --resume   # continue after a crash
  quadcosim sweep my.toml --scheduler tcp://10.0.0.5:8786 --out results/my   # an existing Dask cluster

the sweep file format is described in orchestrator/studies/spec.py and in the README; the metrics are:
  """


def add_parsers(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", help=help_of("sweep"),
        description=textwrap.fill(
            "Run every case of a sweep file (a base .ssd/.ssp, a grid and/or seeded random samples over any "
            "Component.variable, the metrics to collect) on a Dask cluster: by default a local one on this "
            "machine's cores. One row per case is appended to DIR/results.csv as cases finish (a failed case "
            "with its message); then DIR/report.md is written with its figures.", 100),
        epilog=EXAMPLES + textwrap.fill(", ".join(metric_names()), 98, subsequent_indent="  "),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep file, or the name of one in ssp/sweeps/ "
                                                     "(quick, robustness, boundary_layer)")
    p.add_argument("--out", metavar="DIR", help="folder for results.csv, report.md and the figures "
                                                "(default: results/<name of the sweep file>)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run on this existing Dask cluster (its workers need quadcosim installed); "
                        "default: a local cluster on this machine's cores")
    p.add_argument("--workers", type=int, metavar="N",
                   help=f"worker processes of the local cluster (default: the number of cores, {os.cpu_count()})")
    p.add_argument("--serial", action="store_true", help="run the cases one by one in this process (no Dask)")
    p.add_argument("--resume", action="store_true", help="keep the cases already in DIR/results.csv and run the rest")
    p.add_argument("--retry-failed", action="store_true", help="with --resume: run the failed cases again too")
    p.add_argument("--stop-time", type=float, metavar="S", help="simulated time of every case (default: the sweep file's)")
    p.add_argument("--step", type=float, metavar="S", help="communication step (default: the sweep file's)")
    p.add_argument("--list", action="store_true", help="print the cases and their ids, run nothing")
    p.add_argument("--no-report", action="store_true", help="skip report.md and the figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_isolation_options(p)  # a case whose FMU crashes or hangs is then recorded as crashed or timed out
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    spec_path = project.sweep_path(args.spec)
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1 (got {args.workers})")
    if args.workers is not None and (args.scheduler or args.serial):
        raise InputError("--workers sizes the local cluster: it does not go with --scheduler or --serial")
    if args.scheduler and args.serial:
        raise InputError("--scheduler and --serial exclude each other")
    if args.retry_failed and not args.resume:
        raise InputError("--retry-failed goes with --resume")
    for name in ("stop_time", "step"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise InputError(f"--{name.replace('_', '-')} must be a positive number of seconds (got {value!r})")
    if args.list:
        spec = read_spec(spec_path)
        if args.stop_time is not None:
            spec.stop_time = args.stop_time
        if args.step is not None:
            spec.step = args.step
        cases = cases_of(spec)
        for case in cases:
            labels = ", ".join(f"{k} = {format_literal(v)}" for k, v in case["labels"].items())
            print(f"{case['index']:4d}  {case['id']}  {labels}")
        print(f"{len(cases)} cases")
        return 0
    out = Path(args.out) if args.out else Path("results") / spec_path.stem
    isolate, step_timeout = isolation_options(args)
    command = " ".join(["quadcosim sweep", str(spec_path), "--out", str(out)]
                       + ([f"--scheduler {args.scheduler}"] if args.scheduler else [])
                       + ([f"--workers {args.workers}"] if args.workers else [])
                       + (["--serial"] if args.serial else [])
                       + ([f"--stop-time {args.stop_time:g}"] if args.stop_time else [])
                       + ([f"--step {args.step:g}"] if args.step else [])
                       + (["--isolate"] if isolate is True else [f"--isolate {name}" for name in isolate or ()])
                       + ([f"--step-timeout {step_timeout:g}"] if step_timeout is not None else []))

    executor = "serial" if args.serial else "dask"
    try:
        outcome = api.run_sweep(spec_path, out, executor=executor, scheduler=args.scheduler, workers=args.workers,
                                resume=args.resume, retry_failed=args.retry_failed, stop_time=args.stop_time,
                                step=args.step, report=not args.no_report, progress=not args.quiet,
                                command=command, isolate=isolate or None, step_timeout=step_timeout)
    except KeyboardInterrupt:
        table = out / "results.csv"
        rows = max(0, sum(1 for _ in open(table)) - 1) if table.exists() else 0
        print(f"quadcosim: interrupted; {rows} cases are in {table}: add --resume to continue", file=sys.stderr)
        return 130
    ok = outcome.ok
    failed = len(outcome.text_rows) - ok
    print(f"{spec_path}: {outcome.total} cases, {outcome.ran} run now ({outcome.skipped} already done) in "
          f"{outcome.wall_seconds:.1f} s; {ok} ok, {failed} failed")
    print(f"wrote {outcome.table}" + (f" and {outcome.report}" if outcome.report else ""))
    if failed and ok == 0:
        return 1
    return 0

