"""The `quadcosim` command: build | init | run | validate | pack | diagram | compare | sweep.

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

from ..errors import QuadcosimError
from . import compare, run, sweep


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
    return parser


def _configure_logging() -> logging.Handler:
    """The library's messages (INFO and up) on stderr, as lines of text."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_MessageOnly())
    logger = logging.getLogger("orchestrator")
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    return handler


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = _configure_logging()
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
    finally:
        logging.getLogger("orchestrator").removeHandler(handler)
