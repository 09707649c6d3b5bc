"""The step plan: every output the master reads, in slots of its FMI type, and the FMI calls of an exchange.

A bound system's stages (engine/schedule.py) set a component's inputs from the outputs read so far, then read
its outputs. `Layout` gives each output read a slot of its type: Real values in a row of doubles, Integer,
Enumeration and Boolean values in a row of C ints (an FMI 3.0 Boolean is converted at the call), String values
as the bytes the FMU returned. `StepPlan` binds a layout to FMU instances: the slots as C buffers, and each
stage as typed calls (`Call`) in a fixed order. Both step loops execute the same plan: `StepPlan.exchange` in
Python and `run_steps` in stepper.c (engine/native.py), with the same calls in the same order on the same
slots, so their rows are bit-identical.

Strings travel as bytes, unchanged from the FMU that put them out to the FMUs they feed; they are decoded as
UTF-8 for the rows (an FMI 2.0 text that is not UTF-8 with replacement characters; an FMI 3.0 one, whose
standard demands UTF-8, is an error of the FMU that returned it).
"""

from __future__ import annotations

import ctypes
from enum import IntEnum
from typing import Any, NamedTuple, Sequence

import numpy as np

from ..errors import FmuError
from ..ssp.model import Connection
from .fmu import BINARY_TYPE, FmuInstance
from .schedule import Stage
from .system import System


class ValueType(IntEnum):
    """How a value travels between the master and an FMU, and which slots hold it."""

    REAL = 0  # fmi2Real / fmi3Float64: a double
    INTEGER = 1  # fmi2Integer (Integer and Enumeration) / fmi3Int32: an int
    BOOLEAN = 2  # fmi2Boolean (an int) / fmi3Boolean (a C bool, converted at the call)
    STRING = 3  # fmi2String / fmi3String: the text's bytes


#: the master's type names (FMI 2.0's; engine/fmu.py maps FMI 3.0's onto them) -> ValueType
VALUE_TYPE = {name: ValueType[binary.upper()] for name, binary in BINARY_TYPE.items()}


class CallKind(IntEnum):
    """An FMI call of the plan: a value type and a direction (even: set inputs, odd: get outputs).

    stepper.c knows the same numbers (engine/native.py compiles it with them)."""

    SET_REAL = 0
    GET_REAL = 1
    SET_INTEGER = 2
    GET_INTEGER = 3
    SET_BOOLEAN = 4
    GET_BOOLEAN = 5
    SET_STRING = 6
    GET_STRING = 7

    @classmethod
    def of(cls, value_type: ValueType, get: bool) -> "CallKind":
        return cls(2 * value_type + get)

    @property
    def value_type(self) -> ValueType:
        return ValueType(self >> 1)

    @property
    def is_get(self) -> bool:
        return bool(self & 1)

    @property
    def fmi_name(self) -> str:
        """The FMI 2.0 function (FmuInstance names the FMI 3.0 one in its messages)."""
        return f"fmi2{'Get' if self.is_get else 'Set'}{self.value_type.name.capitalize()}"


GET_REAL, SET_REAL = int(CallKind.GET_REAL), int(CallKind.SET_REAL)  # the hot path compares plain ints
GET_STRING, SET_STRING = int(CallKind.GET_STRING), int(CallKind.SET_STRING)
_FMI_NAME = {int(k): k.fmi_name for k in CallKind}


class Call(NamedTuple):
    """One FMI call of the plan (a tuple: the Python loop unpacks it)."""

    kind: int  # a CallKind
    instance: FmuInstance
    fn: Any  # the instance's entry point of this kind (void* arguments)
    vrs: int  # address of the value references
    count: int  # type: ignore[assignment]  # a field named as tuple.count; the loops unpack, never call it
    buf: int  # address of the values: a get's own slots in the plan's buffer of its type, a set's staging buffer
    #: how the Python loop reaches `buf`: a set's numpy view (numbers) or pointer array (texts), a get of texts'
    #: array of the returned pointers; None for a get of numbers (they land in their slots)
    view: Any
    sources: np.ndarray | None  # a set: the slot each value comes from (in the slots of its type)
    conversion: tuple[np.ndarray, np.ndarray] | None  # SET_REAL: (factor, offset) of unit conversions and
    #                                                   linear transformations; None: every value unchanged
    first: int  # a get: its first slot
    stage: Stage


def _name(component: str, variable: str) -> str:
    return f"{component}.{variable}"


class Layout:
    """The slot of every output the stages read, by type, in propagation order (no FMU needed)."""

    def __init__(self, system: System, stages: Sequence[Stage]) -> None:
        self.system = system
        self.stages = list(stages)

        def read(*types: ValueType) -> list[str]:  # per stage, the outputs of `types`, type by type
            return [_name(st.component, o) for st in self.stages for t in types for o in st.outputs
                    if self.type_of(st.component, o) == t]

        #: the Real outputs read (the master's row of doubles)
        self.reals = read(ValueType.REAL)
        #: each stage's Integer and Enumeration outputs, then its Boolean ones (the master's row of ints)
        self.ints = read(ValueType.INTEGER, ValueType.BOOLEAN)
        #: the String outputs read
        self.texts = read(ValueType.STRING)
        self.real_slot = {name: i for i, name in enumerate(self.reals)}
        self.int_slot = {name: i for i, name in enumerate(self.ints)}
        self.text_slot = {name: i for i, name in enumerate(self.texts)}

    def type_of(self, component: str, variable: str) -> ValueType:
        return VALUE_TYPE[self.system.models[component].variables[variable].type]

    @property
    def numbers(self) -> list[str]:
        """The number columns of a row after time: the Reals, then the ints."""
        return self.reals + self.ints

    def slots(self, value_type: ValueType) -> dict[str, int]:
        """Output name -> slot, for the slots of values of `value_type` (Integer and Boolean share the ints)."""
        return {ValueType.REAL: self.real_slot, ValueType.STRING: self.text_slot}.get(value_type, self.int_slot)


class StepPlan:
    """A layout's slots as C buffers, and the calls of every stage on given FMU instances.

    Per stage, in this order: set the Real, Integer (and Enumeration), Boolean and String inputs from their
    sources' slots, then get the Real, Integer, Boolean and String outputs into the stage's own slots.
    """

    def __init__(self, layout: Layout, instances: dict[str, FmuInstance]) -> None:
        self.layout = layout
        system = layout.system
        nr, ni, ns = len(layout.reals), len(layout.ints), len(layout.texts)
        self.reals = (ctypes.c_double * max(nr, 1))()
        self.ints = (ctypes.c_int * max(ni, 1))()
        #: each String slot's bytes, as C sees them (const char *; never NULL)
        self.texts = (ctypes.c_char_p * max(ns, 1))()
        # a ctypes array is a buffer, which numpy's stubs for Python 3.11 cannot say
        self.reals_np = np.frombuffer(self.reals, dtype=np.float64)  # type: ignore[call-overload]
        self.ints_np = np.frombuffer(self.ints, dtype=np.intc)  # type: ignore[call-overload]
        self._text_pointers = (ctypes.c_void_p * max(ns, 1)).from_buffer(self.texts)
        #: each String slot's bytes and their text (what the rows record)
        self.text_bytes: list[bytes] = [b""] * ns
        self.text_values: list[str] = [""] * ns
        for i in range(ns):
            self.texts[i] = b""
        #: the FMU instance that puts out each String slot (for its messages)
        self.text_owner = [instances[name.split(".", 1)[0]] for name in layout.texts]
        self.real_refs = (ctypes.c_uint * max(nr, 1))()
        self.int_refs = (ctypes.c_uint * max(ni, 1))()
        self.text_refs = (ctypes.c_uint * max(ns, 1))()
        for refs, names in ((self.real_refs, layout.reals), (self.int_refs, layout.ints),
                            (self.text_refs, layout.texts)):
            for i, name in enumerate(names):
                refs[i] = system.variable(*name.split(".", 1)).vr
        self._keep: list = []  # the ctypes buffers whose addresses the calls pass
        self.calls: list[Call] = []
        for stage in layout.stages:
            self._add_stage(stage, instances[stage.component])
        #: the calls that read outputs, and those that set inputs (a Jacobi exchange: every get, then every set)
        self.gets = [c for c in self.calls if c.kind & 1]
        self.sets = [c for c in self.calls if not c.kind & 1]

    # ---- laying out the calls -------------------------------------------------------------------
    def _entry(self, inst: FmuInstance, kind: CallKind):
        entries = {CallKind.SET_REAL: inst.set_real_fn, CallKind.GET_REAL: inst.get_real_fn,
                   CallKind.SET_INTEGER: inst.set_integer_fn, CallKind.GET_INTEGER: inst.get_integer_fn,
                   CallKind.SET_BOOLEAN: inst.set_boolean_fn, CallKind.GET_BOOLEAN: inst.get_boolean_fn,
                   CallKind.SET_STRING: inst.set_string_fn, CallKind.GET_STRING: inst.get_string_fn}
        return entries[kind]

    def _add_stage(self, stage: Stage, inst: FmuInstance) -> None:
        layout = self.layout
        by_type: dict[ValueType, list[Connection]] = {t: [] for t in ValueType}
        for c in stage.inputs:
            by_type[layout.type_of(c.end_element, c.end_connector)].append(c)
        for value_type, conns in by_type.items():
            if conns:
                self._add_set(stage, inst, value_type, conns)
        for value_type in ValueType:
            names = [_name(stage.component, o) for o in stage.outputs
                     if layout.type_of(stage.component, o) == value_type]
            if names:
                self._add_get(stage, inst, value_type, names)

    def _add_set(self, stage: Stage, inst: FmuInstance, value_type: ValueType, conns: list[Connection]) -> None:
        system, layout = self.layout.system, self.layout
        kind = CallKind.of(value_type, get=False)
        n = len(conns)
        vrs = (ctypes.c_uint * n)(*[system.variable(c.end_element, c.end_connector).vr for c in conns])
        slot = layout.slots(value_type)
        sources = np.array([slot[c.start] for c in conns], dtype=np.intp)
        conversion = None
        buf: ctypes.Array[Any]
        view: Any
        if value_type == ValueType.REAL:
            buf = (ctypes.c_double * n)()
            view = np.frombuffer(buf, dtype=np.float64)  # type: ignore[call-overload]  # a buffer, as above
            convs = [system.conversions[c] for c in conns]
            if not all(cv.identity for cv in convs):  # a unit conversion or a LinearTransformation
                conversion = (np.array([cv.factor for cv in convs]), np.array([cv.offset for cv in convs]))
        elif value_type == ValueType.STRING:
            buf = view = (ctypes.c_void_p * n)()  # pointers to the sources' bytes
        else:
            buf = (ctypes.c_int * n)()
            view = np.frombuffer(buf, dtype=np.intc)  # type: ignore[call-overload]  # a buffer, as above
        self._keep += [vrs, buf]
        self.calls.append(Call(int(kind), inst, self._entry(inst, kind), ctypes.addressof(vrs), n,
                               ctypes.addressof(buf), view, sources, conversion, -1, stage))

    def _add_get(self, stage: Stage, inst: FmuInstance, value_type: ValueType, names: list[str]) -> None:
        layout = self.layout
        kind = CallKind.of(value_type, get=True)
        n = len(names)
        refs: ctypes.Array[ctypes.c_uint]
        values: ctypes.Array[Any] | None
        ctype: Any  # c_double or c_int; None for texts, whose values are None too
        if value_type == ValueType.REAL:
            refs, values, ctype = self.real_refs, self.reals, ctypes.c_double
        elif value_type == ValueType.STRING:
            refs, values, ctype = self.text_refs, None, None
        else:
            refs, values, ctype = self.int_refs, self.ints, ctypes.c_int
        slots = layout.slots(value_type)
        first = slots[names[0]]
        assert [slots[x] for x in names] == list(range(first, first + n))  # a stage's outputs of a type are adjacent
        size_u = ctypes.sizeof(ctypes.c_uint)
        vr_view = (ctypes.c_uint * n).from_buffer(refs, first * size_u)
        buf: ctypes.Array[Any]
        view: Any
        if values is None:  # texts: the FMU returns pointers to its own bytes, copied into the slots
            buf = view = (ctypes.c_char_p * n)()
        else:  # numbers: the FMU writes straight into the stage's slots
            buf, view = (ctype * n).from_buffer(values, first * ctypes.sizeof(ctype)), None
        self._keep += [vr_view, buf]
        self.calls.append(Call(int(kind), inst, self._entry(inst, kind), ctypes.addressof(vr_view), n,
                               ctypes.addressof(buf), view, None, None, first, stage))

    # ---- the Python step loop's exchange ----------------------------------------------------------
    def exchange(self, t: float, calls: list[Call] | None = None) -> None:
        """Make `calls` (default: every call, in stage order) at time t.

        Raises: FmuError naming the instance, the FMI function and t for a status above Warning or a Python
            exception left by a pythonfmu binary.
        """
        reals = self.reals_np
        take = reals.take
        for kind, inst, fn, vrs, n, buf, view, sources, conversion, first, _stage in (
                self.calls if calls is None else calls):
            if kind == GET_REAL:
                try:
                    status = fn(inst.c, vrs, n, buf)
                except Exception as error:
                    raise inst.python_error("fmi2GetReal", error, t) from None
                if status > 1:
                    raise inst.fail("fmi2GetReal", status, t)
            elif kind == SET_REAL:
                if conversion is None:
                    take(sources, out=view)
                else:
                    view[:] = conversion[0] * reals[sources] + conversion[1]
                try:
                    status = fn(inst.c, vrs, n, buf)
                except Exception as error:
                    raise inst.python_error("fmi2SetReal", error, t) from None
                if status > 1:
                    raise inst.fail("fmi2SetReal", status, t)
            else:  # Integer, Enumeration, Boolean and String values: rarer, out of the Real path
                self._other_call(kind, inst, fn, vrs, n, buf, view, sources, first, t)

    def _other_call(self, kind: int, inst: FmuInstance, fn, vrs: int, n: int, buf: int, view, sources,
                    first: int, t: float) -> None:
        name = _FMI_NAME[kind]
        if kind == SET_STRING:
            pointers = self._text_pointers
            for j, s in enumerate(sources):
                view[j] = pointers[s]
        elif not kind & 1:
            self.ints_np.take(sources, out=view)
        try:
            status = fn(inst.c, vrs, n, buf)
        except Exception as error:
            raise inst.python_error(name, error, t) from None
        if status > 1:
            raise inst.fail(name, status, t)
        if kind == GET_STRING:
            for j in range(n):
                value = view[j] or b""  # NULL: the empty text
                if value != self.text_bytes[first + j]:
                    self._take_text(first + j, value, t)

    # ---- texts --------------------------------------------------------------------------------
    def _take_text(self, slot: int, value: bytes, t: float) -> None:
        """Slot `slot` now holds `value` (bytes the FMU returned at t): kept, and decoded for the rows.

        Raises: FmuError when an FMI 3.0 FMU returned bytes that are not UTF-8."""
        inst = self.text_owner[slot]
        if inst.model.fmi_version == 3:
            try:
                text = value.decode("utf-8")
            except UnicodeDecodeError as error:
                raise FmuError(f"fmi3GetString returned text that is not UTF-8: {error}", component=inst.name,
                               time=t) from None
        else:
            text = value.decode("utf-8", "replace")
        self.text_bytes[slot], self.text_values[slot] = value, text
        self.texts[slot] = value  # the slot points to bytes that Python keeps

    def set_text(self, slot: int, text: str) -> None:
        """Put `text` in String slot `slot` (a restored state's output)."""
        value = text.encode("utf-8", "surrogatepass")
        self.text_bytes[slot], self.text_values[slot] = value, text
        self.texts[slot] = value

    def adopt_texts(self, t: float) -> None:
        """After the C loop: take every String slot it changed (it points to the loop's own copy then) into
        Python's bytes, decoded as `exchange` decodes them.

        Raises: FmuError as `exchange` for an FMI 3.0 text that is not UTF-8."""
        for slot, value in enumerate(self.text_bytes):
            now = self.texts[slot]
            if now != value:
                self._take_text(slot, now, t)  # type: ignore[arg-type]  # a String slot is never NULL

    # ---- state of the slots --------------------------------------------------------------------
    def outputs(self) -> dict[str, float | str]:
        """Every read output's value in its slot: numbers as floats, texts as str."""
        layout = self.layout
        out: dict[str, float | str] = dict(zip(layout.reals, self.reals_np[:len(layout.reals)].tolist()))
        out.update(zip(layout.ints, map(float, self.ints_np[:len(layout.ints)].tolist())))
        out.update(zip(layout.texts, self.text_values))
        return out

    def restore_outputs(self, outputs: dict[str, float | str]) -> None:
        """Put saved values (`outputs`) in the slots."""
        layout = self.layout
        for i, name in enumerate(layout.reals):
            self.reals_np[i] = outputs[name]
        for i, name in enumerate(layout.ints):
            self.ints_np[i] = int(outputs[name])
        for i, name in enumerate(layout.texts):
            self.set_text(i, str(outputs[name]))
