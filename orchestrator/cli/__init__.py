"""The `quadcosim` command: build | init | run | validate | pack | diagram | compare | sweep | analyze | study.

argparse only: each verb parses its options, calls the Python API (orchestrator.api) and prints. Bad input
is one message naming the file, element and time, with exit code 2 (1 for a run that fails, 130 when
interrupted), never a traceback. The library's log messages (progress notes, warnings) go to stderr.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from typing import Sequence

from fmus import __version__

from ..errors import InputError, QuadcosimError
from . import analyze, compare, run, study, sweep


class _MessageOnly(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return record.getMessage()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="quadcosim", description="Quadrotor ISMC/PD flight control as FMI 2.0 co-simulation (FMUs + SSP).",
        epilog=run.EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"quadcosim {__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    sub.required = True
    run.add_parsers(sub)
    compare.add_parser(sub)
    sweep.add_parser(sub)
    analyze.add_parser(sub)
    study.add_parser(sub)
    for verb in sub.choices.values():  # every verb takes the log options
        add_log_options(verb)
    return parser


LOG_LEVELS = ("debug", "info", "warning", "error")


class _NotFmus(logging.Filter):
    """Leaves the FMUs' own messages out (by default they go to the run's fmu.log, and a failure names them)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.name.startswith("orchestrator.fmu")


def _configure_logging(level: str | None = None, log_file: str | None = None) -> list[logging.Handler]:
    """The library's messages at `level` and up on stderr, as lines of text (without a level: the master's at
    info, the FMUs' not), and with `log_file` into that file too (with time stamps)."""
    logger = logging.getLogger("orchestrator")
    logger.setLevel(logging.DEBUG)  # the handlers choose; a run's fmu.log takes the FMUs' messages of any level
    console = logging.StreamHandler(sys.stderr)
    console.setFormatter(_MessageOnly())
    if level is None:
        level = "info"
        console.addFilter(_NotFmus())
    console.setLevel(level.upper())
    handlers: list[logging.Handler] = [console]
    if log_file:
        try:
            to_file = logging.FileHandler(log_file, encoding="utf-8")
        except OSError as error:
            raise InputError(f"--log-file {log_file}: cannot write it ({error.strerror or error})") from None
        to_file.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        to_file.setLevel(level.upper())
        handlers.append(to_file)
    for handler in handlers:
        logger.addHandler(handler)
    return handlers


def add_log_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--log-level", choices=LOG_LEVELS,
                   help="show the messages of the master and of the FMUs (FMI logger) from this level up; debug "
                        "shows the FMUs' OK messages too (default: the master's from info, the FMUs' only in the "
                        "run's fmu.log)")
    p.add_argument("--log-file", metavar="FILE", help="also write the messages at --log-level to FILE")


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handlers: list[logging.Handler] = []
    try:
        handlers = _configure_logging(args.log_level, args.log_file)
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
    finally:
        for handler in handlers:
            logging.getLogger("orchestrator").removeHandler(handler)
            handler.close()
