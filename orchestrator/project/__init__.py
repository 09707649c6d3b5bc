"""This project's knowledge, in one place: the default system, the flight limits, the sample-period
convention of our discrete blocks, and the paper's Fig. 3 wiring from which ssp/ is generated (`orchestrator.project.files`, with the SPEC §20
systems in `orchestrator.project.realistic`).

The generic layers (orchestrator.ssp, orchestrator.engine, orchestrator.adapters) know nothing of this;
the API, the studies and the CLI pass these defaults to them.
"""

from __future__ import annotations

import math
from pathlib import Path

from fmus.core.switching import code_of

from ..engine.settings import RunSettings
from .files import project_files, write_project_files  # noqa: F401 (the project's ssp/ files)

#: the folder of the repository (a checkout) this package lives in
CHECKOUT = Path(__file__).resolve().parents[2]
DEFAULT_SSD = Path("ssp") / "SystemStructure.ssd"

#: Flight limits checked on any component output of these names (a diverging flight stops the run).
DEFAULT_LIMITS: dict[str, tuple[float, float]] = {
    "*.phi": (-math.pi / 2, math.pi / 2),
    "*.theta": (-math.pi / 2, math.pi / 2),
    "*.x": (-1e3, 1e3),
    "*.y": (-1e3, 1e3),
    "*.z": (-1e3, 1e3),
}

#: the whole default loop as one FMU (`quadcosim build --container`)
CONTAINER_FMU = "QuadrotorClosedLoop.fmu"

#: our sampled blocks' sample period: a Real parameter `Tc` in seconds (the step must divide it)
SAMPLE_PERIOD_PARAMETER = "Tc"


def named_value(variable: str, value: object) -> object:
    """The value of a variable that our blocks let users give by name: `switching` ('sat' -> its code).

    Raises: ValueError for an unknown name."""
    if variable == "switching" and isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return code_of(value)  # a name (or an unknown one: the error lists the choices)
    return value


def project_root() -> Path:
    """The folder holding ssp/: the current folder when it has one, else the source checkout."""
    cwd = Path.cwd()
    if (cwd / DEFAULT_SSD).exists():
        return cwd
    if (CHECKOUT / DEFAULT_SSD).exists():
        return CHECKOUT
    return cwd


def default_system() -> Path:
    """The default system, ssp/SystemStructure.ssd (the paper's Fig. 3)."""
    return project_root() / DEFAULT_SSD


def run_settings(*, limits: dict[str, tuple[float, float]] | None = None, **settings) -> RunSettings:
    """RunSettings with this project's defaults: DEFAULT_LIMITS when `limits` is None ({} = none), and the
    `Tc` sample-period convention. Other keywords are RunSettings' own."""
    return RunSettings(limits=DEFAULT_LIMITS if limits is None else limits,
                       sample_period_parameter=SAMPLE_PERIOD_PARAMETER, **settings)
