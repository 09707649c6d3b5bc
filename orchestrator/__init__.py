"""quadcosim's orchestrator: SSP systems of FMI co-simulation FMUs, run by our own master on fmpy.

The public API (documented in orchestrator.api), the counterpart of `fmpy.simulate_fmu` for systems:

    from orchestrator import simulate
    r = simulate("ssp/SystemStructure.ssd", stop_time=5, parameters={"AttitudeController.switching": "sign"})
    r["Plant.x"], r.metrics().rmse_x_m, r.status

Layers, each importing only the ones below it (checked by import-linter):
cli -> rl -> api -> outputs -> studies | adapters -> project -> engine -> ssp -> errors | workfolder.
The names below are imported on first use, so that `import orchestrator.engine` stays light.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what __getattr__ imports on first use, for type checkers and IDEs
    from .api import (AnalyzeResult, CompareResult, RunOptions, Simulation, StudyResult, analyze, compare, design_lqg,
                      load_system, run_sweep, simulate, study, validate)
    from .engine.result import SimulationResult
    from .engine.state import SavedState
    from .errors import DivergedError, FmuError, InputError, QuadcosimError, SimulationError
    from .studies.baselines import LqgDesignResult
    from .studies.sweep import SweepResult

__all__ = ["simulate", "RunOptions", "load_system", "Simulation", "SimulationResult", "SavedState", "run_sweep", "SweepResult",
           "validate",
           "compare", "CompareResult", "analyze", "AnalyzeResult", "study", "StudyResult", "design_lqg", "LqgDesignResult", "evaluate", "EvaluateResult", "QuadcosimError", "InputError", "SimulationError", "DivergedError",
           "FmuError"]

_FROM = {"SimulationResult": "orchestrator.engine.result", "SweepResult": "orchestrator.studies.sweep",
         "LqgDesignResult": "orchestrator.studies.baselines",
         "SavedState": "orchestrator.engine.state",
         **{name: "orchestrator.errors" for name in ("QuadcosimError", "InputError", "SimulationError",
                                                     "DivergedError", "FmuError")}}


def __getattr__(name: str) -> Any:
    if name not in __all__:
        raise AttributeError(f"module 'orchestrator' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(_FROM.get(name, "orchestrator.api")), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
