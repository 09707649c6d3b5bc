"""Reproducible FMU builder on top of pythonfmu's runtimes: every block as an FMI 2.0 FMU (pythonfmu 0.7) and
as an FMI 3.0 FMU (pythonfmu3), from the same block class and the same Variable declarations.

pythonfmu 0.7 writes no units, no output dependencies, no InitialUnknowns, a random GUID and
time-stamped zip entries, and its linux64 binary runs only in a process that has loaded libpython.
This builder keeps pythonfmu's runtime (its binaries and its Python package, bundled as pythonfmu's
own builder does) and writes:

* a complete modelDescription.xml generated from the block's declared Variables;
* only the modules the block imports (its import closure inside the `fmus` package), under a
  package name derived from their content hash, so FMUs of different builds can share one process;
* as the linux64 binary, the launcher (fmus/fmi/launcher/launcher.c over launcher_shared.c, the layer it
  shares with the FMI 3.0 launcher, compiled here with the C compiler, -Wall -Wextra -Werror): it brings the
  Python runtime up in any host and forwards FMI to pythonfmu's library, which sits beside it;
  resources/python_runtime.txt records the libpython it loads;
* documentation/licenses/ (the folder FMI 2.0 and 3.0 reserve for them): license.txt, the entry point, with
  quadcosim's MIT licence and what else the FMU contains, and the MIT licences of the pythonfmu runtime it
  ships (copies kept as package data in fmus/fmi/licenses/, so an installed wheel builds the same FMUs);
* a zip with sorted entries and fixed time stamps: the same sources give the same bytes.

The FMI 3.0 FMU is built the same way from pythonfmu3 (`fmi_version=3`): a modelDescription.xml of FMI 3.0
(Float64/Int32/Boolean with units, the independent variable `time`, dependencies by value reference), the
FMI 3.0 launcher (launcher3.c over the same shared layer) as binaries/x86_64-linux/<model>.so, and an entry
module that puts the block together with fmus/fmi/fmi3.py.

Both launchers include the standard's FMI headers from the installed fmpy (fmpy/c-code/): fmpy is a dependency
of quadcosim wherever it builds, so there is one copy of the standard's declarations and no second licence to
track; the headers declare types and functions only, so the binaries' bytes do not depend on their comments.
"""

from __future__ import annotations

import ast
import errno
import functools
import hashlib
import html
import importlib
import logging
import os
import platform
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import fmpy
from lxml import etree

from orchestrator.archive import write_zip

import pythonfmu
import pythonfmu3

from .. import __version__
from ..blocks import BLOCKS, block_class
from . import law_compiler
from .variables import UNITS, Variable

log = logging.getLogger(__name__)

PACKAGE_ROOT = Path(__file__).resolve().parents[1]  # the `fmus` package directory
PACKAGE_NAME = "fmus"
LAUNCHER_DIR = Path(__file__).resolve().parent / "launcher"
#: the licence texts every FMU carries: quadcosim.txt (= LICENSE), pythonfmu.txt, pythonfmu3.txt
LICENSE_DIR = Path(__file__).resolve().parent / "licenses"
#: each FMI version's launcher, and the layer both share (python_runtime.h: bringing Python up)
LAUNCHER_MAIN = {2: "launcher.c", 3: "launcher3.c"}
LAUNCHER_SHARED = ("launcher_shared.c", "launcher_shared.h", "python_runtime.h")
#: the standard's FMI 2.0 and 3.0 headers, as fmpy ships them; those each launcher includes
FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"
FMI_HEADER_FILES = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
                    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
FMI_VERSIONS = (2, 3)
#: pythonfmu's linux64 library, beside the launcher in binaries/linux64/ (the launcher loads it by this name)
PYTHONFMU_LIBRARY = "libpythonfmu-export.so"
#: the Python runtime the FMU was built with, read by the launcher (resources/<this>)
RUNTIME_RECORD = "python_runtime.txt"
#: reproducible: no debug information, no symbol table (only the exported FMI functions), no paths; and no
#: warning: the launchers compile clean with these
LAUNCHER_FLAGS = ("-std=c11", "-O2", "-fPIC", "-shared", "-s", "-fvisibility=hidden", "-Wall", "-Wextra", "-Werror")
_GUID_NAMESPACE = uuid.UUID("5b2f1d0e-8c7a-4a53-9a0e-7f3c2b6d9e11")
_LOG_CATEGORIES = {
    "logStatusWarning": "Log messages with fmi2Warning status.",
    "logStatusDiscard": "Log messages with fmi2Discard status.",
    "logStatusError": "Log messages with fmi2Error status.",
    "logStatusFatal": "Log messages with fmi2Fatal status.",
    "logAll": "Log all messages.",
}


# ---- import closure ------------------------------------------------------------------------------
def _module_path(module: str) -> Path:
    rel = Path(*module.split(".")[1:])
    package_init = PACKAGE_ROOT / rel / "__init__.py"
    return package_init if package_init.exists() else (PACKAGE_ROOT / rel).with_suffix(".py")


def package_module_exists(module: str) -> bool:
    """Whether `module` (fmus.core.plant) is a module or a package of the `fmus` package."""
    return module.split(".")[0] == PACKAGE_NAME and _module_path(module).exists()


def _resolve(module: str, node: ast.ImportFrom) -> list[str]:
    """Modules of the `fmus` package that one `from ... import ...` statement needs."""
    if node.level == 0:
        if not (node.module or "").split(".")[0] == PACKAGE_NAME:
            return []
        base = node.module
    else:
        parts = module.split(".")
        is_package = _module_path(module).name == "__init__.py"
        anchor = parts if is_package else parts[:-1]
        anchor = anchor[: len(anchor) - (node.level - 1)]
        base = ".".join(anchor + ([node.module] if node.module else []))
    found = []
    for alias in node.names:
        candidate = f"{base}.{alias.name}"
        if _module_path(candidate).exists():
            found.append(candidate)  # `from . import mixer`: a submodule
        elif _module_path(base).exists():
            found.append(base)  # `from .mixer import realise`: a name in a module
    return found


def import_closure(module: str) -> list[str]:
    """All modules of the `fmus` package that `module` imports, directly or not (sorted, itself included)."""
    seen: set[str] = set()
    todo = [module]
    while todo:
        current = todo.pop()
        if current in seen:
            continue
        seen.add(current)
        tree = ast.parse(_module_path(current).read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                todo.extend(_resolve(current, node))
            elif isinstance(node, ast.Import) and any(a.name.split(".")[0] == PACKAGE_NAME for a in node.names):
                raise ValueError(f"{current}: use relative imports inside the fmus package (the FMU renames it)")
    return sorted(seen)


# ---- model description ---------------------------------------------------------------------------
def _fmt(value: float | int | bool, kind: str) -> str:
    if kind == "Boolean":
        return "true" if value else "false"
    if kind in ("Integer", "Enumeration"):
        return str(int(value))
    return repr(float(value))


def _enumeration_types(variables: tuple[Variable, ...]) -> dict[str, Variable]:
    """Declared type name -> the first Enumeration variable of that type (the items of the others must agree)."""
    types: dict[str, Variable] = {}
    for v in variables:
        if v.type == "Enumeration":
            first = types.setdefault(v.declared_type, v)
            if first.items != v.items:
                raise ValueError(f"variables {first.name} and {v.name} declare type {v.declared_type} with other items")
    return types


def _type_definitions(root: etree._Element, variables: tuple[Variable, ...], fmi_version: int) -> None:
    """TypeDefinitions of the Enumerations: FMI 2.0 SimpleType/Enumeration/Item, FMI 3.0 EnumerationType/Item."""
    types = _enumeration_types(variables)
    if not types:
        return
    definitions = etree.SubElement(root, "TypeDefinitions")
    for name, v in sorted(types.items()):
        if fmi_version == 2:
            parent = etree.SubElement(etree.SubElement(definitions, "SimpleType", {"name": name}), "Enumeration")
        else:
            parent = etree.SubElement(definitions, "EnumerationType", {"name": name})
        for item in v.items:
            attrs = {"name": item.name, "value": str(item.value)}
            if item.description:
                attrs["description"] = item.description
            etree.SubElement(parent, "Item", attrs)


def model_description(cls: type, guid: str) -> bytes:
    """The complete modelDescription.xml of a block class."""
    variables: tuple[Variable, ...] = cls.VARIABLES
    index = {v.name: i + 1 for i, v in enumerate(variables)}  # FMI indices are 1-based
    root = etree.Element("fmiModelDescription", {
        "fmiVersion": "2.0",
        "modelName": cls.__name__,
        "guid": guid,
        "description": _description(cls, "pythonfmu"),
        "author": "quadcosim",
        "version": __version__,
        "license": "MIT",
        "generationTool": f"quadcosim {__version__} (pythonfmu {pythonfmu.__version__} runtime)",
        "variableNamingConvention": "structured",
        "numberOfEventIndicators": "0",
    })
    etree.SubElement(root, "CoSimulation", {
        "modelIdentifier": cls.__name__,
        # the FMU contains the model and loads the interpreter as a library (docs/interop.md)
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true",  # Block._get_fmu_state (fmus/fmi/slave.py)
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    })
    units = etree.SubElement(root, "UnitDefinitions")
    for name in sorted({v.unit for v in variables if v.type == "Real"}):
        unit = etree.SubElement(units, "Unit", {"name": name})
        etree.SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
    _type_definitions(root, variables, 2)
    categories = etree.SubElement(root, "LogCategories")
    for name, text in _LOG_CATEGORIES.items():
        etree.SubElement(categories, "Category", {"name": name, "description": text})
    ex = cls.DEFAULT_EXPERIMENT
    etree.SubElement(root, "DefaultExperiment", {
        "startTime": repr(ex.start_time), "stopTime": repr(ex.stop_time), "stepSize": repr(ex.step_size)})

    model_variables = etree.SubElement(root, "ModelVariables")
    for vr, v in enumerate(variables):
        attrs = _variable_attributes(vr, v)
        sv = etree.SubElement(model_variables, "ScalarVariable", attrs)
        type_attrs = {}
        if v.type == "Real":
            type_attrs["unit"] = v.unit
        if v.type == "Enumeration":
            type_attrs["declaredType"] = v.declared_type
        if v.causality != "output":
            type_attrs["start"] = _fmt(v.start, v.type)
        if v.min is not None:
            type_attrs["min"] = _fmt(v.min, v.type)
        if v.max is not None:
            type_attrs["max"] = _fmt(v.max, v.type)
        etree.SubElement(sv, v.type, type_attrs)

    structure = etree.SubElement(root, "ModelStructure")
    outputs = [v for v in variables if v.causality == "output"]
    parameters = [index[v.name] for v in variables if v.causality == "parameter"]
    if outputs:
        out_el = etree.SubElement(structure, "Outputs")
        for v in outputs:
            deps = sorted(index[name] for name in v.depends_on)
            etree.SubElement(out_el, "Unknown", {"index": str(index[v.name]), "dependencies": " ".join(map(str, deps))})
        init_el = etree.SubElement(structure, "InitialUnknowns")
        for v in outputs:  # during initialization the outputs also depend on the parameters
            deps = sorted(set(index[name] for name in v.depends_on) | set(parameters))
            etree.SubElement(init_el, "Unknown", {"index": str(index[v.name]), "dependencies": " ".join(map(str, deps))})
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def _variable_attributes(vr: int, v: Variable) -> dict[str, str]:
    """A variable's attributes that FMI 2.0's ScalarVariable and FMI 3.0's typed elements share, in order."""
    attrs = {"name": v.name, "valueReference": str(vr), "description": v.description,
             "causality": v.causality, "variability": v.fmi_variability}
    if v.causality == "parameter":
        attrs["initial"] = "exact"
    elif v.causality == "output":
        attrs["initial"] = "calculated"
    return attrs


#: FMI 3.0's names of the declared types
FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "Enumeration": "Enumeration"}


def _description(cls: type, runtime: str) -> str:
    return ((cls.__doc__ or "").strip().splitlines()[0]
            + f" Runs Python in the host process ({runtime}): needs a CPython {sysconfig.get_config_var('VERSION')}"
              " shared library (libpython), which the FMU loads itself.")


def model_description3(cls: type, token: str) -> bytes:
    """The FMI 3.0 modelDescription.xml of a block class: the FMI 2.0 one's variables (same names, value
    references, units, start values and dependencies) as Float64/Int32/Boolean, plus the independent
    variable `time`."""
    from .fmi3 import TIME, time_reference

    variables: tuple[Variable, ...] = cls.VARIABLES
    root = etree.Element("fmiModelDescription", {
        "fmiVersion": "3.0",
        "modelName": cls.__name__,
        "instantiationToken": token,
        "description": _description(cls, "pythonfmu3"),
        "author": "quadcosim",
        "version": __version__,
        "license": "MIT",
        "generationTool": f"quadcosim {__version__} (pythonfmu3 {pythonfmu3.__version__} runtime)",
        "variableNamingConvention": "structured",
    })
    etree.SubElement(root, "CoSimulation", {
        "modelIdentifier": cls.__name__,
        "needsExecutionTool": "false",  # as for FMI 2.0 (docs/interop.md)
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUState": "true",  # Block._get_fmu_state (fmus/fmi/slave.py)
        "canSerializeFMUState": "true",
        "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false",
        "providesPerElementDependencies": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "maxOutputDerivativeOrder": "0",
        "providesIntermediateUpdate": "false",
        "mightReturnEarlyFromDoStep": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false",
        "hasEventMode": "false",  # the controllers sample inside doStep, as in FMI 2.0 (docs/interop.md)
        "providesEvaluateDiscreteStates": "false",
    })
    units = etree.SubElement(root, "UnitDefinitions")
    for name in sorted({v.unit for v in variables if v.type == "Real"} | {"s"}):
        unit = etree.SubElement(units, "Unit", {"name": name})
        etree.SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
    _type_definitions(root, variables, 3)
    categories = etree.SubElement(root, "LogCategories")
    for name, text in _LOG_CATEGORIES.items():
        etree.SubElement(categories, "Category", {"name": name, "description": text.replace("fmi2", "fmi3")})
    ex = cls.DEFAULT_EXPERIMENT
    etree.SubElement(root, "DefaultExperiment", {
        "startTime": repr(ex.start_time), "stopTime": repr(ex.stop_time), "stepSize": repr(ex.step_size)})

    model_variables = etree.SubElement(root, "ModelVariables")
    etree.SubElement(model_variables, "Float64", {
        "name": TIME, "valueReference": str(time_reference(cls)), "description": "simulation time",
        "causality": "independent", "variability": "continuous", "unit": "s"})
    for vr, v in enumerate(variables):
        attrs = _variable_attributes(vr, v)
        if v.type == "Real":
            attrs["unit"] = v.unit
        if v.type == "Enumeration":
            attrs["declaredType"] = v.declared_type
        if v.min is not None:
            attrs["min"] = _fmt(v.min, v.type)
        if v.max is not None:
            attrs["max"] = _fmt(v.max, v.type)
        if v.causality != "output":
            attrs["start"] = _fmt(v.start, v.type)
        etree.SubElement(model_variables, FMI3_TYPE[v.type], attrs)

    structure = etree.SubElement(root, "ModelStructure")
    vr_of = {v.name: i for i, v in enumerate(variables)}
    outputs = [v for v in variables if v.causality == "output"]
    parameters = [vr_of[v.name] for v in variables if v.causality == "parameter"]
    for v in outputs:
        deps = sorted(vr_of[name] for name in v.depends_on)
        etree.SubElement(structure, "Output", {"valueReference": str(vr_of[v.name]),
                                               "dependencies": " ".join(map(str, deps))})
    for v in outputs:  # during initialization the outputs also depend on the parameters
        deps = sorted(set(vr_of[name] for name in v.depends_on) | set(parameters))
        etree.SubElement(structure, "InitialUnknown", {"valueReference": str(vr_of[v.name]),
                                                       "dependencies": " ".join(map(str, deps))})
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def check_declarations(cls: type, fmi_version: int = 2) -> None:
    """Refuse inconsistent declarations early (unknown dependency names, duplicate names; for FMI 3.0 a variable
    named like the independent variable, and Block methods overridden where fmi3.py takes Block's own)."""
    names = [v.name for v in cls.VARIABLES]
    if fmi_version == 3:
        from .fmi3 import TIME, Fmi3Block

        if TIME in names:
            raise ValueError(f"{cls.__name__}: a variable may not be named {TIME!r} (FMI 3.0's independent variable)")
        for alias in ("get_float64", "set_float64", "get_int32", "set_int32", "get_int64", "set_int64"):
            original = getattr(Fmi3Block, alias)
            if getattr(cls, original.__name__) is not original:
                raise ValueError(f"{cls.__name__} overrides {original.__name__}, which its FMI 3.0 FMU would not "
                                 f"call ({alias} is Block's own)")
    duplicates = {n for n in names if names.count(n) > 1}
    if duplicates:
        raise ValueError(f"{cls.__name__}: duplicate variable names {sorted(duplicates)}")
    _enumeration_types(cls.VARIABLES)  # one set of items per declared type
    inputs = {v.name for v in cls.VARIABLES if v.causality == "input"}
    for v in cls.VARIABLES:
        unknown = set(v.depends_on) - inputs
        if unknown:
            raise ValueError(f"{cls.__name__}.{v.name}: depends on {sorted(unknown)}, which are not inputs")


# ---- documentation -------------------------------------------------------------------------------
def interface_rows(cls: type) -> list[tuple[str, str, str, str, str, str]]:
    """(name, causality, type, unit, start, description) of every variable, value-reference order."""
    rows = []
    for v in cls.VARIABLES:
        start = "" if v.causality == "output" else _fmt(v.start, v.type)
        if v.type == "Enumeration":  # the item's name, as tools show it
            start = v.item_name(int(v.start))
        unit = v.unit if v.type == "Real" else "-"
        rows.append((v.name, v.causality, v.type, unit, start, v.description))
    return rows


def documentation_html(cls: type) -> bytes:
    rows = "\n".join(
        "<tr>" + "".join(f"<td>{html.escape(cell)}</td>" for cell in row) + "</tr>" for row in interface_rows(cls))
    doc = html.escape((cls.__doc__ or "").strip())
    return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{cls.__name__}</title></head><body>\n"
            f"<h1>{cls.__name__}</h1>\n<pre>{doc}</pre>\n"
            "<table border=\"1\"><tr><th>name</th><th>causality</th><th>type</th><th>unit</th><th>start</th>"
            f"<th>description</th></tr>\n{rows}\n</table>\n"
            "<p>Runtime: pythonfmu, started by the FMU's own binary: the machine needs the CPython shared library "
            f"recorded in resources/{RUNTIME_RECORD}, or <code>QUADCOSIM_LIBPYTHON</code> naming another "
            "(a Python host's own interpreter is used as it is).</p>\n"
            "<p>Licences: <a href=\"licenses/license.txt\">licenses/license.txt</a> (MIT).</p>\n"
            "</body></html>\n").encode("utf-8")


# ---- the launcher -------------------------------------------------------------------------------
class BuildError(OSError):
    """The machine lacks what the build needs (a C compiler); the CLI prints the message."""

    def __init__(self, message: str) -> None:
        super().__init__(errno.ENOENT, message)


def c_compiler() -> list[str]:
    """The C compiler command: $CC, else cc, else gcc. Raises BuildError if there is none."""
    if os.environ.get("CC"):
        return shlex.split(os.environ["CC"])
    for name in ("cc", "gcc"):
        found = shutil.which(name)
        if found:
            return [found]
    raise BuildError("quadcosim build compiles the FMUs' launcher (fmus/fmi/launcher/launcher.c) and needs a C "
                     "compiler: none found (no cc or gcc on PATH, no $CC). Install one (Debian/Ubuntu: "
                     "apt-get install gcc; Fedora: dnf install gcc) or set CC")


@functools.lru_cache(maxsize=8)
def _compile_launcher(compiler: tuple[str, ...], sources: tuple[tuple[str, bytes], ...]) -> bytes:
    """Compile `sources` ((file name, bytes): the C files, then the headers they include) into a shared library.
    Raises BuildError when the compiler cannot run or fails (a warning is a failure: -Werror)."""
    with tempfile.TemporaryDirectory(prefix="quadcosim-launcher-") as tmp:
        for file_name, data in sources:
            (Path(tmp) / file_name).write_bytes(data)
        c_files = [file_name for file_name, _ in sources if file_name.endswith(".c")]
        command = [*compiler, *LAUNCHER_FLAGS, "-I.", "-o", "launcher.so", *c_files, "-ldl", "-lpthread"]
        try:
            done = subprocess.run(command, cwd=tmp, capture_output=True, text=True, timeout=300)
        except OSError as error:
            raise BuildError(f"cannot run the C compiler {compiler[0]!r} to build the FMUs' launcher: "
                             f"{error.strerror or error}") from None
        if done.returncode != 0:
            raise BuildError(f"the C compiler failed on the FMUs' launcher ({shlex.join(command)}):\n"
                             f"{done.stderr.strip()[-3000:]}")
        return (Path(tmp) / "launcher.so").read_bytes()


def launcher_sources(fmi_version: int = 2) -> tuple[tuple[str, bytes], ...]:
    """The launcher of an FMI version: its C file, the shared layer and the FMI headers, as (file name, bytes).
    Raises BuildError when the installed fmpy lacks the FMI headers."""
    missing = [h for h in FMI_HEADER_FILES[fmi_version] if not (FMI_HEADERS / h).is_file()]
    if missing:
        raise BuildError(f"the FMI {fmi_version}.0 headers the launcher includes are not in the installed fmpy "
                         f"({FMI_HEADERS}: no {', '.join(missing)}): install fmpy >= 0.3.20")
    names = (LAUNCHER_MAIN[fmi_version], *LAUNCHER_SHARED)
    return (*((n, (LAUNCHER_DIR / n).read_bytes()) for n in names),
            *((h, (FMI_HEADERS / h).read_bytes()) for h in FMI_HEADER_FILES[fmi_version]))


def launcher_binary(fmi_version: int = 2) -> bytes:
    """The launcher of an FMI version compiled for this machine (linux64 / x86_64-linux): the same sources and
    compiler give the same bytes. Raises BuildError without a working C compiler or the FMI headers."""
    return _compile_launcher(tuple(c_compiler()), launcher_sources(fmi_version))


def libpython_path() -> Path | None:
    """The shared library of the Python running the build, or None (a Python built without one)."""
    soname = sysconfig.get_config_var("INSTSONAME")
    if not soname or not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    directories = [sysconfig.get_config_var(k) for k in ("LIBDIR", "LIBPL")]
    multiarch = sysconfig.get_config_var("MULTIARCH")
    if multiarch and directories[0]:
        directories.insert(1, os.path.join(directories[0], multiarch))
    for directory in directories:
        if directory and (Path(directory) / soname).is_file():
            return Path(directory) / soname
    return None


def runtime_record() -> bytes:
    """resources/python_runtime.txt: the libpython the launcher loads in a host without Python."""
    version = sysconfig.get_config_var("VERSION") or f"{sys.version_info[0]}.{sys.version_info[1]}"
    library = libpython_path()
    soname = sysconfig.get_config_var("INSTSONAME") or f"libpython{version}.so.1.0"
    if library is None:
        log.warning("this Python (%s) has no shared library: the FMUs will run in Python hosts, but a C/C++ host "
                    "needs QUADCOSIM_LIBPYTHON naming a CPython %s libpython (or %s on the library path)",
                    sys.executable, version, soname)
    return ("# The Python runtime this FMU was built with, read by its linux64 binary (the quadcosim launcher)\n"
            "# in a host without Python; QUADCOSIM_LIBPYTHON overrides libpython.\n"
            f"python_version={version}\n"
            f"libpython={library or ''}\n"
            f"libpython_soname={soname}\n"
            f"python_home={sys.base_prefix}\n").encode()


# ---- packaging -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class FmiRuntime:
    """What distinguishes an FMI version's FMUs: the pythonfmu runtime, its binaries' folder, the binding."""

    version: int
    package: Any  # the pythonfmu module bundled into resources/
    platform: str  # binaries/<platform>/ of the launcher, as the FMI version names linux64
    native_platform: str  # pythonfmu's own folder for the same binary
    binding: str  # fmus.fmi.fmi2 or fmus.fmi.fmi3
    bundle_prefix: str  # of the content-addressed package name
    #: the licence files (fmus/fmi/licenses/<name>.txt) of the runtime: its own, then those it derives from
    notices: tuple[str, ...]


RUNTIMES = {
    2: FmiRuntime(2, pythonfmu, "linux64", "linux64", "fmus.fmi.fmi2", "qcfmu_", ("pythonfmu",)),
    # pythonfmu3 is a fork of pythonfmu: pythonfmu's notice applies to it as well
    3: FmiRuntime(3, pythonfmu3, "x86_64-linux", "x86_64-linux", "fmus.fmi.fmi3", "qcfmu3_",
                  ("pythonfmu3", "pythonfmu")),
}


def licence_files(runtime: FmiRuntime) -> dict[str, bytes]:
    """documentation/licenses/ of an FMU of `runtime`: license.txt (FMI's entry point: quadcosim's MIT licence
    and what else the FMU contains) and the runtime's licence texts, from fmus/fmi/licenses/."""
    package = runtime.package.__name__
    version = runtime.package.__version__
    lines = [f"Licences of this FMU, built by quadcosim {__version__}.", "",
             "Its model code (resources/qcfmu*/, the entry module), modelDescription.xml, documentation/ and its "
             f"binary binaries/{runtime.platform}/<model>.so (the quadcosim launcher) are quadcosim's, under the MIT "
             "licence below.", "",
             f"It also contains the runtime of {package} {version} (resources/{package}/ and "
             f"binaries/{runtime.platform}/{PYTHONFMU_LIBRARY}), under the MIT licence in {package}.txt."]
    for derived_from in runtime.notices[1:]:
        lines.append(f"{package} derives from {derived_from}, whose MIT licence is in {derived_from}.txt.")
    entry = "\n".join(lines).encode() + b"\n\n" + b"-" * 78 + b"\n" + (LICENSE_DIR / "quadcosim.txt").read_bytes()
    files = {"documentation/licenses/license.txt": entry}
    for name in runtime.notices:
        files[f"documentation/licenses/{name}.txt"] = (LICENSE_DIR / f"{name}.txt").read_bytes()
    return files


def _pythonfmu_runtime(runtime: FmiRuntime) -> dict[str, bytes]:
    """pythonfmu's Python package (bundled as pythonfmu's own builder does), its library and the launcher.

    Only the Linux x86_64 binary is shipped: the launcher is the FMU's binary and pythonfmu's library sits
    beside it. pythonfmu's win64 / x86_64-windows DLL is left out: it has none of the launcher's fixes (the
    FMU-state checks, the exit-time fault, a host without Python), was never tested here, and the model
    description's capabilities (canGetAndSetFMUstate, ...) must be true of every binary an FMU ships.
    """
    here = Path(runtime.package.__file__).parent
    files = {f"resources/{here.name}/{f.name}": f.read_bytes() for f in sorted(here.glob("*.py"))}
    library = here / "resources" / "binaries" / runtime.native_platform / PYTHONFMU_LIBRARY
    files[f"binaries/{runtime.platform}/{PYTHONFMU_LIBRARY}"] = library.read_bytes()
    files[f"binaries/{runtime.platform}/{{model}}.so"] = launcher_binary(runtime.version)
    files[f"resources/{RUNTIME_RECORD}"] = runtime_record()
    return files


def _entry_module(runtime: FmiRuntime, name: str, bundle: str, module: str) -> bytes:
    """The module slavemodule.txt names: the block class put together with its FMI binding.

    pythonfmu 0.7 finds the class among the names the module defines (it re-executes the file on every
    instantiation and then releases the module's dict once too often: compensated each time); pythonfmu3 by
    a `class <name>(... Fmi3Slave ...):` line. Modules are imported, not names, so that the only class the
    module defines is the FMU's."""
    block_module = ".".join([bundle] + module.split(".")[1:])
    doc = f"The FMI {runtime.version}.0 FMU of {name}."
    if runtime.version == 2:
        return ("# Entry module named by slavemodule.txt (pythonfmu 0.7).\n"
                f"from {bundle}.fmi import fmi2 as _fmi2\n"
                f"from {bundle}.fmi.slave import compensate_pythonfmu_decref\n"
                f"import {block_module} as _block\n\n\n"
                f"class {name}(_block.{name}, _fmi2.Fmi2Block):\n"
                f"    \"\"\"{doc}\"\"\"\n\n\n"
                "compensate_pythonfmu_decref(globals(), locals())\n").encode()
    return ("# Entry module named by slavemodule.txt (pythonfmu3).\n"
            "import pythonfmu3 as _pythonfmu3\n"
            f"from {bundle}.fmi import fmi3 as _fmi3\n"
            f"import {block_module} as _block\n\n\n"
            f"class {name}(_fmi3.Fmi3Block, _block.{name}, _pythonfmu3.Fmi3Slave):\n"
            f"    \"\"\"{doc}\"\"\"\n").encode()


#: the machines `quadcosim build` makes FMUs on: their binaries are for the machine's platform (the launcher
#: compiled here) and pythonfmu ships its library for Linux x86_64 only (besides the untested Windows DLL)
BUILD_PLATFORMS = {("Linux", "x86_64")}


def check_build_platform() -> None:
    """Raise BuildError, in one sentence, on a machine where `quadcosim build` cannot make working FMUs."""
    system, machine = platform.system(), platform.machine()
    if (system, "x86_64" if machine.lower() in ("x86_64", "amd64") else machine) not in BUILD_PLATFORMS:
        raise BuildError(f"quadcosim build makes FMUs on Linux x86_64 only (their binaries are pythonfmu's Linux "
                         f"x86_64 library and the launcher compiled on the machine), and this is {system} "
                         f"{machine}")


def fmu_contents(name: str, fmi_version: int = 2, compiled: bool | None = None) -> dict[str, bytes]:
    """Archive name -> bytes of the FMU of block `name` for FMI 2.0 or 3.0; with `compiled` (default: unless
    QUADCOSIM_COMPILED=0) its compiled modules next to their .py (fmus/fmi/law_compiler.py).

    Raises: BuildError on a machine other than Linux x86_64 or without a C compiler; ValueError for
    inconsistent declarations; KeyError for an unknown block."""
    check_build_platform()
    cls = block_class(name)
    modules = sorted(set(import_closure(BLOCKS[name])) | set(import_closure(RUNTIMES[fmi_version].binding)))
    return block_fmu_contents(cls, BLOCKS[name], package_sources(modules), fmi_version, modules, compiled)


def package_sources(modules: list[str]) -> dict[str, tuple[bytes, bool]]:
    """Module of the `fmus` package -> (its source, whether it is a package's __init__.py)."""
    return {m: (_module_path(m).read_bytes(), _module_path(m).name == "__init__.py") for m in modules}


def block_fmu_contents(cls: type, module: str, sources: dict[str, tuple[bytes, bool]], fmi_version: int,
                       compilable: list[str], compiled: bool | None = None) -> dict[str, bytes]:
    """Archive name -> bytes of the FMU of block class `cls`, defined in `module`, with `sources` (module of the
    `fmus` package, or a name under it, -> (source, is a package)) bundled under a content-addressed package
    name; `compilable` the modules whose compiled twins it may carry, `compiled` as for `fmu_contents`.

    Raises: BuildError without a C compiler; ValueError for inconsistent declarations."""
    runtime = RUNTIMES[fmi_version]
    check_declarations(cls, fmi_version)
    name = cls.__name__
    pure = _contents(name, runtime, cls, sources, {}, module)
    # the GUID is the pure-Python FMU's: a compiled FMU is the same model, and a state saved by one restores
    # into the other (the launcher checks the GUID)
    content_hash = hashlib.sha256()
    for arc in sorted(pure):
        content_hash.update(arc.encode() + b"\0" + pure[arc] + b"\0")
    guid = "{" + str(uuid.uuid5(_GUID_NAMESPACE, content_hash.hexdigest())) + "}"
    binaries = law_compiler.compiled_files(compilable, compiled)  # module -> its compiled module's bytes
    files = _contents(name, runtime, cls, sources, binaries, module) if binaries else pure
    files["modelDescription.xml"] = (model_description(cls, guid) if fmi_version == 2
                                     else model_description3(cls, guid))
    return files


def _contents(name: str, runtime: FmiRuntime, cls: type, sources: dict[str, tuple[bytes, bool]],
              binaries: dict[str, bytes], module: str) -> dict[str, bytes]:
    """The FMU's files but the model description: the modules (and their compiled twins) under a package name
    derived from their content, the entry module, pythonfmu's runtime and the documentation."""
    packages = set()
    for m in sources:  # every enclosing package needs an __init__.py
        parts = m.split(".")
        for i in range(1, len(parts)):
            packages.add(".".join(parts[:i]))
    digest = hashlib.sha256()
    for m in sorted(sources):
        digest.update(m.encode() + b"\0" + sources[m][0] + b"\0")
    for m in sorted(binaries):
        digest.update(m.encode() + b"\0" + binaries[m] + b"\0")
    tag = digest.hexdigest()[:12]
    bundle = f"{runtime.bundle_prefix}{tag}"  # content-addressed package name: no clash with other builds in one process

    def arcname(module: str, is_package: bool) -> str:
        rel = "/".join([bundle] + module.split(".")[1:])
        return f"resources/{rel}/__init__.py" if is_package else f"resources/{rel}.py"

    files: dict[str, bytes] = {}
    for pkg in packages:
        files[arcname(pkg, True)] = b"# bundled by quadcosim build\n"
    if binaries:  # the package's own __init__ puts the compiled modules first (fmus/fmi/compiled_modules.py)
        files[arcname(PACKAGE_NAME, True)] = law_compiler.BUNDLE_INIT
    for m, (src, is_package) in sources.items():
        files[arcname(m, is_package)] = src
    for m, binary in binaries.items():
        files[arcname(m, False)[: -len(".py")] + law_compiler.SUFFIX] = binary
    entry = f"quadcosim_{name}_{tag}"
    files[f"resources/{entry}.py"] = _entry_module(runtime, name, bundle, module)
    files["resources/slavemodule.txt"] = entry.encode()
    for arc, data in _pythonfmu_runtime(runtime).items():
        files[arc.replace("{model}", name)] = data
    files["documentation/index.html"] = documentation_html(cls)
    files.update(licence_files(runtime))
    return files


def build_fmu(name: str, out_dir: Path, fmi_version: int = 2, compiled: bool | None = None) -> Path:
    """Build block `name` into out_dir/<name>.fmu (FMI 2.0 or 3.0) and return the path; `compiled` as for
    `fmu_contents`."""
    return write_zip(Path(out_dir) / f"{name}.fmu", fmu_contents(name, fmi_version, compiled))


def build_all(out_dir: Path, names: list[str] | None = None, fmi_version: int = 2,
              compiled: bool | None = None) -> list[Path]:
    """Build every registered block (or `names`) into out_dir for one FMI version; `compiled` as for
    `fmu_contents`. Returns the FMUs' paths.

    Raises: BuildError on a machine other than Linux x86_64 or without a C compiler (the CLI prints it)."""
    check_build_platform()
    importlib.invalidate_caches()
    return [build_fmu(name, out_dir, fmi_version, compiled) for name in (names or list(BLOCKS))]
