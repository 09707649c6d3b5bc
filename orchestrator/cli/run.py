"""The verbs around one system: build, init, run, validate, pack, diagram."""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
from pathlib import Path

from .. import project
from ..errors import InputError, SimulationError
from .common import (add_run_options, isolation_options, make_out_dir, parse_limits, parse_sample_periods,
                     run_parameters, stopped_run, system_after_isolate)
from .verbs import help_of

# each verb imports what it runs when it runs (orchestrator.cli.verbs): --help and validate start quickly

EPILOG = f"""examples:
  quadcosim build                      build the FMUs (FMI 2.0 and 3.0) and build/quadrotor.ssp
  quadcosim run                        the default closed loop (ISMC with sat, 30 s helix)
  quadcosim run --switching sign --stop-time 5 --out results/sign
  quadcosim run ssp/PidAttitude.ssd    the same loop with another attitude controller (or: run PidAttitude)
  quadcosim init my-loop               copies of the systems and parameter sets to edit, in my-loop/
  quadcosim validate build/quadrotor.ssp
  quadcosim run build/quadrotor.ssp --engine libcosim --stop-time 5 --out results/libcosim
  quadcosim build --container          also the whole loop as one FMU: build/QuadrotorClosedLoop.fmu (and
                                       its FMI 3.0 twin build/QuadrotorClosedLoop3.fmu)
  quadcosim sweep ssp/sweeps/quick.toml   a parameter sweep on a local Dask cluster, with a report
  quadcosim compare                    the five switching functions side by side: table, figures, conclusion

where things are: the systems in ssp/ and the FMUs in build/fmus/ of a checkout (the current folder, or the
one quadcosim is installed from in editable mode); for an installed wheel in the user cache folder,
<cache>/quadcosim/<version>/ssp and .../build/fmus; ${project.HOME_VARIABLE} names another folder.
"""


def cmd_build(args: argparse.Namespace) -> int:
    from fmus.fmi import compiled_modules, law_compiler
    from fmus.fmi.build import build_all

    from ..adapters.container import build_container
    from ..ssp.writer import pack

    out_dir = Path(args.out_dir) if args.out_dir else project.build_folder()
    fmu_dir, fmu3_dir = out_dir / project.FMU_FOLDERS[2], out_dir / project.FMU_FOLDERS[3]
    if not compiled_modules.enabled():
        print(f"the FMUs carry their .py modules only ({compiled_modules.VARIABLE}=0)")
    else:
        laws = law_compiler.laws_of_this_build()
        if laws.folder is None:
            print(f"the FMUs carry their .py modules only: the laws could not be compiled ({laws.reason})")
        else:
            done = "compiled" if laws.compiled_now else "found"
            print(f"{done} {len(laws.modules)} law modules in {laws.folder} (the FMUs carry them beside their .py)")
    for path in build_all(fmu_dir):
        print(f"built {path}")
    for path in build_all(fmu3_dir, fmi_version=3):  # the same blocks as FMI 3.0 FMUs
        print(f"built {path} (FMI 3.0)")
    ssd = project.default_system()
    ssd3 = ssd.with_name(project.FMI3_SYSTEM)
    ssp = pack(ssd, out_dir / "quadrotor.ssp", fmu_dir=fmu_dir)
    print(f"packed {ssp} (from {ssd})")
    if ssd3.exists():
        ssp3 = pack(ssd3, out_dir / project.FMI3_ARCHIVE, fmu_dir=fmu3_dir)
        print(f"packed {ssp3} (from {ssd3})")
    if fmu_dir.resolve() != project.fmu_folder().resolve():
        print(f"note: the systems in {ssd.parent} use the FMUs in {project.fmu_folder()}, not these")
    if args.container:
        container = build_container(out_dir / "quadrotor.ssp", out_dir / project.CONTAINER_FMU)
        print(f"built {container} (the whole loop as one FMU; its inner FMUs need Python in the host process)")
        container = build_container(out_dir / project.FMI3_ARCHIVE, out_dir / project.CONTAINER_FMU3, fmi_version=3)
        print(f"built {container} (the same as an FMI 3.0 FMU, around the FMI 3.0 FMUs)")
    return 0


def cmd_init(args: argparse.Namespace) -> int:
    dest = Path(args.dir)
    written = project.init_folder(dest, force=args.force)
    systems = [p.name for p in written if p.suffix == ".ssd"]
    print(f"wrote {len(written)} files in {dest}/: {len(systems)} systems ({', '.join(systems)}), "
          "their parameter sets in parameters/ and the sweep files in sweeps/")
    fmus = project.fmu_folder()
    built = fmus.is_dir() and any(fmus.glob("*.fmu"))
    print(f"their components are the FMUs in {fmus}" + ("" if built else " (not built yet: run `quadcosim build`)"))
    first = "SystemStructure.ssd" if "SystemStructure.ssd" in systems else (systems or [""])[0]
    print(f"edit them, then: quadcosim run {dest / first}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from .. import api
    from ..engine.observers import read_parquet
    from ..engine.recorder import read_results
    from ..outputs.figures import run_figures
    from ..studies.metrics import flight_columns, metrics_of, metrics_text

    system_after_isolate(args)
    path = api.system_path(args.path)
    out = Path(args.out)
    csv = out / ("results.parquet" if args.format == "parquet" else "results.csv")
    isolate, step_timeout = isolation_options(args)
    with api.load_system(path) as system:
        options = api.RunOptions(
            stop_time=args.stop_time, step=args.step, parameters=run_parameters(args, system),
            record=args.record or None, algorithm=args.algorithm, output_interval=args.output_interval,
            limits=parse_limits(args.limit or (), args.no_limits, system.output_names()), output=csv,
            engine=args.engine, progress=not args.quiet, start_from=args.start_from, save_state=args.save_state,
            keep=False, isolate=isolate, step_timeout=step_timeout,
            sample_periods=parse_sample_periods(args.sample_period))
        sim = api.prepare(system, options)  # every input checked before anything is written
        if args.engine == "quadcosim":  # the columns the metrics and figures read stay in memory, the rest on disk
            wanted = flight_columns(sim.recorded)
            options = dataclasses.replace(options, keep=True if wanted is None else tuple(wanted))
        make_out_dir(out)
        fmu_messages = fmu_log_file(out / "fmu.log")  # every FMU message of the run, whatever --log-level says
        try:
            result = api.execute(sim, options)
        except (SimulationError, KeyboardInterrupt) as error:
            return stopped_run(error, csv, "" if args.engine == "quadcosim" else f"{args.engine}: ")
        finally:
            fmu_messages.close()
    if args.engine == "quadcosim":
        print(f"{path}: {result.rows} rows, t = {result.final_time:g} s, algorithm {result.algorithm}, "
              f"step {result.step:g} s, {result.wall_seconds:.2f} s wall")
    else:
        print(f"{path}: {result.rows} rows, t = {result.final_time:g} s, engine {args.engine}, "
              f"step {result.step:g} s, {result.wall_seconds:.2f} s wall")
        for note in result.settings.get("notes", ()):
            print(f"  note: {note}")
    if result.settings.get("saved_state"):
        print(f"saved every FMU's state at t = {result.final_time:g} s in {result.settings['saved_state']}")
    if result.values is not None:  # our master kept the columns the metrics and figures read
        results = {name: result.values[name] for name in result.values.dtype.names or ()}
    else:  # another engine's rows are on disk: read back what the metrics and figures use
        wanted = flight_columns(result.columns)
        results = (read_parquet(csv, wanted)[0] if csv.suffix == ".parquet" else read_results(csv, wanted))
    metrics = metrics_of(results, result.wall_seconds)  # a flight's tracking and chattering, else every output's
    print(metrics_text(metrics))
    (out / "metrics.json").write_text(json.dumps(metrics.as_row(), indent=2) + "\n")
    if not args.no_plots:
        figures = run_figures(results, out)
        print(f"wrote {csv}, {out / 'metrics.json'} and {len(figures)} figure{'s' if len(figures) != 1 else ''} in {out}/")
    else:
        print(f"wrote {csv} and {out / 'metrics.json'}")
    if (out / "fmu.log").exists():
        print(f"the FMUs' messages are in {out / 'fmu.log'}")
    return 0


class fmu_log_file:
    """The FMUs' messages (logger orchestrator.fmu, every level) in a file, created at the first message."""

    def __init__(self, path: Path) -> None:
        self.handler = logging.FileHandler(path, encoding="utf-8", delay=True)
        self.handler.setFormatter(logging.Formatter("%(levelname)s %(message)s"))
        self.handler.setLevel(logging.DEBUG)
        logging.getLogger("orchestrator.fmu").addHandler(self.handler)

    def close(self) -> None:
        logging.getLogger("orchestrator.fmu").removeHandler(self.handler)
        self.handler.close()


def cmd_validate(args: argparse.Namespace) -> int:
    from .. import api

    failed = 0
    for path in args.paths or [project.default_system()]:
        problems = api.validate(path)
        if problems:
            failed += 1
            print(f"{path}: {len(problems)} problem{'s' if len(problems) > 1 else ''}")
            for p in problems:
                print(f"  - {p}")
        else:
            print(f"{path}: no problems found")
    return 2 if failed else 0


def cmd_pack(args: argparse.Namespace) -> int:
    from .. import api
    from ..ssp.writer import pack

    print(f"packed {pack(api.system_path(args.path), Path(args.out))}")
    return 0


def cmd_diagram(args: argparse.Namespace) -> int:
    from .. import api
    from ..outputs.diagram import draw

    path = api.system_path(args.path)
    out = Path(args.out) if args.out else Path(path.stem + ".svg")
    print(f"wrote {draw(path, out)}")
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    from ..engine.observers import read_parquet
    from ..engine.recorder import read_results
    from ..outputs.animation import animate

    folder = Path(args.results)
    source = folder / "results.parquet" if (folder / "results.parquet").exists() else folder / "results.csv"
    if folder.is_file():
        source, folder = folder, folder.parent
    if not source.exists():
        raise InputError(f"no results.csv or results.parquet here: run `quadcosim run --out {folder}` first",
                         file=folder)
    results = read_parquet(source)[0] if source.suffix == ".parquet" else read_results(source)
    out = Path(args.out) if args.out else folder / "flight.gif"
    if out.suffix.lower() != ".gif":
        raise InputError(f"--out {out}: the animation is a .gif (an .mp4 is written beside it where ffmpeg exists)")
    try:
        written = animate(results, out, fps=args.fps, seconds=args.seconds, mp4=not args.no_mp4)
    except ValueError as error:
        raise InputError(str(error), file=source) from None
    print(f"wrote {' and '.join(str(p) for p in written)}")
    return 0


def add_parsers(sub) -> None:
    p = sub.add_parser("build", help=help_of("build"),
                       description="Build the FMUs (byte-reproducible) and pack the default system into quadrotor.ssp. "
                                   "In a checkout they go to its build/; for an installed wheel to the user cache "
                                   f"folder <cache>/quadcosim/<version>/build (${project.HOME_VARIABLE} names another "
                                   "folder), next to the copy of the systems that reference them.")
    p.add_argument("--out-dir", metavar="DIR",
                   help=f"output folder (default: {_shown(project.build_folder)}): the systems keep using the FMUs "
                        "of the default folder")
    p.add_argument("--container", action="store_true",
                   help="also build build/QuadrotorClosedLoop.fmu, the whole loop as one FMU for single-FMU "
                        "importers (fmu-manipulation-toolbox container, the 'interop' extra; see docs/interop.md)")
    p.set_defaults(func=cmd_build)

    p = sub.add_parser("init", help=help_of("init"),
                       description="Copy the systems (SystemStructure.ssd, PidAttitude.ssd, Wind.ssd), their parameter "
                                   "sets (parameters/*.ssv) and the sweep files (sweeps/*.toml) into DIR, for you to "
                                   "edit: swap a block, change a parameter. Their components stay the built FMUs "
                                   "(absolute paths), so the copies run from anywhere.")
    p.add_argument("dir", metavar="DIR", help="the folder to write (created if needed)")
    p.add_argument("--force", action="store_true", help="replace files of the same names in DIR")
    p.set_defaults(func=cmd_init)

    p = sub.add_parser("run", help=help_of("run"),
                       description="Co-simulate a system: the default closed loop of Fig. 3, or any .ssd/.ssp. "
                                   "Writes results.csv (as the run goes), metrics.json and figures to --out.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("path", nargs="?", help="an .ssd file or .ssp archive, or the name of a shipped system "
                                           "(SystemStructure, PidAttitude, Wind; default: ssp/SystemStructure.ssd)")
    add_run_options(p)
    p.add_argument("--out", default="results", metavar="DIR",
                   help="folder for results.csv, metrics and figures (default: results)")
    p.add_argument("--record", action="append", metavar="PATTERN",
                   help="outputs to record, e.g. 'Plant.*' (repeatable; default: every output)")
    p.add_argument("--limit", action="append", metavar="PATTERN=MIN:MAX",
                   help="stop when an output leaves [MIN, MAX] (default: |phi|, |theta| < 90 deg, |x|,|y|,|z| < 1 km)")
    p.add_argument("--no-limits", action="store_true", help="do not check flight limits")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="no progress report")
    p.add_argument("--output-interval", type=float, metavar="S",
                   help="record only every S seconds of the communication points (a whole number of steps; "
                        "default: every step)")
    p.add_argument("--format", default="csv", choices=("csv", "parquet"),
                   help="results.csv (default) or results.parquet (column types and a provenance block; the "
                        "'parquet' extra)")
    p.add_argument("--save-state", metavar="FILE",
                   help="write every FMU's state at the stop time to FILE (go on from it with --start-from)")
    p.add_argument("--start-from", metavar="FILE",
                   help="go on from a state saved by --save-state: its time, every FMU restored, to --stop-time "
                        "(the same system and FMU builds; parameters come from the state)")
    p.add_argument("--sample-period", action="append", metavar="COMPONENT.PARAMETER",
                   help="the parameter that holds COMPONENT's sample period when it is not named Tc (an FMU of "
                        "another tool: --sample-period AttitudeController.Ts): the step must divide it, checked "
                        "before the run (repeatable)")
    p.add_argument("--engine", default="quadcosim", choices=("quadcosim", "libcosim", "fmpy-ssp"),
                   help="master that runs the file, with the same results.csv layout: quadcosim (ours), libcosim "
                        "(Open Simulation Platform) or fmpy-ssp (fmpy's SSP runner); the other two always step "
                        "Jacobi-type, so compare them with --algorithm jacobi (see docs/interop.md)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("animate", help=help_of("animate"),
                       description="Animate the quadrotor's body and rotors along the flown and the desired path of a "
                                   "run's results (the folder `quadcosim run --out` wrote), with the time and the "
                                   "attitude on every frame.")
    p.add_argument("results", metavar="RESULTS_DIR", help="a folder with results.csv (or results.parquet), or the file")
    p.add_argument("--out", metavar="FILE.gif", help="the animation (default: RESULTS_DIR/flight.gif)")
    p.add_argument("--fps", type=float, default=20.0, help="frames per second (default 20)")
    p.add_argument("--seconds", type=float, default=12.0,
                   help="length of the animation [s]: the flight is sped up or slowed to it (default 12)")
    p.add_argument("--no-mp4", action="store_true", help="only the GIF, even where ffmpeg exists")
    p.set_defaults(func=cmd_animate)

    p = sub.add_parser("validate", help=help_of("validate"))
    p.add_argument("paths", nargs="*", metavar="PATH", help="files to check (default: ssp/SystemStructure.ssd)")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("pack", help=help_of("pack"))
    p.add_argument("path", metavar="SSD")
    p.add_argument("--out", required=True, metavar="FILE.ssp")
    p.set_defaults(func=cmd_pack)

    p = sub.add_parser("diagram", help=help_of("diagram"))
    p.add_argument("path", nargs="?", metavar="PATH")
    p.add_argument("--out", metavar="FILE", help="output file, .svg or .png (default: <name>.svg)")
    p.set_defaults(func=cmd_diagram)


def _shown(where) -> str:
    """A default folder for --help: never a reason for --help to fail."""
    try:
        return str(where())
    except Exception:  # e.g. a current folder that was removed
        return "the home's build/"


__all__ = ["EPILOG", "add_parsers", "InputError"]
