"""The FMI 3.0 binding of the blocks: `Block`'s methods under pythonfmu3's names, and the independent variable.

An FMI 3.0 FMU's entry module defines `class <Block>(Fmi3Block, <the block class>, Fmi3Slave)`
(fmus/fmi/build.py): pythonfmu3's binary finds the class by that line and calls get_float64, set_int32,
... which are `Block`'s own get_real, set_integer, ... (aliases, not wrappers: the step loop's calls cost
what they cost in FMI 2.0); an Enumeration is an fmi3Int64 (get_int64 is Block's get_enumeration). What FMI 3.0
adds:

* `time`, the independent variable every FMI 3.0 FMU declares (value reference `len(VARIABLES)`, after the
  declared ones, which keep their FMI 2.0 value references): the last communication point.
* the start time: pythonfmu3 0.3.4's fmi3EnterInitializationMode does not pass it to Python (there is no
  fmi3SetupExperiment), so the FMU's launcher (fmus/fmi/launcher/launcher3.c) hands the start and stop
  times over first, as an fmi3SetString of `SETUP_REFERENCE`, a value reference no variable has.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

from .slave import Block, StateError

#: the value reference the launcher sets, as a String "start stop" (hexadecimal floats; stop "nan" if
#: undefined), before it forwards fmi3EnterInitializationMode: pythonfmu3 would drop the start time
SETUP_REFERENCE = 0x7FFFFFF0
#: the independent variable's name; no block may declare a variable of that name
TIME = "time"
_STATE_KEY = "fmi3_time"


def time_reference(cls: type) -> int:
    """The value reference of the independent variable `time` of an FMI 3.0 block."""
    return len(cls.VARIABLES)


class Fmi3Block:
    """The FMI 3.0 side of a block (a mixin before the block class; pythonfmu3's Fmi3Slave after it)."""

    GET_STATE_CALL: ClassVar[str] = "fmi3GetFMUState"
    SET_STATE_CALL: ClassVar[str] = "fmi3SetFMUState"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.time = 0.0
        self._real_names[time_reference(type(self))] = TIME  # read like any Float64 output
        # FMI 3.0 carries Enumerations as Int64 (get_int64), not as Int32 as FMI 2.0's Integer calls do
        self._integer_names = {vr: n for vr, n in self._integer_names.items() if vr not in self._enumeration_names}

    # pythonfmu3's names of Block's methods (fmi3GetFloat64 -> get_float64, ...)
    get_float64 = Block.get_real
    set_float64 = Block.set_real
    get_int32 = Block.get_integer
    set_int32 = Block.set_integer
    get_int64 = Block.get_enumeration
    set_int64 = Block.set_enumeration

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        """Only the launcher's setup call: the blocks have no String variables (none to set is fine)."""
        if not vrs:
            return
        if list(vrs) == [SETUP_REFERENCE] and len(values) == 1:
            start, stop = (float.fromhex(v) if v != "nan" else math.nan for v in values[0].split())
            self.setup_experiment(start, None if math.isnan(stop) else stop)
            return
        raise TypeError(f"{self.modelName}: value references {list(vrs)} are not String variables")

    def setup_experiment(self, start_time: float, stop_time: float | None = None, tolerance: float | None = None) -> None:
        super().setup_experiment(start_time, stop_time, tolerance)
        self.time = start_time

    def do_step(self, current_time: float, step_size: float) -> bool:
        done = super().do_step(current_time, step_size)
        if done:
            self.time = current_time + step_size
        return done

    def state_values(self) -> dict[str, Any]:
        return {**super().state_values(), _STATE_KEY: self.time}

    def restore_values(self, values: dict[str, Any]) -> None:
        time = values.get(_STATE_KEY)
        if isinstance(time, bool) or not isinstance(time, (float, int)):
            raise StateError(f"the state has no independent variable {TIME} (a state of an FMI 2.0 FMU?)")
        super().restore_values({k: v for k, v in values.items() if k != _STATE_KEY})
        self.time = float(time)
