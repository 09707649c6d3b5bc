"""What the verbs share: NAME=VALUE options, --limit, the run options, and printing a stopped run."""

from __future__ import annotations

import argparse
import math
import sys
from fnmatch import fnmatchcase
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

from .. import project
from ..errors import InputError, SimulationError, did_you_mean

if TYPE_CHECKING:
    from ..engine.system import System


def key_value(text: str, option: str) -> tuple[str, str]:
    """'NAME=VALUE' -> (NAME, VALUE); raises InputError naming the option."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise InputError(f"{option} {text!r}: expected NAME=VALUE")
    return name.strip(), value.strip()


def parse_limits(items: Sequence[str], disabled: bool, outputs: Sequence[str] = ()) -> dict[str, tuple[float, float]] | None:
    """The flight limits of --limit (on top of the project's), {} with --no-limits, None (the project's) without."""
    if disabled:
        return {}
    if not items:
        return None
    limits = dict(project.DEFAULT_LIMITS)
    for item in items:
        name, value = key_value(item, "--limit")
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


def parse_sample_periods(items: Sequence[str] | None) -> dict[str, str]:
    """--sample-period COMPONENT.PARAMETER options as {component: parameter}; raises InputError for another form."""
    out: dict[str, str] = {}
    for item in items or ():
        component, dot, parameter = item.partition(".")
        if not dot or not component or not parameter:
            raise InputError(f"--sample-period {item!r}: expected COMPONENT.PARAMETER, e.g. AttitudeController.Ts")
        out[component] = parameter
    return out


def parse_parameters(items: Sequence[str] | None) -> dict[str, object]:
    """--set COMPONENT.VAR=VALUE options as a dict (checked by the run against the FMUs)."""
    return dict(key_value(item, "--set") for item in items or ())


def run_parameters(args: argparse.Namespace, system: System) -> dict[str, object]:
    """--switching and --width (for every component with that parameter, each value checked against its FMU: the
    switching functions are the items of its Enumeration), then --set."""
    from ..engine.overrides import expand_shortcuts, parse_value, split_name

    values: dict[str, object] = {}
    for variable, option, value in (("switching", "--switching", args.switching), ("width", "--width", args.width)):
        if value is not None:
            for name in expand_shortcuts(system, {variable: value}):
                values[name] = parse_value(split_name(system, name, option)[1], value, option)
    return {**values, **parse_parameters(args.set)}


def add_run_options(p: argparse.ArgumentParser) -> None:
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
    add_isolation_options(p)


def add_executor_options(p: argparse.ArgumentParser) -> None:
    """--scheduler, --workers and --serial: where the cases of a study or an evaluation run."""
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run the cases on this existing Dask cluster")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes (default: the cores)")
    p.add_argument("--serial", action="store_true", help="every case in this process, one after the other")


def add_isolation_options(p: argparse.ArgumentParser) -> None:
    """--isolate [COMPONENT] and --step-timeout S (run, sweep)."""
    p.add_argument("--isolate", action="append", nargs="?", const=ALL_COMPONENTS, metavar="COMPONENT",
                   help="run FMUs each in a process of its own, so that a crash or a hang stops the run with a "
                        "message naming the component instead of ending quadcosim: every FMU, or with COMPONENT "
                        "that one (repeatable; the system file's isolation annotations apply in any case; see "
                        "docs/errors.md)")
    p.add_argument("--step-timeout", type=float, metavar="S",
                   help="isolated FMUs: the longest one FMI call may take [s] before the run stops and the FMU's "
                        "process is killed (default: the file's stepTimeout, else 60; 0: no limit)")


ALL_COMPONENTS = "*"


def isolation_options(args: argparse.Namespace) -> tuple[bool | tuple[str, ...], float | None]:
    """(isolate, step_timeout) from --isolate and --step-timeout: True for a bare --isolate, else the named
    components (a name may also be a comma-separated list)."""
    values = args.isolate or []
    if ALL_COMPONENTS in values:
        return True, args.step_timeout
    names = tuple(name.strip() for value in values for name in value.split(",") if name.strip())
    return names, args.step_timeout


def system_after_isolate(args: argparse.Namespace, attribute: str = "path") -> None:
    """`quadcosim run --isolate system.ssd`: argparse gives the system file to --isolate (whose COMPONENT is
    optional); a value that is an .ssd/.ssp or an existing file, with no system given, is the system."""
    values = args.isolate or []
    if getattr(args, attribute) is None and values and values[-1] != ALL_COMPONENTS:
        last = values[-1]
        if Path(last).suffix.lower() in (".ssd", ".ssp") or Path(last).is_file():
            setattr(args, attribute, last)
            values[-1] = ALL_COMPONENTS


def make_out_dir(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(f"--out {out}: cannot create the folder ({error.strerror or error})") from None


def rows_so_far(csv: Path) -> tuple[int, float | None]:
    """The number of rows in results.csv and the time of the last one."""
    rows, last = 0, None
    if csv.exists():
        with open(csv, encoding="ascii") as f:
            next(f, None)  # the header
            for line in f:
                rows += 1
                last = line
    return rows, (float(last.split(",", 1)[0]) if last else None)


def stopped_run(error: BaseException, csv: Path, prefix: str = "") -> int:
    """A run that failed or was interrupted: say where its rows are; 130 for Ctrl-C, else raise."""
    rows, last = rows_so_far(csv)
    where = f"; the {rows} rows computed so far are in {csv}"
    if isinstance(error, KeyboardInterrupt):
        at = f" at t = {last:g} s" if last is not None else ""
        print(f"quadcosim: interrupted{at}{where}", file=sys.stderr)
        return 130
    assert isinstance(error, SimulationError)
    stopped = SimulationError(f"{prefix}{error.message}{where}")
    stopped.exit_code = error.exit_code  # an isolated FMU that crashed (4) or hung (5) keeps its own
    raise stopped from None
