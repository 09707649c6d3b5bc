"""`quadcosim validate`: every problem of an .ssd/.ssp at once, as a list of messages (never a traceback)."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from .errors import ProblemList, QuadcosimError
from .ssd import SsdReader
from .system import bind, schedule


def problems_of(path: Path) -> list[str]:
    """XSD and structure of the file, each FMU (exists, safe, fmpy-valid), connectors, units,
    parameter names and types, and algebraic loops."""
    work = Path(tempfile.mkdtemp(prefix="quadcosim-validate-"))
    problems = ProblemList()
    try:
        reader = SsdReader(Path(path), work)
        structure = reader.read()
        problems.extend(reader.problems)
        if structure is None:
            return list(problems)
        bound = bind(structure, work, problems)
        seen = set()
        for model in bound.models.values():
            if model.path.resolve() in seen:
                continue
            seen.add(model.path.resolve())
            for p in model.validation_problems():
                problems.add(p)
        if len(bound.models) == len(structure.components):
            try:
                schedule(bound, {})
            except QuadcosimError as error:
                problems.add(error)
        return list(problems)
    finally:
        shutil.rmtree(work, ignore_errors=True)
