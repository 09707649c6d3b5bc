"""Other engines and exporters for our .ssd/.ssp files: libcosim (OSP), fmpy's SSP runner, and the whole
system as one container FMU (fmu-manipulation-toolbox). Their packages are optional imports (the
`interop` extra): importing this package does not need them.

Every engine is checked by our own reader and master first (orchestrator.adapters.common), checks the same
flight limits and non-finite values, writes results.csv as our master does ("time", then the recorded
"Component.variable" outputs in the same order), and keeps the rows computed before a failure.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Callable

from ..errors import InputError, SimulationError

if TYPE_CHECKING:
    from ..engine.result import SimulationResult
    from ..engine.settings import RunSettings

log = logging.getLogger(__name__)

ENGINES = ("quadcosim", "libcosim", "fmpy-ssp")
#: other engines are Jacobi-type: compare them with `quadcosim run --algorithm jacobi`
JACOBI_ENGINES = ("libcosim", "fmpy-ssp")
#: the package each engine needs (pip install 'quadcosim[interop]')
_PACKAGES = {"libcosim": "libcosimpy", "fmpy-ssp": "fmpy"}


def run_engine(engine: str, path: Path, settings: RunSettings, *, output: Path | None = None, keep: bool = True,
               progress: Callable[[float], None] | None = None, check: bool = True) -> SimulationResult:
    """Run an .ssd/.ssp on another engine, with the rows handled as our master handles them.

    Parameters: `engine` 'libcosim' or 'fmpy-ssp'; `settings` as for our master (the algorithm is the
    engine's, Jacobi-type); `output` results.csv to write; `keep` keep the rows in the result; `progress`
    called with the time of the latest rows; `check` raise the run's SimulationError (else return it).
    Returns: the SimulationResult (settings['notes'] says what the engine does differently).
    Raises: InputError for an unknown engine, a missing package or a run the engine cannot do;
        SimulationError (with check) when the run fails, after every row before the fault is handed over.
    """
    if engine not in JACOBI_ENGINES:
        raise InputError(f"unknown engine {engine!r}: use one of {', '.join(ENGINES)}")
    from .common import Rows, plan_run  # the engines' shared checks, imported when an engine runs

    runner: ModuleType  # libcosim or fmpy_ssp: a refuse(plan) (optional) and a run(plan, rows)
    try:
        if engine == "libcosim":
            from . import libcosim as runner
        else:
            from . import fmpy_ssp as runner
    except ModuleNotFoundError as missing:
        raise InputError(f"--engine {engine} needs {_PACKAGES[engine]} ({missing.name} is missing): "
                         "pip install 'quadcosim[interop]'") from None
    plan = plan_run(Path(path), settings)
    if hasattr(runner, "refuse"):  # what the engine cannot run as written, before results.csv is started
        runner.refuse(plan)
    wall0 = time.perf_counter()
    rows = Rows(plan, None if output is None else Path(output), keep, progress)
    error: SimulationError | None = None
    notes: list[str] = []
    try:
        notes = runner.run(plan, rows)
    except SimulationError as exc:
        error = exc
    finally:
        rows.close()
    result = rows.result(engine, wall0, error, notes)
    if error is not None and check:
        error.result = result
        raise error
    return result
