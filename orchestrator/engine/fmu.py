"""FMUs as the orchestrator sees them: a safely extracted archive, its model description, and instances.

`FmuModel` is the static view (variables, units, declared output dependencies); `FmuInstance` wraps
an fmpy FMU2Slave or FMU3Slave and exposes the raw FMI functions for the step loop, with a logger that keeps
the FMU's last messages so that a failure can be reported with its cause.

FMI 3.0 co-simulation FMUs are run as FMI 2.0 ones are: the step loop calls getReal/setReal/doStep-shaped
functions, which for an FMI 3.0 FMU call fmi3GetFloat64/fmi3SetFloat64/fmi3DoStep (with their extra
arguments). The rest of the master sees FMI 2.0 type names: Float64 is Real, Int32 is Integer. What the master
does not carry (clocks, arrays, model exchange or scheduled execution only, the other FMI 3.0 types) is
refused with a message naming it (`FmuModel.load`, and `System` for a variable of another type).

An instance may run isolated (engine/isolation.py): fmpy then loads the proxy FMU binary instead of the FMU's
own, which forwards every call to a child process; `fail` turns the child's crash or hang into an
FmuCrashError or FmuTimeoutError.
"""

from __future__ import annotations

import ctypes
import logging
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import fmpy
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2LastSuccessfulTime,
    fmi2Terminated,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2StepFinishedTYPE,
)
from fmpy.fmi1 import _FMU
from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback
from fmpy.model_description import ModelDescription, read_model_description

from ..errors import FmuError, FmuProcessError, SspError, did_you_mean
from ..ssp.model import BASE_UNITS
from ..ssp.reader import exists
from ..ssp.safety import parse_xml, safe_extract
from .isolation import Isolation, child_pid, fault_of, prefetch, prepare, runs_python

STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}
WARNING = 1  # the least status of a message that can explain a failure
#: the FMUs' own messages (FMI logger) go to this logger, at the level of their status
fmu_log = logging.getLogger("orchestrator.fmu")
log = logging.getLogger(__name__)
_LEVEL = {0: logging.DEBUG, 1: logging.WARNING, 2: logging.WARNING, 3: logging.ERROR, 4: logging.CRITICAL,
          5: logging.INFO}


#: how each FMI 2.0 type travels: Real as fmi2Real (double), Integer and Enumeration as fmi2Integer (int),
#: Boolean as fmi2Boolean (int), String as fmi2String
BINARY_TYPE = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean", "String": "String"}
#: the FMI 3.0 types the master carries, and the FMI 2.0 name the rest of the master knows them by (an FMI 3.0
#: Enumeration travels as fmi3Int64, converted from and to the master's int buffers: `FmuInstance._bind_fmi3`)
FMI3_TYPES = {"Float64": "Real", "Int32": "Integer", "Enumeration": "Enumeration", "Boolean": "Boolean",
              "String": "String"}
SUPPORTED_FMI3 = "Float64, Int32, Enumeration, Boolean and String"
#: the FMI 3.0 function behind each FMI 2.0 name the master uses (in messages about an FMI 3.0 FMU)
FMI3_CALLS = {"fmi2GetReal": "fmi3GetFloat64", "fmi2SetReal": "fmi3SetFloat64", "fmi2GetInteger": "fmi3GetInt32",
              "fmi2SetInteger": "fmi3SetInt32", "fmi2GetBoolean": "fmi3GetBoolean", "fmi2SetBoolean": "fmi3SetBoolean",
              "fmi2GetString": "fmi3GetString", "fmi2SetString": "fmi3SetString", "fmi2DoStep": "fmi3DoStep",
              "fmi2Reset": "fmi3Reset"}


@dataclass(frozen=True)
class FmuVariable:
    name: str
    vr: int
    type: str  # Real, Integer, Boolean, String, Enumeration
    causality: str
    variability: str
    unit: str | None
    start: str | None
    description: str
    #: an Enumeration's items, name -> value (None for other types)
    items: tuple[tuple[str, int], ...] | None = None
    declared_type: str | None = None
    #: the type as the FMU declares it (FMI 3.0: Float64, Int32, ..., where `type` says Real, Integer, ...)
    fmi_type: str | None = None
    #: the master can carry this variable's values (every FMI 2.0 type; FMI 3.0: Float64, Int32, Boolean, String)
    supported: bool = True

    def unsupported_reason(self) -> str:
        return (f"{self.name} is an FMI 3.0 {self.fmi_type}, which our master does not carry "
                f"(it carries {SUPPORTED_FMI3})")

    def enumeration_value(self, value: object) -> int:
        """An Enumeration's value from an item name (also in another case, if only one item has it) or number.

        Raises: ValueError naming the items (and the nearest name)."""
        assert self.items is not None
        names = dict(self.items)
        if isinstance(value, str):
            text = value.strip()
            folded = [v for n, v in self.items if n.lower() == text.lower()]
            if text in names or len(folded) == 1:
                return names[text] if text in names else folded[0]
        try:
            number = int(value)  # type: ignore[call-overload]
        except (TypeError, ValueError):
            number = None
        if number is None or number not in names.values() or isinstance(value, float) and value != number:
            listed = ", ".join(f"{n} = {v}" for n, v in self.items)
            hint = did_you_mean(value.strip(), list(names)) if isinstance(value, str) else ""
            raise ValueError(f"{value!r} is not an item of {self.declared_type or 'the enumeration'} ({listed}){hint}")
        return number

    def enumeration_name(self, value: object) -> str:
        """The name of the Enumeration's item given by its name or number. Raises: ValueError as
        enumeration_value."""
        number = self.enumeration_value(value)
        return next(n for n, v in self.items or () if v == number)


class FmuModel:
    """A safely extracted FMU with its parsed model description."""

    def __init__(self, path: Path, unzip_dir: Path, md: ModelDescription) -> None:
        self.path = Path(path)
        self.unzip_dir = Path(unzip_dir)
        self.md = md
        self.name = md.modelName
        self.identifier = md.coSimulation.modelIdentifier if md.coSimulation else None
        #: set when an instance returned fmi2Fatal: FMI 2.0 then forbids every call to any instance of the FMU
        self.fatal = False
        self.fmi_version = 3 if md.fmiVersion.startswith("3.") else 2
        self.variables: dict[str, FmuVariable] = {}
        self.unit_exponents: dict[str, tuple[int, ...]] = {}
        for v in md.modelVariables:
            if v.causality == "independent":  # FMI 3.0's time: the master's own clock
                continue
            unit = v.unit if v.unit is not None else (v.declaredType.unit if v.declaredType is not None else None)
            items = None
            if v.type == "Enumeration" and v.declaredType is not None:  # FMI 2.0 SimpleType, FMI 3.0 EnumerationType
                items = tuple((i.name, int(i.value)) for i in v.declaredType.items)
            kind = FMI3_TYPES.get(v.type, v.type) if self.fmi_version == 3 else v.type
            # the master's Integer values are 32-bit: an FMI 3.0 (Int64) Enumeration must fit
            fits = v.type != "Enumeration" or all(-2**31 <= value < 2**31 for _, value in items or ())
            self.variables[v.name] = FmuVariable(v.name, v.valueReference, kind, v.causality, v.variability,
                                                 unit, v.start, v.description or "", items,
                                                 v.declaredType.name if v.declaredType is not None else None,
                                                 v.type, self.fmi_version == 2 or (v.type in FMI3_TYPES and fits))
        for u in md.unitDefinitions:
            b = u.baseUnit
            if b is not None:
                self.unit_exponents[u.name] = tuple(int(getattr(b, k, 0) or 0) for k in BASE_UNITS)
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        #: output name -> the inputs it depends on directly (absent attribute: all inputs, as FMI says)
        self.output_dependencies: dict[str, tuple[str, ...]] = {}
        declared = {u.variable.name: u.dependencies for u in md.outputs}
        for v in md.modelVariables:
            if v.causality == "output":
                deps = declared.get(v.name)
                if deps is None:
                    self.output_dependencies[v.name] = tuple(inputs)
                else:
                    self.output_dependencies[v.name] = tuple(d.name for d in deps if d.causality == "input")

    @classmethod
    def load(cls, path: Path, work_dir: Path) -> "FmuModel":
        """Extract `path` into work_dir (refusing unsafe archives) and read its model description."""
        path = Path(path)
        if not exists(path):
            raise SspError("FMU not found (run `quadcosim build` to create the project's FMUs)", file=path)
        unzip_dir = safe_extract(path, work_dir)
        md_file = unzip_dir / "modelDescription.xml"
        if not md_file.exists():
            raise SspError("the FMU has no modelDescription.xml", file=path)
        parse_xml(md_file, name=f"{path}!/modelDescription.xml")  # refuses DTDs/entities before fmpy reads it
        try:
            md = read_model_description(str(unzip_dir), validate=True)
        except Exception as error:  # fmpy raises plain Exceptions with the validation messages
            raise SspError(f"invalid modelDescription.xml: {error}", file=path) from None
        if md.fmiVersion not in ("2.0", "3.0"):
            raise SspError(f"FMI {md.fmiVersion} FMUs are not supported (FMI 2.0 and 3.0 co-simulation)", file=path)
        if md.coSimulation is None:
            others = [kind for kind, interface in (("model exchange", md.modelExchange),
                                                   ("scheduled execution", getattr(md, "scheduledExecution", None)))
                      if interface is not None]
            only = f" (it has {' and '.join(others)} only, which our master does not run)" if others else ""
            raise SspError(f"the FMU does not support co-simulation{only}", file=path)
        if md.fmiVersion == "3.0":
            _refuse_fmi3_features(md, path)
        return cls(path, unzip_dir, md)

    def validation_problems(self) -> list[str]:
        """fmpy's full validation (XSD, ModelStructure, start values, units) of the extracted FMU."""
        from fmpy.validation import validate_fmu

        problems = [f"{self.path}: {p}" for p in validate_fmu(str(self.unzip_dir))]
        platform = fmpy.platform_tuple if self.fmi_version == 3 else fmpy.platform  # x86_64-linux / linux64
        binary = self.binary
        if self.identifier and not binary.is_file():
            problems.append(f"{self.path}: no binary for this platform ({platform}): "
                            f"binaries/{platform}/{binary.name} is missing, so it cannot run here")
        return problems

    @property
    def binary(self) -> Path:
        """The FMU's shared library for this platform (binaries/linux64/ or, FMI 3.0, binaries/x86_64-linux/)."""
        platform = fmpy.platform_tuple if self.fmi_version == 3 else fmpy.platform
        return self.unzip_dir / "binaries" / platform / f"{self.identifier}{fmpy.sharedLibraryExtension}"

    def unit_dimension(self, unit: str | None) -> tuple[int, ...] | None:
        return None if unit is None else self.unit_exponents.get(unit)

    @property
    def can_save_state(self) -> bool:
        """The FMU declares canGetAndSetFMUstate and canSerializeFMUstate: its state can be saved to a file and
        restored (fmi2GetFMUstate + fmi2SerializeFMUstate, or their FMI 3.0 twins)."""
        cs = self.md.coSimulation
        return bool(cs is not None and cs.canGetAndSetFMUstate and cs.canSerializeFMUstate)


def _refuse_fmi3_features(md: ModelDescription, path: Path) -> None:
    """Raise SspError naming the FMI 3.0 features of `md` that our master does not support: clocks (and so
    clocked variables), arrays, a co-simulation interface that needs event mode."""
    def listed(names: list[str]) -> str:
        return ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")

    clocks = [v.name for v in md.modelVariables if v.type == "Clock" or v.clocks]
    if clocks:
        raise SspError(f"FMI 3.0 clocks are not supported by our master (clocks and clocked variables: "
                       f"{listed(clocks)}): it runs co-simulation without event mode", file=path)
    arrays = [v.name for v in md.modelVariables if v.dimensions]
    if arrays:
        raise SspError(f"FMI 3.0 arrays are not supported by our master (array variables: {listed(arrays)})",
                       file=path)
    structural = [v.name for v in md.modelVariables if v.causality == "structuralParameter"]
    if structural:
        raise SspError(f"FMI 3.0 structural parameters are not supported by our master ({listed(structural)})",
                       file=path)


def _by_type(integer_call, enumeration_call, enumerations: frozenset[int]):
    """An FMI 3.0 FMU's get/set call for the master's Integer values: fmi3Get/SetInt32 for Int32 variables,
    fmi3Get/SetInt64 for the value references in `enumerations` (one at a time when a list mixes both)."""
    def call(c, vrs, n, buf):
        refs = (ctypes.c_uint * n).from_address(vrs if isinstance(vrs, int) else ctypes.addressof(vrs))
        kinds = {vr in enumerations for vr in refs}
        if not kinds or kinds == {False}:
            return integer_call(c, vrs, n, buf)
        if kinds == {True}:
            return enumeration_call(c, vrs, n, buf)
        values = (ctypes.c_int * n).from_address(buf if isinstance(buf, int) else ctypes.addressof(buf))
        status = 0
        for i, vr in enumerate(refs):
            one, value = (ctypes.c_uint * 1)(vr), (ctypes.c_int * 1)(values[i])
            status = max(status, (enumeration_call if vr in enumerations else integer_call)(c, one, 1, value))
            values[i] = value[0]
        return status

    return call


class _FMU3SlaveOf(FMU3Slave):
    """fmpy's FMU3Slave on a given shared library (fmpy's own always loads the FMU's binary): the proxy FMU
    binary of an isolated FMU."""

    def __init__(self, library: Path, instanceName: str, **kwargs) -> None:
        _FMU.__init__(self, libraryPath=str(library), instanceName=instanceName, **kwargs)


class FmuInstance:
    """One instance of an FMU, driven through fmpy with the raw FMI functions for the hot path.

    With `isolation`, the FMU runs in a child process (engine/isolation.py): fmpy loads the proxy FMU binary in
    place of the FMU's, and everything else is as in this process, except that a crash or a hang of the FMU
    ends its call with an FmuCrashError or FmuTimeoutError instead of ending this process."""

    def __init__(self, model: FmuModel, instance_name: str, max_messages: int = 50,
                 isolation: Isolation | None = None) -> None:
        self.model = model
        self.name = instance_name
        self.isolation = isolation
        self._proxy: Path | None = None  # the proxy FMU binary fmpy loaded (isolated), else None
        self.messages: deque[tuple[int, str]] = deque(maxlen=max_messages)
        self.worst_status = 0  # the worst status a call returned: after Error/Fatal FMI 2.0 limits what may follow

        def log(env, inst, status, category, message):  # FMI logger callback
            text = message.decode("utf-8", "replace") if message else ""
            self.messages.append((status, text))
            level = _LEVEL.get(status, logging.ERROR)
            if fmu_log.isEnabledFor(level):
                kind = category.decode("utf-8", "replace") if category else ""
                fmu_log.log(level, "%s [%s] %s: %s", instance_name, kind, STATUS.get(status, status), text,
                            extra={"component": instance_name, "category": kind})

        self._setup: tuple[float, float | None] = (0.0, None)  # FMI 3.0: given to fmi3EnterInitializationMode
        try:
            if isolation is not None:
                if not model.binary.is_file():  # fmpy's own words, as in this process
                    raise FmuError(f"cannot instantiate {model.path.name}: Cannot find shared library {model.binary}.",
                                   component=instance_name)
                self._proxy = prepare(isolation, model.binary)
        except FmuError as error:
            raise FmuError(error.message, component=instance_name) from None
        try:
            if model.fmi_version == 3:
                self._log3 = fmi3LogMessageCallback(lambda env, status, category, message:
                                                    log(env, None, status, category, message))
                if self._proxy is not None:
                    self.fmu = _FMU3SlaveOf(self._proxy, guid=model.md.guid, unzipDirectory=str(model.unzip_dir),
                                            modelIdentifier=model.identifier, instanceName=instance_name)
                else:
                    self.fmu = FMU3Slave(guid=model.md.guid, unzipDirectory=str(model.unzip_dir),
                                         modelIdentifier=model.identifier, instanceName=instance_name)
                self.fmu.instantiate(loggingOn=True, eventModeUsed=False, earlyReturnAllowed=False,
                                     logMessage=self._log3)
            else:
                self._callbacks = fmi2CallbackFunctions()
                self._callbacks.logger = fmi2CallbackLoggerTYPE(log)
                self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
                self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
                self._callbacks.stepFinished = fmi2StepFinishedTYPE()
                self._callbacks.componentEnvironment = None
                self.fmu = FMU2Slave(guid=model.md.guid, unzipDirectory=str(model.unzip_dir),
                                     modelIdentifier=model.identifier, instanceName=instance_name,
                                     libraryPath=None if self._proxy is None else str(self._proxy))
                self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)  # error messages need it (cppfmu)
        except Exception as error:
            crash = self.process_fault(None, instantiating=True)
            if crash is not None:
                raise crash from None
            raise FmuError(f"cannot instantiate {model.path.name}: {error}{self.last_messages()}",
                                  component=instance_name) from None
        self.c = self.fmu.component
        # getReal/setReal/doStep, the step loop's calls: every pointer a void* (ctypes converts integer
        # addresses fastest; arrays are accepted too). A pythonfmu binary takes the GIL back at once, so it
        # is called holding it (PYFUNCTYPE): no hand-over to another Python thread on every call. Other FMUs
        # are called with the GIL released.
        #: value references of FMI 3.0 Enumerations: they travel as fmi3Int64, not as the master's fmi3Int32
        self.fmi3_enumerations: frozenset[int] = frozenset()
        if model.fmi_version == 3:
            self._bind_fmi3()
        else:
            self._bind_fmi2()
        self._own_calls = (self.get_real_fn, self.set_real_fn, self.get_integer_fn, self.set_integer_fn,
                           self.get_boolean_fn, self.set_boolean_fn, self.get_string_fn, self.set_string_fn,
                           self.do_step_fn)
        self.freed = False
        #: the FMU's binary is a pythonfmu one (in this process, or behind the proxy in the child)
        self.python_binary = self.runs_python if self._proxy is None else runs_python(self._proxy, self.c)

    def is_own_call(self, fn) -> bool:
        """Whether `fn` is this instance's own entry of a step-loop call (get/set of a type, doStep; over the FMU's
        function of that name), not something a caller put in its place; a C caller may then call the FMU's
        function directly."""
        return any(fn is own for own in self._own_calls)

    def function_address(self, name: str) -> int:
        """The C address of the FMU's function `name` (fmi2DoStep, fmi3GetFloat64, ...), for a caller in C."""
        return ctypes.cast(self.fmu._functions[name], ctypes.c_void_p).value  # type: ignore[return-value]  # never NULL

    def _void_pointers(self, name: str, *argtypes):
        proto = ctypes.PYFUNCTYPE if self.runs_python else ctypes.CFUNCTYPE
        return proto(ctypes.c_int, *argtypes)(self.function_address(name))

    def _bind_fmi2(self) -> None:
        vp, size, fn = ctypes.c_void_p, ctypes.c_size_t, self._void_pointers
        self.get_real_fn = fn("fmi2GetReal", vp, vp, size, vp)
        self.set_real_fn = fn("fmi2SetReal", vp, vp, size, vp)
        self.get_integer_fn = fn("fmi2GetInteger", vp, vp, size, vp)
        self.set_integer_fn = fn("fmi2SetInteger", vp, vp, size, vp)
        self.get_boolean_fn = fn("fmi2GetBoolean", vp, vp, size, vp)
        self.set_boolean_fn = fn("fmi2SetBoolean", vp, vp, size, vp)
        self.get_string_fn = fn("fmi2GetString", vp, vp, size, vp)  # const char *values[]
        self.set_string_fn = fn("fmi2SetString", vp, vp, size, vp)
        self.do_step_fn = fn("fmi2DoStep", vp, ctypes.c_double, ctypes.c_double, ctypes.c_int)
        self.get_enumeration_fn, self.set_enumeration_fn = self.get_integer_fn, self.set_integer_fn  # fmi2Integer

    def _bind_fmi3(self) -> None:
        """The step loop's functions with FMI 2.0's shapes (instance, value references, count, values) over the
        FMI 3.0 ones: nValues is the count (no arrays), an fmi3Boolean is a C bool (converted from and to the
        master's int buffer), and fmi3DoStep's terminateSimulation comes back as Discard, which the loop then
        asks `termination_requested` about (FMI 2.0's way)."""
        vp, size, fn = ctypes.c_void_p, ctypes.c_size_t, self._void_pointers
        get64, set64 = fn("fmi3GetFloat64", vp, vp, size, vp, size), fn("fmi3SetFloat64", vp, vp, size, vp, size)
        get32, set32 = fn("fmi3GetInt32", vp, vp, size, vp, size), fn("fmi3SetInt32", vp, vp, size, vp, size)
        geti64, seti64 = fn("fmi3GetInt64", vp, vp, size, vp, size), fn("fmi3SetInt64", vp, vp, size, vp, size)
        getb, setb = fn("fmi3GetBoolean", vp, vp, size, vp, size), fn("fmi3SetBoolean", vp, vp, size, vp, size)
        gets, sets = fn("fmi3GetString", vp, vp, size, vp, size), fn("fmi3SetString", vp, vp, size, vp, size)
        step = fn("fmi3DoStep", vp, ctypes.c_double, ctypes.c_double, ctypes.c_bool, vp, vp, vp, vp)
        self._step_flags = (ctypes.c_bool * 3)()  # eventHandlingNeeded, terminateSimulation, earlyReturn
        self._last_successful = ctypes.c_double()
        flags, last = ctypes.addressof(self._step_flags), ctypes.addressof(self._last_successful)
        terminated = self._step_flags

        def ints(buf, n: int):
            return (ctypes.c_int * n).from_address(buf if isinstance(buf, int) else ctypes.addressof(buf))

        def get_boolean(c, vrs, n, buf):
            values = (ctypes.c_bool * n)()
            status = getb(c, vrs, n, values, n)
            ints(buf, n)[:] = [int(v) for v in values]
            return status

        def set_boolean(c, vrs, n, buf):
            return setb(c, vrs, n, (ctypes.c_bool * n)(*ints(buf, n)), n)

        def do_step(c, t, h, no_set_prior):
            status = step(c, t, h, no_set_prior, flags, flags + 1, flags + 2, last)
            return 2 if status <= 1 and terminated[1] else status

        def get_enumeration(c, vrs, n, buf):
            values = (ctypes.c_int64 * n)()
            status = geti64(c, vrs, n, values, n)
            ints(buf, n)[:] = list(values)
            return status

        def set_enumeration(c, vrs, n, buf):
            return seti64(c, vrs, n, (ctypes.c_int64 * n)(*ints(buf, n)), n)

        self.get_real_fn = lambda c, vrs, n, buf: get64(c, vrs, n, buf, n)
        self.set_real_fn = lambda c, vrs, n, buf: set64(c, vrs, n, buf, n)
        get_integer = lambda c, vrs, n, buf: get32(c, vrs, n, buf, n)  # noqa: E731
        set_integer = lambda c, vrs, n, buf: set32(c, vrs, n, buf, n)  # noqa: E731
        self.get_string_fn = lambda c, vrs, n, buf: gets(c, vrs, n, buf, n)
        self.set_string_fn = lambda c, vrs, n, buf: sets(c, vrs, n, buf, n)
        self.get_boolean_fn, self.set_boolean_fn, self.do_step_fn = get_boolean, set_boolean, do_step
        self.get_enumeration_fn, self.set_enumeration_fn = get_enumeration, set_enumeration
        # the master's Integer calls (fmi2Get/SetInteger in FMI 2.0) carry Integers and Enumerations alike
        enumerations = frozenset(v.vr for v in self.model.variables.values() if v.fmi_type == "Enumeration")
        self.fmi3_enumerations = enumerations
        self.get_integer_fn = _by_type(get_integer, get_enumeration, enumerations) if enumerations else get_integer
        self.set_integer_fn = _by_type(set_integer, set_enumeration, enumerations) if enumerations else set_integer

    @property
    def runs_python(self) -> bool:
        """True for a pythonfmu binary in this process (it exports pythonfmu's interpreter hook): its calls are
        made holding the GIL. False for an isolated FMU (the proxy waits for its child with the GIL released)."""
        return hasattr(self.fmu.dll, "finalizePythonInterpreter")

    @property
    def child_pid(self) -> int:
        """The process id of an isolated FMU's child process (0: not isolated, or the child has ended)."""
        return 0 if self._proxy is None else child_pid(self._proxy, self.c)

    def prefetch_after(self, after_vrs: int | None, after_n: int, get_vrs: int | None, get_n: int) -> None:
        """An isolated FMU: a getReal of `get_vrs` follows its doStep (after_vrs None) or its setReal of
        `after_vrs` in the step plan (engine/isolation.py's follow_plan); get_vrs None forgets every rule."""
        if self._proxy is not None and not self.freed:
            prefetch(self._proxy, self.c, after_vrs, after_n, get_vrs, get_n)

    def process_fault(self, time: float | None, instantiating: bool = False) -> FmuProcessError | FmuError | None:
        """For an isolated FMU whose process crashed or hung in the last call: the error naming the component,
        the FMU, the call, the time and the cause (with the FMU's last messages); else None."""
        if self._proxy is None:
            return None
        fault = fault_of(self._proxy, None if instantiating else self.c)
        if fault is None:
            return None
        if fault.kind == "start":
            return FmuError(f"cannot instantiate {self.model.path.name}: {fault.cause}", component=self.name)
        error = fault.error(self.name, self.model.path.name, time)
        said = self.last_messages()
        if said:
            error.message += said
            error.reason += said
            error.args = (error.describe(),)
        return error

    def last_messages(self) -> str:
        """' (FMU says: ...)' with the FMU's last three messages of Warning status or worse ('' if none): its OK
        messages are debug lines (a call log, progress), not the cause of a failure; they stay in the log."""
        said = [m for status, m in self.messages if status >= WARNING and m.strip()]
        text = "; ".join(" ".join(m.split()) for m in said[-3:])
        return f" (FMU says: {text})" if text else ""

    def _named(self, what: str) -> str:
        """`what` with an FMI 2.0 function name the master uses turned into the FMI 3.0 one for an FMI 3.0 FMU."""
        if self.model.fmi_version == 3:
            head, sep, rest = what.partition(" ")
            return FMI3_CALLS.get(head, head) + sep + rest
        return what

    def fail(self, what: str, status: int, time: float | None, variable: str | None = None) -> FmuError:
        crash = self.process_fault(time)
        if crash is not None:  # only this instance's process ended: the FMU's other instances are not affected
            self.worst_status = 4
            return crash
        what = self._named(what)
        self.worst_status = max(self.worst_status, status)
        if status >= 4:
            self.model.fatal = True
        return FmuError(f"{what} returned {STATUS.get(status, status)}{self.last_messages()}",
                               component=self.name, variable=variable, time=time)

    def python_error(self, what: str, error: Exception, time: float | None) -> FmuError:
        """A Python exception a pythonfmu FMU left set: called holding the GIL, it surfaces at the call.
        Treated as Error: only fmi2FreeInstance/fmi2Reset may follow."""
        self.worst_status = max(self.worst_status, 3)
        what = self._named(what)
        return FmuError(f"{what} left a Python exception: {type(error).__name__}: {error}{self.last_messages()}",
                               component=self.name, time=time)

    def check(self, status: int, what: str, time: float | None = None) -> None:
        if status > 1:
            raise self.fail(what, status, time)

    # ---- convenience calls (not in the hot path) -------------------------------------------------
    def _call(self, what: str, fn, time: float | None = None):
        try:
            fn()
        except fmpy.fmi1.FMICallException as error:
            raise self.fail(what, error.status, time) from None

    def setup_experiment(self, start_time: float, stop_time: float | None) -> None:
        if self.model.fmi_version == 3:  # FMI 3.0 passes them to fmi3EnterInitializationMode
            self._setup = (start_time, stop_time)
            return
        self._call("fmi2SetupExperiment", lambda: self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time), start_time)

    def enter_initialization_mode(self, time: float) -> None:
        if self.model.fmi_version == 3:
            start, stop = self._setup
            self._call("fmi3EnterInitializationMode",
                       lambda: self.fmu.enterInitializationMode(startTime=start, stopTime=stop), time)
            return
        self._call("fmi2EnterInitializationMode", self.fmu.enterInitializationMode, time)

    def exit_initialization_mode(self, time: float) -> None:
        name = "fmi3ExitInitializationMode" if self.model.fmi_version == 3 else "fmi2ExitInitializationMode"
        self._call(name, self.fmu.exitInitializationMode, time)

    def reset(self) -> None:
        if self.model.fatal:
            raise FmuError(f"{self.model.path.name} returned Fatal before: it cannot be reset",
                                  component=self.name)
        self._call("fmi2Reset", self.fmu.reset)
        self.worst_status = 0  # Reset is the way back from Error

    def set_value(self, var: FmuVariable, value, time: float | None = None) -> None:
        vr = (ctypes.c_uint * 1)(var.vr)
        if var.type == "Real":
            status = self.set_real_fn(self.c, vr, 1, (ctypes.c_double * 1)(float(value)))
        elif var.type in ("Integer", "Enumeration"):
            fn = self.set_enumeration_fn if var.type == "Enumeration" else self.set_integer_fn
            status = fn(self.c, vr, 1, (ctypes.c_int * 1)(int(value)))
        elif var.type == "Boolean":
            status = self.set_boolean_fn(self.c, vr, 1, (ctypes.c_int * 1)(1 if value else 0))
        else:
            self.set_strings([var.vr], [str(value)], time)
            return
        if status > 1:
            raise self.fail(f"setting {var.name} = {value!r}", status, time, var.name)

    def get_strings(self, vrs: list[int], time: float | None = None) -> list[str]:
        """fmi2GetString of `vrs` (decoded as UTF-8; NULL as '')."""
        try:
            values = self.fmu.getString(vrs)
        except fmpy.fmi1.FMICallException as error:
            raise self.fail("fmi2GetString", error.status, time) from None
        except UnicodeDecodeError as error:  # fmpy's FMI 3.0 getString decodes strictly
            raise FmuError(f"fmi3GetString returned text that is not UTF-8: {error}", component=self.name,
                           time=time) from None
        return [(v.decode("utf-8", "replace") if isinstance(v, bytes) else v) if v is not None else "" for v in values]

    def set_strings(self, vrs: list[int], values: list[str], time: float | None = None) -> None:
        """fmi2SetString of `vrs` to `values`."""
        try:
            self.fmu.setString(vrs, values)
        except fmpy.fmi1.FMICallException as error:
            raise self.fail("fmi2SetString", error.status, time) from None

    def get_value(self, var: FmuVariable, time: float | None = None):
        vr = (ctypes.c_uint * 1)(var.vr)
        out: ctypes.Array[Any]
        if var.type == "Real":
            out = (ctypes.c_double * 1)()
            status = self.get_real_fn(self.c, vr, 1, out)
        elif var.type in ("Integer", "Enumeration", "Boolean"):
            out = (ctypes.c_int * 1)()
            fn = {"Boolean": self.get_boolean_fn, "Enumeration": self.get_enumeration_fn}.get(var.type,
                                                                                          self.get_integer_fn)
            status = fn(self.c, vr, 1, out)
        else:
            return self.get_strings([var.vr], time)[0]
        if status > 1:
            raise self.fail(f"reading {var.name}", status, time, var.name)
        return bool(out[0]) if var.type == "Boolean" else out[0]

    def termination_requested(self, time: float) -> float | None:
        """After a doStep from `time` returned Discard: the last successful time if the FMU asks to end the
        simulation there (fmi2GetBooleanStatus(fmi2Terminated), FMI 2.0 §4.2.3), else None (a failure).

        pythonfmu binaries do not implement the status functions (their answer is not a value): a Discard of
        theirs is always a refusal, which the FMU has logged."""
        if self.model.fmi_version == 3:  # fmi3DoStep said so itself (`_bind_fmi3`)
            ended = self._last_successful.value
            return ended if self._step_flags[1] and ended > time else None
        if self.python_binary:
            return None
        try:
            if not self.fmu.getBooleanStatus(fmi2Terminated):
                return None
            ended = float(self.fmu.getRealStatus(fmi2LastSuccessfulTime))
        except Exception:  # an FMU without the status functions: a failure
            return None
        return ended if ended > time else None

    # ---- FMU state (fmi2GetFMUstate and friends) ---------------------------------------------------
    @property
    def can_save_state(self) -> bool:
        """The FMU declares canGetAndSetFMUstate and canSerializeFMUstate."""
        return self.model.can_save_state

    def _check_state_support(self, what: str, time: float | None) -> None:
        if not self.can_save_state:
            raise FmuError(f"{self.model.path.name} cannot {what} (canGetAndSetFMUstate/canSerializeFMUstate are "
                           "not declared)", component=self.name, time=time)

    @contextmanager
    def _state_handle(self, what: str, time: float | None, make):
        """An FMU state (fmi2FMUstate / fmi3FMUState) from `make()`, freed afterwards; an FMU's refusal becomes an
        FmuError."""
        state = None
        fmu, v3 = self.fmu, self.model.fmi_version == 3
        try:
            state = make()
            yield state
        except fmpy.fmi1.FMICallException as error:
            raise self.fail(what, error.status, time) from None
        finally:
            if state is not None:
                try:
                    fmu.freeFMUState(state) if v3 else fmu.freeFMUstate(state)
                except fmpy.fmi1.FMICallException:
                    pass

    def save_state(self, time: float | None = None) -> bytes:
        """The FMU's state, serialized (fmi2GetFMUstate + fmi2SerializeFMUstate, or their FMI 3.0 twins)."""
        self._check_state_support("save its state", time)
        fmu, v3 = self.fmu, self.model.fmi_version == 3
        with self._state_handle("saving the FMU state", time, fmu.getFMUState if v3 else fmu.getFMUstate) as state:
            return fmu.serializeFMUState(state) if v3 else fmu.serializeFMUstate(state)

    def restore_state(self, data: bytes, time: float | None = None) -> None:
        """Set the FMU's state from `data` (fmi2DeSerializeFMUstate + fmi2SetFMUstate, or their FMI 3.0 twins);
        the FMU refuses a state of another FMU or build (its message is in the error)."""
        self._check_state_support("restore a state", time)
        fmu, v3 = self.fmu, self.model.fmi_version == 3
        make = (lambda: fmu.deserializeFMUState(data)) if v3 else (lambda: fmu.deSerializeFMUstate(data))
        with self._state_handle("restoring the FMU state", time, make) as state:
            fmu.setFMUState(state) if v3 else fmu.setFMUstate(state)

    def terminate(self) -> None:
        # after Error only fmi2FreeInstance/fmi2Reset may follow, after Fatal nothing (FMI 2.0 §2.1.3)
        if self.freed or self.worst_status >= 3 or self.model.fatal:
            return
        try:
            self.fmu.terminate()
        except Exception:  # a failed FMU may refuse to terminate; freeing is what matters
            crash = self.process_fault(None)
            if crash is not None:
                self.worst_status = 4
                log.warning("warning: %s", crash.describe())

    def free(self) -> None:
        if self.freed:
            return
        self.freed = True
        if self.model.fatal and self._proxy is None:  # calling into a fatally failed FMU can crash the process:
            return  # leave it to the exit (the proxy of an isolated one only ends its child)
        try:
            if self.model.fmi_version == 3:
                self.fmu.fmi3FreeInstance(self.c)
            else:
                self.fmu.fmi2FreeInstance(self.c)
        except Exception:
            pass
