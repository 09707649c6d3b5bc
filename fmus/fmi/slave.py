"""The base classes shared by the blocks, the same for FMI 2.0 and FMI 3.0.

`Block` maps the declared Variables to value references and serves getReal/setReal from plain
attributes. It imports no FMI runtime: an FMU's entry module puts it together with its FMI binding,
pythonfmu 0.7's `Fmi2Slave` (fmus/fmi/fmi2.py) or pythonfmu3's `Fmi3Slave` with the FMI 3.0 names of
the same methods (fmus/fmi/fmi3.py), so one block class makes both FMUs. Outputs are recomputed lazily: a get after a set returns the fresh output (direct
feedthrough) and several gets cost one evaluation.

`SampledBlock` is a discrete-time system y_k = g(x_k, u_k), x_k+1 = f(x_k, u_k) with sample period
Tc: at a sample instant its outputs follow the inputs at once; doStep commits x_k+1 and the outputs
are held until the next sample. A communication step that would skip a sample is refused.

FMU state (fmi2GetFMUstate/fmi2SetFMUstate, serialized by fmi2SerializeFMUstate): every Variable
(parameters, inputs, outputs), Block's bookkeeping (initialized, lazy-output flag, failure, start
time) and what each block adds through `state_values()`/`restore_values()`, as plain data that JSON
round-trips exactly (floats by their repr). pythonfmu keeps the Python object as the FMU state and
serializes it with `_fmu_state_to_bytes`; the FMU's launcher checks that a state is the FMU's own
(its GUID) and turns an error logged while setting one into fmi2Error. No exception may leave these
methods (pythonfmu would make it fmi2Fatal): a bad state is logged and leaves the instance as it was.
"""

from __future__ import annotations

import ctypes
import json
import sys
import threading
from operator import itemgetter
from typing import Any, ClassVar, NamedTuple

from enum import IntEnum

from .assign import assign
from .compiled_modules import pending_notice
from .variables import Variable

_CAST = {"Real": float, "Integer": int, "Boolean": bool, "Enumeration": int}


class Status(IntEnum):
    """The status of a logged message: FMI 2.0's and 3.0's numbers, and names that both pythonfmu runtimes turn
    into the log categories (logStatusError, ...)."""

    ok = 0
    warning = 1
    discard = 2
    error = 3
    fatal = 4


def compensate_pythonfmu_decref(namespace: dict, local_namespace: dict) -> None:
    """Give an FMU entry module's dict the reference pythonfmu 0.7 will take from it.

    pythonfmu 0.7's findClass re-executes the entry module (named by slavemodule.txt) with the module's
    dict as globals and a fresh dict as locals, then calls Py_DECREF on the module dict, which it only
    borrowed. Unbalanced, the dict's count drops below its owners with every instantiation: the second
    instantiation reads a freed dict, or the interpreter frees it twice at exit ("corrupted
    double-linked list"). Called at the entry module's top level, this adds one reference that no one
    owns exactly when the code runs under findClass (locals are then not the globals), never on import.
    """
    if local_namespace is not namespace:
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(namespace))


def _claim(block: "Block") -> None:
    """Tell the FMU's launcher which Python object is the instance it is instantiating (or resetting).

    The FMI 2.0 launcher (fmus/fmi/launcher/launcher.c, "the lean path") calls get_real, set_real and do_step
    of that object itself, past pythonfmu's slower call layer. It leaves a list in sys._quadcosim_claims under
    the id of the thread that instantiates; pythonfmu constructs the block on that thread. Without such a list
    (another host of the class, the FMI 3.0 binding) nothing happens."""
    claims = getattr(sys, "_quadcosim_claims", None)
    if claims is not None:
        waiting = claims.get(threading.get_ident())
        if waiting is not None:
            waiting.append(block)


class BlockError(Exception):
    """A refusal the block reports to the importer as a logged error with a discard status."""


class StateError(ValueError):
    """An FMU state that this block cannot restore (another block's, another format, malformed)."""


#: version of the state layout written by Block._get_fmu_state
STATE_FORMAT = 1
_SCALARS = {"Real": (float, int), "Integer": (int,), "Boolean": (bool,), "Enumeration": (int,)}


def plain(value: Any) -> Any:
    """A state value as JSON-ready data: tuples and NamedTuples (recursively) become lists."""
    if isinstance(value, (tuple, list)):
        return [plain(v) for v in value]
    return value


def rebuild(template: Any, data: Any, what: str) -> Any:
    """The inverse of `plain` for a value shaped like `template` (its NamedTuple types, tuple lengths and
    scalar types). An empty plain tuple in the template stands for a tuple of any length of numbers or of such
    tuples (e.g. a FIFO whose length the parameters set). Raises StateError naming `what` when `data` does not
    have that shape."""
    if isinstance(template, tuple) and not template and not hasattr(template, "_fields"):
        return _numbers(data, what)
    if isinstance(template, tuple):
        if not isinstance(data, list) or len(data) != len(template):
            raise StateError(f"{what}: expected {len(template)} values, got {data!r:.80}")
        items = [rebuild(t, d, f"{what}[{i}]") for i, (t, d) in enumerate(zip(template, data))]
        return type(template)(*items) if hasattr(template, "_fields") else tuple(items)
    if template is None:
        if data is not None:
            raise StateError(f"{what}: expected null, got {data!r:.80}")
        return None
    if isinstance(template, bool):
        if not isinstance(data, bool):
            raise StateError(f"{what}: expected a Boolean, got {data!r:.80}")
        return data
    if isinstance(template, int):
        if isinstance(data, bool) or not isinstance(data, int):
            raise StateError(f"{what}: expected an integer, got {data!r:.80}")
        return data
    if isinstance(template, float):
        if isinstance(data, bool) or not isinstance(data, (float, int)):
            raise StateError(f"{what}: expected a number, got {data!r:.80}")
        return float(data)
    if isinstance(template, str):
        if not isinstance(data, str):
            raise StateError(f"{what}: expected a string, got {data!r:.80}")
        return data
    raise TypeError(f"{what}: no rule to rebuild a {type(template).__name__}")


def _numbers(data: Any, what: str) -> Any:
    if isinstance(data, list):
        return tuple(_numbers(d, f"{what}[{i}]") for i, d in enumerate(data))
    if isinstance(data, bool) or not isinstance(data, (float, int)):
        raise StateError(f"{what}: expected a number or a list, got {data!r:.80}")
    return float(data)


class DefaultExperiment(NamedTuple):
    start_time: float
    stop_time: float
    step_size: float


class Block:
    """Base of every quadcosim FMU: declarative variables, lazy outputs, clean error reporting.

    A cooperative base: `super().__init__(**kwargs)` reaches the FMI binding's pythonfmu class, which takes
    the instance name, resources and logger and provides `log()`."""

    VARIABLES: ClassVar[tuple[Variable, ...]] = ()
    #: value references -> itemgetter of their names, per class (the master asks for the same list every step)
    _real_getters: ClassVar[dict[tuple[int, ...], itemgetter]]
    #: value references of Real inputs -> their names, per class (the master sets the same list every step)
    _real_setters: ClassVar[dict[tuple[int, ...], tuple[str, ...]]]
    DEFAULT_EXPERIMENT: ClassVar[DefaultExperiment] = DefaultExperiment(0.0, 10.0, 1e-3)
    #: False when no output depends directly on an input (setting inputs leaves outputs valid)
    FEEDTHROUGH: ClassVar[bool] = True
    #: the names of the state calls in messages (the FMI 3.0 binding has its own)
    GET_STATE_CALL: ClassVar[str] = "fmi2GetFMUstate"
    SET_STATE_CALL: ClassVar[str] = "fmi2SetFMUstate"
    author = "quadcosim"
    license = "MIT"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.modelName = type(self).__name__
        self.description = (type(self).__doc__ or "").strip().splitlines()[0]
        by_type: dict[str, dict[int, str]] = {"Real": {}, "Integer": {}, "Boolean": {}, "Enumeration": {}}
        parameter_vrs = set()
        for vr, v in enumerate(self.VARIABLES):  # value reference = declaration index, as the builder writes
            setattr(self, v.name, _CAST[v.type](v.start))
            by_type[v.type][vr] = v.name
            if v.causality == "parameter":
                parameter_vrs.add(vr)
        self._real_names = by_type["Real"]
        self._real_input_names = {vr: n for vr, n in self._real_names.items() if vr not in parameter_vrs}
        # FMI 2.0 carries Enumerations as fmi2Integer; FMI 3.0 as fmi3Int64 (fmi3.py takes them out of Int32)
        self._integer_names = {**by_type["Integer"], **by_type["Enumeration"]}
        self._enumeration_names = by_type["Enumeration"]
        self._boolean_names = by_type["Boolean"]
        self._parameter_vrs = frozenset(parameter_vrs)
        self._initialized = False  # True after exitInitializationMode: parameters are then frozen
        self._config: Any = None  # derived from the parameters by configure(), None = to be derived
        self._failure: str | None = None  # why the block cannot go on; reported by the next doStep
        self._outputs_valid = False
        self.start_time = 0.0
        cls = type(self)
        if "_real_getters" not in cls.__dict__:  # per class, not per instance: never part of an FMU state
            cls._real_getters = {}
            cls._real_setters = {}
        _claim(self)
        notice = pending_notice()  # a compiled module gave way to its .py: said once per process
        if notice is not None:
            self.log(f"{self.instance_name}: {notice}", Status.warning)

    # ---- hooks for the blocks -------------------------------------------------------------------
    def configure(self) -> Any:
        """Validate the parameters and derive constants (raise ValueError with a clear message)."""
        return None

    def compute_outputs(self) -> None:
        """Write the output attributes from the current inputs, state and time."""

    def advance(self, current_time: float, step_size: float) -> None:
        """Advance the state over [current_time, current_time + step_size]; raise BlockError to refuse."""

    # ---- the FMI entry points (pythonfmu calls them; fmi3.py gives them their FMI 3.0 names) --------------
    def setup_experiment(self, start_time: float, stop_time: float | None = None, tolerance: float | None = None) -> None:
        self.start_time = start_time
        self._outputs_valid = False

    def enter_initialization_mode(self) -> None:
        self._configured()

    def exit_initialization_mode(self) -> None:
        self._configured()
        self._initialized = True

    # No exception may leave these entry points: pythonfmu turns one into Fatal and leaves the
    # interpreter's state inconsistent (its GIL state is not released), which corrupts the heap of a host
    # that goes on, e.g. a sweep worker running the next case. A failure is logged as an error and
    # reported by the next doStep returning False (fmi2Discard); the instance can then be reset or freed.
    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            if step_size <= 0.0:
                raise BlockError(f"communication step size must be > 0 (got {step_size!r} s at t = {current_time!r} s)")
            if not self._outputs_valid:
                self._refresh()
            if self._failure is not None:
                return False  # logged when it happened
            self.advance(current_time, step_size)
        except BlockError as error:
            self.log(f"{self.instance_name}: {error}", Status.error)
            return False
        except (ArithmeticError, ValueError) as error:  # e.g. an overflow in a diverging flight
            self._fail(f"numerical failure in the step from t = {current_time:.6g} s: {type(error).__name__}: {error}")
            return False
        self._outputs_valid = False
        return True

    def _fail(self, message: str) -> None:
        self._failure = message
        self.log(f"{self.instance_name}: {message}", Status.error)

    def _configured(self) -> Any:
        if self._config is None and self._failure is None:
            try:
                self._config = self.configure()
            except ValueError as error:
                self._fail(f"invalid parameters: {error}")
                return None
            self._outputs_valid = False
        return self._config

    def _refresh(self) -> None:
        self._configured()
        if self._failure is None:
            try:
                self.compute_outputs()
            except (ArithmeticError, ValueError) as error:
                self._fail(f"numerical failure computing the outputs: {type(error).__name__}: {error}")
        self._outputs_valid = True  # after a failure the outputs keep their last values

    def _get(self, names: dict[int, str], vrs: list[int], kind: str) -> list:
        if not self._outputs_valid:
            self._refresh()
        d = self.__dict__
        try:
            return [d[names[vr]] for vr in vrs]
        except KeyError as missing:
            raise TypeError(f"{self.modelName}: value reference {missing} is not a {kind} variable") from None

    def _set(self, names: dict[int, str], vrs: list[int], values: list, cast: type, kind: str) -> None:
        d = self.__dict__
        try:
            for vr, value in zip(vrs, values):
                d[names[vr]] = cast(value)
        except KeyError as missing:
            raise TypeError(f"{self.modelName}: value reference {missing} is not a {kind} variable") from None
        if not self._parameter_vrs.isdisjoint(vrs):
            if self._initialized:
                fixed = sorted(names[vr] for vr in vrs if vr in self._parameter_vrs)
                raise ValueError(f"{self.modelName}: parameter(s) {', '.join(fixed)} are fixed after initialization")
            self._config = None
            self._failure = None  # new parameter values: configure again
        if self.FEEDTHROUGH or self._config is None:
            self._outputs_valid = False

    def get_real(self, vrs: list[int]) -> list[float]:  # the hot path
        if not self._outputs_valid:
            if self._config is not None and self._failure is None:  # _refresh, inlined for the usual case
                try:
                    self.compute_outputs()
                except (ArithmeticError, ValueError) as error:
                    self._fail(f"numerical failure computing the outputs: {type(error).__name__}: {error}")
                self._outputs_valid = True
            else:
                self._refresh()
        key = tuple(vrs)
        getter = self._real_getters.get(key)
        if getter is None:  # first call with these references: check them once, then one C-level lookup each
            names = self._real_names
            if not key or any(vr not in names for vr in key):
                return self._get(names, vrs, "Real")
            getter = self._real_getters[key] = itemgetter(*(names[vr] for vr in key))
        values = getter(self.__dict__)
        return list(values) if len(key) > 1 else [values]  # pythonfmu reads a list (PyList_GetItem)

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._get(self._integer_names, vrs, "Integer")

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._get(self._boolean_names, vrs, "Boolean")

    def get_enumeration(self, vrs: list[int]) -> list[int]:
        return self._get(self._enumeration_names, vrs, "Enumeration")

    def set_real(self, vrs: list[int], values: list[float]) -> None:  # the hot path: Real inputs, already floats
        key = tuple(vrs)
        names = self._real_setters.get(key)
        if names is None:  # first call with these references: only inputs take the fast path
            inputs = self._real_input_names
            if not key or any(vr not in inputs for vr in key):  # a parameter or a wrong reference: the careful path
                self._set(self._real_names, vrs, values, float, "Real")
                return
            names = self._real_setters[key] = tuple(inputs[vr] for vr in key)
        assign(self.__dict__, names, values)
        if self.FEEDTHROUGH:
            self._outputs_valid = False

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set(self._integer_names, vrs, values, int, "Integer")

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set(self._boolean_names, vrs, values, bool, "Boolean")

    def set_enumeration(self, vrs: list[int], values: list[int]) -> None:
        self._set(self._enumeration_names, vrs, values, int, "Enumeration")

    def write(self, names: tuple[str, ...], values: tuple) -> None:
        """Copy a tuple of output values to the output attributes `names` (same order)."""
        assign(self.__dict__, names, values)

    # ---- FMU state --------------------------------------------------------------------------------
    def state_values(self) -> dict[str, Any]:
        """Hook: what changes in a run beyond the Variables and Block's bookkeeping, as plain data
        (numbers, bools, strings, None, lists, dicts with string keys)."""
        return {}

    def restore_values(self, values: dict[str, Any]) -> None:
        """Hook: the inverse of `state_values`; raise StateError (or KeyError, TypeError, ValueError) if
        `values` is not what it wrote. Called after the Variables, the bookkeeping and the constants
        derived from the parameters (`configure`) are restored."""

    def _state_snapshot(self) -> dict[str, Any]:
        return {
            "format": STATE_FORMAT,
            "model": self.modelName,
            "variables": {v.name: self.__dict__[v.name] for v in self.VARIABLES},
            "block": {"initialized": self._initialized, "configured": self._config is not None,
                      "failure": self._failure, "outputs_valid": self._outputs_valid, "start_time": self.start_time},
            "own": self.state_values(),
        }

    def _checked(self, state: Any) -> dict[str, Any]:
        """`state` if it is a state of this block that can be applied; raises StateError otherwise."""
        if not isinstance(state, dict):
            raise StateError(f"not an FMU state of a quadcosim block ({type(state).__name__})")
        if "error" in state:
            raise StateError(str(state["error"]))
        if state.get("format") != STATE_FORMAT:
            raise StateError(f"state format {state.get('format')!r}; this FMU reads format {STATE_FORMAT}")
        if state.get("model") != self.modelName:
            raise StateError(f"a state of {state.get('model')!r}; this FMU is {self.modelName}")
        variables, block, own = state.get("variables"), state.get("block"), state.get("own")
        if not isinstance(variables, dict) or not isinstance(block, dict) or not isinstance(own, dict):
            raise StateError("the state lacks its variables, bookkeeping or block values")
        names = {v.name for v in self.VARIABLES}
        if set(variables) != names:
            odd = sorted(set(variables) ^ names)
            raise StateError(f"the state's variables differ from this FMU's: {', '.join(odd[:5])}")
        for v in self.VARIABLES:
            value = variables[v.name]
            if not isinstance(value, _SCALARS[v.type]) or (v.type != "Boolean" and isinstance(value, bool)):
                raise StateError(f"variable {v.name}: expected a {v.type}, got {value!r:.80}")
        expected = {"initialized": bool, "configured": bool, "outputs_valid": bool, "failure": (str, type(None)),
                    "start_time": (float, int)}
        if set(block) != set(expected) or not all(isinstance(block[k], t) for k, t in expected.items()):
            raise StateError(f"the state's bookkeeping is malformed: {block!r:.120}")
        return state

    def _apply(self, state: dict[str, Any]) -> None:
        casts = {v.name: _CAST[v.type] for v in self.VARIABLES}
        self.__dict__.update({name: casts[name](value) for name, value in state["variables"].items()})
        block = state["block"]
        self._initialized = block["initialized"]
        self.start_time = float(block["start_time"])
        self._failure = None
        self._config = self.configure() if block["configured"] else None  # the same parameters, the same constants
        self.restore_values(state["own"])
        self._failure = block["failure"]
        self._outputs_valid = block["outputs_valid"]

    # pythonfmu's state hooks (called by fmi2GetFMUstate/fmi3GetFMUState and friends, and the serialization)
    def _get_fmu_state(self) -> dict[str, Any]:
        try:
            return self._state_snapshot()
        except Exception as error:  # never into pythonfmu (Fatal); the logged error makes it Error
            message = f"cannot save the state: {type(error).__name__}: {error}"
            self.log(f"{self.instance_name}: {self.GET_STATE_CALL}: {message}", Status.error)
            return {"error": message}

    def _set_fmu_state(self, state: Any) -> None:
        try:
            checked = self._checked(state)
        except StateError as error:
            self.log(f"{self.instance_name}: {self.SET_STATE_CALL} refused the state: {error}", Status.error)
            return
        saved = self._state_snapshot()
        try:
            self._apply(checked)
        except Exception as error:  # a malformed block part: back to the state before the call
            self._apply(saved)
            self.log(f"{self.instance_name}: {self.SET_STATE_CALL} refused the state: {type(error).__name__}: {error}",
                     Status.error)

    @staticmethod
    def _fmu_state_to_bytes(state: Any) -> bytes:
        try:
            return json.dumps(state, sort_keys=True, separators=(",", ":")).encode("utf-8")
        except (TypeError, ValueError) as error:  # not plain data: a bug in a block's state_values
            return json.dumps({"error": f"the state could not be serialized: {error}"}).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> Any:
        try:
            return json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as error:  # reported when the state is set
            return {"error": f"the serialized state is not valid JSON: {error}"}


class SampledBlock(Block):
    """A discrete-time controller with sample period `Tc` (a parameter of the block).

    Subclasses implement `initial_state()` and `sample(state) -> (outputs, next_state)` and
    declare which attributes the output tuple is written to (`OUTPUT_NAMES`).
    """

    OUTPUT_NAMES: ClassVar[tuple[str, ...]] = ()
    Tc: float

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._state: Any = self.initial_state()
        self._next_state: Any = None
        self._t = 0.0
        self._sample = 0  # index of the latest sample instant at or before _t
        self._on_sample = True  # _t is a sample instant

    def initial_state(self) -> Any:
        return None

    def state_values(self) -> dict[str, Any]:
        return {"t": self._t, "sample": self._sample, "on_sample": self._on_sample,
                "state": plain(self._state), "next_state": plain(self._next_state)}

    def restore_values(self, values: dict[str, Any]) -> None:
        template = self.initial_state()  # the shape (NamedTuple types) of the block's state
        self._t = rebuild(0.0, values["t"], "t")
        self._sample = rebuild(0, values["sample"], "sample")
        self._on_sample = rebuild(True, values["on_sample"], "on_sample")
        self._state = rebuild(template, values["state"], "state")
        nxt = values["next_state"]
        self._next_state = None if nxt is None else rebuild(template, nxt, "next_state")

    def sample(self, state: Any) -> tuple[tuple, Any]:
        raise NotImplementedError

    def compute_outputs(self) -> None:
        if self._on_sample:
            outputs, self._next_state = self.sample(self._state)
            self.write(self.OUTPUT_NAMES, outputs)
        # between samples the outputs are held (zero-order hold)

    def setup_experiment(self, start_time: float, stop_time: float | None = None, tolerance: float | None = None) -> None:
        super().setup_experiment(start_time, stop_time, tolerance)
        self._t = start_time
        self._sample = 0  # index of the latest sample instant at or before _t
        self._on_sample = True  # _t is a sample instant

    def advance(self, current_time: float, step_size: float) -> None:
        Tc = self.Tc
        next_sample = self.start_time + (self._sample + 1) * Tc
        end = current_time + step_size  # the importer's time: no drift from summing steps
        tolerance = 1e-6 * Tc
        if end > next_sample + tolerance:
            raise BlockError(
                f"the communication step {step_size:g} s from t = {current_time:.6g} s skips the sample at "
                f"t = {next_sample:.6g} s (sample period Tc = {Tc:g} s): use a communication step that "
                f"divides Tc, or set Tc to the step")
        if self._on_sample:
            self._state = self._next_state
        self._on_sample = end >= next_sample - tolerance
        if self._on_sample:
            self._sample += 1
        self._t = end
