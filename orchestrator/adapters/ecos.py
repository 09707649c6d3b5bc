"""Our .ssp on ecos (`ecospy`, a C++ co-simulation engine on fmi4c), for comparison with our master.

ecos reads the .ssp itself (the component-level .ssv bindings included) and steps it Jacobi-type: every FMU
steps on the values of the previous communication point, so compare it with `quadcosim run --algorithm
jacobi`. It moves the outputs to the inputs right after each step, so an output read then that depends on
its FMU's inputs (the controllers' commands) is the one our master reports a row later; the plant's states
compare row by row. fmi4c prints `Function "fmi3GetVersion" is not provided by this FMU.` on stdout for
every FMI 3.0 FMU it loads (the function is exported; the message is fmi4c's). ecos unpacks the .ssp into
an `ecos_ssp_<uuid>` folder under TMPDIR and leaves it there: run_ssp points TMPDIR at its own work folder
while ecos runs, so the folder goes with it.

ecospy's bundled `libecosc.so` needs oneTBB's `libtbb.so.12`, which ecospy does not ship: `load_ecospy()`
takes the system's (Debian's `libtbb12`) or else the one the `tbb` wheel installs into the environment's
lib/, loaded with RTLD_GLOBAL before ecospy loads its library, so no LD_LIBRARY_PATH is needed.

This is not an `--engine`: see docs/interop.md (ecos).
"""

from __future__ import annotations

import ctypes
import importlib
import importlib.metadata
import sys
from pathlib import Path
from types import ModuleType

import numpy as np

from ..engine.settings import RunSettings
from ..errors import InputError, SimulationError, SspError
from ..ssp.writer import pack
from ..workfolder import WorkFolder
from .common import plan_run, refuse_set_enumerations, without_enumeration_parameters

TBB_SONAME = "libtbb.so.12"
_INSTALL = "pip install 'quadcosim[interop]' (it brings ecospy and tbb), or install Debian's libtbb12"


def tbb_library() -> str | None:
    """The `libtbb.so.12` that the installed `tbb` distribution ships (None if it is not installed or has none)."""
    try:
        dist = importlib.metadata.distribution("tbb")
    except importlib.metadata.PackageNotFoundError:
        return None
    for file in dist.files or ():
        if file.name == TBB_SONAME:
            path = Path(str(dist.locate_file(file))).resolve()
            if path.exists():
                return str(path)
    return None


def load_ecospy() -> ModuleType:
    """ecospy imported, with oneTBB loaded first (the system's, else the `tbb` package's).

    Raises: InputError naming what is missing: ecospy, or a libtbb.so.12 (neither the system nor `tbb`).
    """
    if "ecospy" in sys.modules:
        return sys.modules["ecospy"]
    try:
        importlib.metadata.distribution("ecospy")
    except importlib.metadata.PackageNotFoundError:
        raise InputError(f"ecos needs the ecospy package, which is not installed: {_INSTALL}") from None
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(TBB_SONAME, mode=ctypes.RTLD_GLOBAL)  # the system's, if the dynamic loader finds one
        except OSError:
            wheel = tbb_library()
            if wheel is None:
                raise InputError(f"ecospy's libecosc.so needs {TBB_SONAME} (oneTBB), and neither the system's "
                                 f"libraries nor an installed `tbb` package provide it: {_INSTALL}") from None
            try:
                ctypes.CDLL(wheel, mode=ctypes.RTLD_GLOBAL)
            except OSError as error:
                raise InputError(f"the `tbb` package's {wheel} cannot be loaded ({error}): {_INSTALL}") from None
    try:
        return importlib.import_module("ecospy")
    except OSError as error:  # ecospy loads libecosc.so when it is imported
        raise InputError(f"ecospy cannot load its libecosc.so ({error}): {_INSTALL}") from None


def run_ssp(path: str | Path, *, stop_time: float | None = None, step: float | None = None,
            start_time: float | None = None, record: list[str] | None = None) -> dict[str, np.ndarray]:
    """Run an .ssp (or .ssd, packed first) on ecos; returns {'time': ecos's times, 'Component.variable': values}.

    The run is checked and resolved by our reader first (times from the file's DefaultExperiment unless given, the
    outputs our master would record, `record` patterns as for our master); one row at the start time, after ecos's
    initialization, then one after every step.
    ecos leaves FMI Enumeration variables out of the model and refuses an ssv:Enumeration: a system whose parameter
    sets have one runs from a copy without them, when each is the FMU's start value.
    Raises: InputError for a missing package or what ecos is not checked to do here (LinearTransformations, unit
    conversions, String outputs, an Enumeration set to another value than its start); SspError when ecos cannot load the file; SimulationError when it does not step.
    """
    path = Path(path)
    plan = plan_run(path, RunSettings(start_time=start_time, stop_time=stop_time, step=step, record=record,
                                      algorithm="jacobi"))
    if plan.scaled:
        raise InputError(f"{path}: connection {plan.scaled[0]} has a LinearTransformation or a unit conversion, "
                         "which ecos is not checked to apply (use our master)")
    getters = {"Real": "get_real", "Integer": "get_integer", "Enumeration": "get_integer", "Boolean": "get_bool"}
    for name, type_ in zip(plan.columns, plan.types):
        if type_ not in getters:
            raise InputError(f"{path}: {name} is {type_}; this adapter reads Real, Integer and Boolean outputs only")
    refuse_set_enumerations(plan, "ecos")
    ecospy = load_ecospy()
    with WorkFolder("ecos") as work, work.as_temporary_directory():
        if any(type_ == "Enumeration" for items in plan.parameters.values() for _, type_, _ in items):
            # ecos refuses an ssv:Enumeration, and would not apply it: a copy without them (each is the start)
            ssp = pack(without_enumeration_parameters(path, work.path / "system"), work.path / f"{path.stem}.ssp")
        else:
            ssp = path if path.suffix.lower() == ".ssp" else pack(path, work.path / f"{path.stem}.ssp")
        try:
            sim = ecospy.EcosSimulation(ssp_path=str(ssp.resolve()), step_size=plan.step)
        except Exception as error:  # ecospy raises a plain Exception with ecos's last error
            raise SspError(f"ecos cannot load it: {error}", file=path) from None
        try:
            reads = [(getattr(sim, getters[type_]), name.replace(".", "::", 1))
                     for name, type_ in zip(plan.columns, plan.types)]
            if not sim.init(plan.start):
                raise SimulationError(f"ecos could not initialize {path.name}: {ecospy.EcosLib.get_last_error()}")
            times = np.empty(plan.steps + 1)
            values = np.empty((plan.steps + 1, len(reads)))
            for k in range(plan.steps + 1):
                if k:
                    sim.step()
                times[k] = sim.get_time()
                if k and not times[k] > times[k - 1]:
                    raise SimulationError(f"ecos did not step from t = {times[k - 1]:.6g} s: "
                                          f"{ecospy.EcosLib.get_last_error()}")
                values[k] = [read(identifier) for read, identifier in reads]
            sim.terminate()
        finally:
            sim.free()
    return {"time": times, **{name: values[:, i] for i, name in enumerate(plan.columns)}}
