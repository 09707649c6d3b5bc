"""Every problem of an .ssd/.ssp at once, as a list of messages (never a traceback)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from ..errors import ProblemList, QuadcosimError
from ..ssp.reader import SsdReader
from ..workfolder import WorkFolder
from .schedule import schedule
from .system import bind


def problems_of(path: Path, renamed: Mapping[str, Mapping[str, str]] | None = None) -> list[str]:
    """The problems of a system file: XSD and structure, each FMU (exists, safe, fmpy-valid), connectors,
    units, parameter names and types, and algebraic loops.

    Parameters: `path` an .ssd, .ssp or a folder with a SystemStructure.ssd; `renamed` as for load_system.
    Returns: one message per problem (empty when there are none).
    """
    problems = ProblemList()
    with WorkFolder("validate") as work:
        reader = SsdReader(Path(path), work.path)
        structure = reader.read()
        problems.extend(reader.problems)
        if structure is None:
            return list(problems)
        bound = bind(structure, work.path, problems, renamed)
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
