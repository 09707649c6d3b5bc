"""The `quadcosim` command: build | run | validate | pack | diagram (and the study verbs).

Every verb reports bad input as one message naming the file, element and time, with exit code 2
(1 for a run that fails, 130 when interrupted), never with a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import sys
from pathlib import Path
from typing import Sequence

from .errors import InputError, QuadcosimError, SimulationError, did_you_mean

EPILOG = """examples:
  quadcosim build                      build the FMUs and build/quadrotor.ssp
  quadcosim run                        the default closed loop (ISMC with sat, 30 s helix)
  quadcosim run --switching sign --stop-time 5 --out results/sign
  quadcosim run ssp/PidAttitude.ssd    the same loop with another attitude controller
  quadcosim validate build/quadrotor.ssp
  quadcosim run build/quadrotor.ssp --engine libcosim --stop-time 5 --out results/libcosim
  quadcosim build --container          also the whole loop as one FMU: build/QuadrotorClosedLoop.fmu
  quadcosim sweep ssp/sweeps/quick.toml   a parameter sweep on a local Dask cluster, with a report
  quadcosim compare                    the five switching functions side by side: table, figures, conclusion
"""


#: modules that add verbs to the command line (`add_parser(subparsers)` in each)
VERB_MODULES: tuple[str, ...] = ("orchestrator.compare", "orchestrator.sweep")


def project_root() -> Path:
    """The folder holding ssp/: the current folder when it has one, else the source checkout."""
    cwd = Path.cwd()
    if (cwd / "ssp" / "SystemStructure.ssd").exists():
        return cwd
    here = Path(__file__).resolve().parents[1]
    if (here / "ssp" / "SystemStructure.ssd").exists():
        return here
    return cwd


def default_system() -> Path:
    return project_root() / "ssp" / "SystemStructure.ssd"


def _key_value(text: str, option: str) -> tuple[str, str]:
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise InputError(f"{option} {text!r}: expected NAME=VALUE")
    return name.strip(), value.strip()


def _limits(items: Sequence[str], disabled: bool, outputs: Sequence[str] = ()) -> dict[str, tuple[float, float]] | None:
    """The flight limits of --limit (on top of the defaults) or none with --no-limits."""
    from fnmatch import fnmatchcase

    from .master import DEFAULT_LIMITS

    if disabled:
        return {}
    if not items:
        return None
    limits = dict(DEFAULT_LIMITS)
    for item in items:
        name, value = _key_value(item, "--limit")
        lo, sep, hi = value.partition(":")
        if not sep:
            raise InputError(f"--limit {item!r}: expected NAME=MIN:MAX")
        try:
            bounds = (float(lo) if lo else -math.inf, float(hi) if hi else math.inf)
        except ValueError:
            raise InputError(f"--limit {item!r}: expected NAME=MIN:MAX with numbers") from None
        if math.isnan(bounds[0]) or math.isnan(bounds[1]) or bounds[0] > bounds[1]:
            raise InputError(f"--limit {item!r}: MIN must not be above MAX")
        if outputs and not any(fnmatchcase(o, name) for o in outputs):
            raise InputError(f"--limit: no output matches {name!r}{did_you_mean(name, outputs)}")
        limits[name] = bounds
    return limits


# ---- verbs -----------------------------------------------------------------------------------------
def cmd_build(args: argparse.Namespace) -> int:
    from fmus.fmi.build import build_all

    from .sspwrite import pack

    out_dir = Path(args.out_dir)
    fmu_dir = out_dir / "fmus"
    for path in build_all(fmu_dir):
        print(f"built {path}")
    ssd = default_system()
    if ssd.exists():
        ssp = pack(ssd, out_dir / "quadrotor.ssp", fmu_dir=fmu_dir)
        print(f"packed {ssp} (from {ssd})")
    if getattr(args, "container", False):
        from .interop import build_container

        print(f"built {build_container(out_dir / 'quadrotor.ssp', out_dir / 'QuadrotorClosedLoop.fmu')} "
              "(the whole loop as one FMU; its inner FMUs need Python in the host process)")
    return 0


def _settings_from(args: argparse.Namespace, bound) -> "RunSettings":  # noqa: F821
    from fmus.core.switching import CODES, code_of

    from .master import RunSettings, expand_shortcuts

    overrides: dict[str, object] = {}
    shortcuts: dict[str, object] = {}
    if args.switching is not None:
        try:
            shortcuts["switching"] = code_of(args.switching)
        except ValueError as error:
            raise InputError(f"--switching: {error}{did_you_mean(args.switching, CODES)}") from None
    if args.width is not None:
        shortcuts["width"] = args.width
    overrides.update(expand_shortcuts(bound, shortcuts))
    for item in args.set or ():
        name, value = _key_value(item, "--set")
        overrides[name] = value
    return RunSettings(stop_time=args.stop_time, step=args.step, start_time=None, algorithm=args.algorithm,
                       overrides=overrides, record=args.record or None,
                       limits=_limits(args.limit or (), args.no_limits,
                                      [f"{c}.{v}" for c in bound.components for v in bound.outputs(c)]),
                       progress=not args.quiet)


def _make_out_dir(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(f"--out {out}: cannot create the folder ({error.strerror or error})") from None


def _rows_so_far(csv: Path) -> tuple[int, float | None]:
    """The number of rows in results.csv and the time of the last one."""
    rows, last = 0, None
    if csv.exists():
        with open(csv, encoding="ascii") as f:
            next(f, None)  # the header
            for line in f:
                rows += 1
                last = line
    return rows, (float(last.split(",", 1)[0]) if last else None)


def _stopped_run(error: BaseException, csv: Path, prefix: str = "") -> int:
    """A run that failed or was interrupted: say where its rows are; 130 for Ctrl-C, else raise."""
    rows, last = _rows_so_far(csv)
    where = f"; the {rows} rows computed so far are in {csv}"
    if isinstance(error, KeyboardInterrupt):
        at = f" at t = {last:g} s" if last is not None else ""
        print(f"quadcosim: interrupted{at}{where}", file=sys.stderr)
        return 130
    raise SimulationError(f"{prefix}{error.message}{where}") from None


def cmd_run(args: argparse.Namespace) -> int:
    from .interrupt import DeferredInterrupt
    from .master import CoSimulation, Progress
    from .metrics import loop_metrics, summary_text
    from .recorder import read_results
    from .system import load

    path = Path(args.path) if args.path else default_system()
    out = Path(args.out)
    csv = out / "results.csv"
    engine = getattr(args, "engine", "quadcosim")
    if engine != "quadcosim":
        from .interop import run_engine

        with load(path) as bound:  # the same options, checked by name and type against the FMUs
            settings = _settings_from(args, bound)
        _make_out_dir(out)
        try:
            result = run_engine(engine, path, csv, stop_time=settings.stop_time, step=settings.step,
                                overrides=settings.overrides, record=settings.record, limits=settings.limits,
                                progress_label=None if args.quiet else f"{engine} {path.name}")
        except (SimulationError, KeyboardInterrupt) as error:
            return _stopped_run(error, csv, f"{engine}: ")
        print(f"{path}: {result.rows} rows, t = {result.final_time:g} s, engine {engine}, "
              f"step {result.step:g} s, {result.wall_seconds:.2f} s wall")
        for note in result.notes:
            print(f"  note: {note}")
    else:
        with load(path) as bound:
            sim = CoSimulation(bound, _settings_from(args, bound))  # every input checked before anything is written
            _make_out_dir(out)
            meter = None if args.quiet else Progress(sim.start_time, sim.stop_time, f"run {path.name}")
            interrupt = DeferredInterrupt()

            def progress(t: float) -> None:  # called every few hundred steps, between steps
                interrupt.check(t)
                if meter:
                    meter(t)

            try:
                with interrupt:
                    sim.instantiate()
                    result = sim.run(csv, progress=progress)
            except (SimulationError, KeyboardInterrupt) as error:
                if meter:
                    meter.done()
                return _stopped_run(error, csv)
            finally:
                sim.close()
            if meter:
                meter.done()
        print(f"{path}: {result.rows} rows, t = {result.final_time:g} s, algorithm {result.algorithm}, "
              f"step {result.step:g} s, {result.wall_seconds:.2f} s wall")
    results = read_results(csv)
    metrics = loop_metrics(results)
    print(summary_text(metrics))
    (out / "metrics.json").write_text(json.dumps(metrics.as_row(), indent=2) + "\n")
    if not args.no_plots:
        from .plots import run_figures

        figures = run_figures(results, out)
        print(f"wrote {csv}, {out / 'metrics.json'} and {len(figures)} figures in {out}/")
    else:
        print(f"wrote {csv} and {out / 'metrics.json'}")
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from .validate import problems_of

    failed = 0
    for path in args.paths:
        problems = problems_of(Path(path))
        if problems:
            failed += 1
            print(f"{path}: {len(problems)} problem{'s' if len(problems) > 1 else ''}")
            for p in problems:
                print(f"  - {p}")
        else:
            print(f"{path}: no problems found")
    return 2 if failed else 0


def cmd_pack(args: argparse.Namespace) -> int:
    from .sspwrite import pack

    print(f"packed {pack(Path(args.path), Path(args.out))}")
    return 0


def cmd_diagram(args: argparse.Namespace) -> int:
    from .diagram import draw

    path = Path(args.path) if args.path else default_system()
    out = Path(args.out) if args.out else Path(path.stem + ".svg")
    print(f"wrote {draw(path, out)}")
    return 0


# ---- parser ----------------------------------------------------------------------------------------
def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--stop-time", type=float, metavar="S", help="simulated time to stop at [s] (default: the file's)")
    p.add_argument("--step", type=float, metavar="S",
                   help="communication step [s] (default: the file's, 1e-3); it must divide the controllers' Tc")
    p.add_argument("--set", action="append", metavar="COMPONENT.VAR=VALUE",
                   help="start value or parameter of a component, e.g. --set Plant.m=0.78 (repeatable)")
    p.add_argument("--switching", metavar="NAME", help="ISMC switching function: sign, sat, quasi, tanh or erf")
    p.add_argument("--width", type=float, metavar="W", help="ISMC boundary-layer width [rad/s] (default 0.01)")
    p.add_argument("--algorithm", default="ordered", choices=("ordered", "jacobi"),
                   help="ordered: propagate outputs in feedthrough order, then step (default, no added delay); "
                        "jacobi: every FMU steps on the previous point's values (like libcosim)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="quadcosim", description="Quadrotor ISMC/PD flight control as FMI 2.0 co-simulation (FMUs + SSP).",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    sub.required = True

    p = sub.add_parser("build", help="build the FMUs into build/fmus/ and pack build/quadrotor.ssp")
    p.add_argument("--out-dir", default="build", metavar="DIR", help="output folder (default: build)")
    p.add_argument("--container", action="store_true",
                   help="also build build/QuadrotorClosedLoop.fmu, the whole loop as one FMU for single-FMU "
                        "importers (fmu-manipulation-toolbox container; see docs/interop.md)")
    p.set_defaults(func=cmd_build)

    p = sub.add_parser("run", help="co-simulate an .ssd/.ssp (default: ssp/SystemStructure.ssd)",
                       description="Co-simulate a system: the default closed loop of Fig. 3, or any .ssd/.ssp. "
                                   "Writes results.csv (as the run goes), metrics.json and figures to --out.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("path", nargs="?", help="an .ssd file or .ssp archive (default: ssp/SystemStructure.ssd)")
    _add_run_options(p)
    p.add_argument("--out", default="results", metavar="DIR",
                   help="folder for results.csv, metrics and figures (default: results)")
    p.add_argument("--record", action="append", metavar="PATTERN",
                   help="outputs to record, e.g. 'Plant.*' (repeatable; default: every output)")
    p.add_argument("--limit", action="append", metavar="PATTERN=MIN:MAX",
                   help="stop when an output leaves [MIN, MAX] (default: |phi|, |theta| < 90 deg, |x|,|y|,|z| < 1 km)")
    p.add_argument("--no-limits", action="store_true", help="do not check flight limits")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="no progress report")
    p.add_argument("--engine", default="quadcosim", choices=("quadcosim", "libcosim", "fmpy-ssp"),
                   help="master that runs the file, with the same results.csv layout: quadcosim (ours), libcosim "
                        "(Open Simulation Platform) or fmpy-ssp (fmpy's SSP runner); the other two always step "
                        "Jacobi-type, so compare them with --algorithm jacobi (see docs/interop.md)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("validate", help="list every problem of .ssd/.ssp files (exit 0 only if there are none)")
    p.add_argument("paths", nargs="+", metavar="PATH")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("pack", help="pack an .ssd and everything it references into a self-contained .ssp")
    p.add_argument("path", metavar="SSD")
    p.add_argument("--out", required=True, metavar="FILE.ssp")
    p.set_defaults(func=cmd_pack)

    p = sub.add_parser("diagram", help="draw the wiring of an .ssd/.ssp as a block diagram (SVG or PNG)")
    p.add_argument("path", nargs="?", metavar="PATH")
    p.add_argument("--out", metavar="FILE", help="output file, .svg or .png (default: <name>.svg)")
    p.set_defaults(func=cmd_diagram)

    for module in VERB_MODULES:  # study verbs live in their own modules: each has add_parser(subparsers)
        importlib.import_module(module).add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except QuadcosimError as error:
        print(f"quadcosim: error: {error.describe()}", file=sys.stderr)
        return error.exit_code
    except KeyboardInterrupt:
        print("quadcosim: interrupted", file=sys.stderr)
        return 130
    except OSError as error:  # the machine, not the program: a full disk, a folder one may not write to
        where = f"{error.filename}: " if error.filename else ""
        print(f"quadcosim: error: {where}{error.strerror or error}", file=sys.stderr)
        return 2
    except Exception as error:  # a bug: say so briefly; QUADCOSIM_DEBUG=1 shows the traceback
        if os.environ.get("QUADCOSIM_DEBUG"):
            raise
        print(f"quadcosim: internal error: {type(error).__name__}: {error} "
              "(please report it; QUADCOSIM_DEBUG=1 shows the traceback)", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
