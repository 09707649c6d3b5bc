"""The `quadcosim` command: build | init | run | validate | pack | diagram | compare | sweep | analyze | study | design
| block.

argparse only: each verb parses its options, calls the Python API (orchestrator.api) and prints. Bad input
is one message naming the file, element and time, with exit code 2 (1 for a run that fails, 130 when
interrupted), never a traceback. The library's log messages (progress notes, warnings) go to stderr.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
from typing import Sequence

from fmus import __version__

from ..errors import InputError, QuadcosimError
from .verbs import VERBS


class _MessageOnly(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return record.getMessage()


EPILOG = """examples:
  quadcosim build                      build the FMUs (FMI 2.0 and 3.0) and build/quadrotor.ssp
  quadcosim run                        the default closed loop (ISMC with sat, 30 s helix)
  quadcosim run PidAttitude            the same loop with another attitude controller (ssp/PidAttitude.ssd)
  quadcosim init my-loop               copies of the systems and parameter sets to edit, in my-loop/
  quadcosim compare                    the five switching functions side by side: table, figures, conclusion

`quadcosim VERB --help` shows a verb's options and examples.
"""


def _requested_verb(argv: Sequence[str]) -> str | None:
    """The verb of a command line: its first word that is not an option (the top level's options take no value)."""
    return next((word for word in argv if not word.startswith("-")), None)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser of `quadcosim`: every verb, with the options of the verb that `argv` asks for (the others are
    listed with their help only, so that their modules are not imported); with argv None, every verb's options."""
    parser = argparse.ArgumentParser(
        prog="quadcosim", description="Quadrotor ISMC/PD flight control as FMI 2.0 and 3.0 co-simulation "
                                      "(FMUs + SSP).",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"quadcosim {__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    sub.required = True
    wanted = set(VERBS) if argv is None else {_requested_verb(argv)}
    modules = {VERBS[verb][0] for verb in wanted if verb in VERBS}
    for verb, (module, help_text) in VERBS.items():
        if module in modules:
            if verb not in sub.choices:  # a module adds all its verbs at once
                import importlib

                importlib.import_module(f"{__name__}.{module}").add_parsers(sub)
        else:
            sub.add_parser(verb, help=help_text)
    for verb_parser in sub.choices.values():  # every verb takes the log options
        add_log_options(verb_parser)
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


def _terminate_as_interrupt(signum: int, frame: object) -> None:
    """SIGTERM (a job scheduler, `timeout`, `kill`) stops a verb as Ctrl-C does: through the SIGINT handler in
    force (a run's deferred interrupt stops at the next communication point), so that the rows computed so far
    are kept and every work folder is removed, instead of the process ending where it stands."""
    signal.raise_signal(signal.SIGINT)


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if signal.getsignal(signal.SIGTERM) == signal.SIG_DFL:  # a host that handles SIGTERM itself keeps its handler
        signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    args = build_parser(argv).parse_args(argv)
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
