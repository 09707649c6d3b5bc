"""Our .ssd/.ssp on fmpy's SSP runner (`fmpy.ssp.simulation.simulate_ssp`).

It is Jacobi-type, but (read from fmpy 0.3's source) it sets every connector to 0.0 before the first
step, so in the first step the plant flies with u1 = 0 and the controllers see a zero state; it applies
no .ssd parameter binding unless given a parameter set (we pass the .ssv values and --set overrides); it
reads neither the DefaultExperiment nor the step annotation (we pass start, stop and step); it ignores
LinearTransformations and unit conversions (we refuse such systems); it advances time by repeated
addition while `time < stop_time` (we pass stop - step/2, so it takes exactly n steps); and it labels
each row with the step's start time while the values are those at its end (we write them at the end
time, so results.csv has no row at the start time).
"""

from __future__ import annotations

import logging
from typing import Iterable

import numpy as np
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet, System, read_ssd

from ..errors import InputError, SimulationError
from ..ssp.writer import pack
from ..workfolder import WorkFolder
from .common import EnginePlan, Rows

log = logging.getLogger(__name__)


def run(plan: EnginePlan, rows: Rows) -> list[str]:
    """Run the plan with fmpy's simulate_ssp, handing its rows to `rows`; returns the notes on how it differs."""
    if plan.scaled:
        raise InputError(f"{plan.path}: fmpy's SSP runner copies connector values unchanged, but connection "
                         f"{plan.scaled[0]} has a LinearTransformation or a unit conversion "
                         "(use --engine quadcosim or libcosim)")
    for name, type_ in zip(plan.observed, plan.observed_types):
        if type_ != "Real":
            raise InputError(f"{plan.path}: this adapter reads fmpy's SSP runner's Real results only; {name} is "
                             f"{type_} (leave it out with --record, or use --engine quadcosim)")
    names = plan.component_names
    for a in names:  # fmpy assigns 'A.x' to every component whose name 'A.x' starts with
        for b in names:
            if a != b and b.startswith(a):
                raise InputError(f"{plan.path}: fmpy's SSP runner cannot tell components {a!r} and {b!r} apart "
                                 "(one name starts with the other); rename one")
    values: dict[tuple[str, str], tuple[str, object]] = {}
    for comp, items in plan.parameters.items():
        for name, type_, value in items:
            values[(comp, name)] = (type_, value)
    for comp, set_items in plan.overrides.items():
        for name, _vr, type_, set_value in set_items:
            values[(comp, name)] = (type_, set_value)
    # typed Python values: fmpy converts Booleans with `value != 0.0`, which makes the string 'false' true
    parameter_set = ParameterSet(name="quadcosim", parameters=[
        Parameter(name=f"{comp}.{name}", type=type_, value=value) for (comp, name), (type_, value) in values.items()])

    # fmpy extracts the .ssp and every FMU with tempfile.mkdtemp and removes them only after a run that ends
    with WorkFolder("fmpy-ssp") as work, work.as_temporary_directory():
        ssp = plan.path
        if ssp.suffix.lower() != ".ssp":  # fmpy's runner reads .ssp archives only
            ssp = pack(plan.path, work.path / f"{plan.path.stem}.ssp")
        connectors = {c.parent.name + "." + c.name for c in _connectors(read_ssd(str(ssp)).system)}
        absent = [name for name in plan.observed if name not in connectors]
        if absent:
            raise InputError(f"{plan.path}: fmpy's SSP runner records only the .ssd's connectors; "
                             f"{', '.join(absent[:3])}{' ...' if len(absent) > 3 else ''} "
                             "have none (declare them, or leave them out with --record)")
        if rows.progress is not None:  # fmpy's runner is one call without a progress hook
            log.info("fmpy-ssp %s: running %d steps (fmpy's SSP runner reports no progress)", plan.path.name,
                     plan.steps)
        try:
            result = simulate_ssp(str(ssp), start_time=plan.start, stop_time=plan.stop - 0.5 * plan.step,
                                  step_size=plan.step, parameter_set=parameter_set)
        except Exception as error:  # fmpy raises plain Exceptions (FMICallException, ...) with the FMU's status
            raise SimulationError(f"fmpy's SSP runner stopped: {error} (it shows no FMU log and keeps no rows; "
                                  "--engine quadcosim shows the FMU's message)") from None
    if len(result) != plan.steps:
        raise SimulationError(f"fmpy's SSP runner took {len(result)} steps where {plan.steps} were expected")
    labels = np.asarray(result["time"], dtype=np.float64)
    starts = plan.start + np.arange(plan.steps) * plan.step
    wrong = np.flatnonzero(np.abs(labels - starts) > 1e-6 * plan.step)
    if len(wrong):
        k = int(wrong[0])
        raise SimulationError(f"fmpy's SSP runner's row {k} is at t = {labels[k]!r} s, not {starts[k]!r} s")
    # the values after the step that starts at each label: its first row is at step 1
    rows.index = 1
    rows.write(plan.start + np.arange(1, plan.steps + 1) * plan.step, np.column_stack([np.asarray(result[name], dtype=np.float64)
                                                    for name in plan.observed]))
    notes = ["fmpy's SSP runner steps Jacobi-type and starts every connector at 0.0 (the plant flies the first "
             "step with u1 = 0): compare with `quadcosim run --algorithm jacobi`",
             "fmpy's SSP runner records no row at the start time (its first row is after one step)"]
    return notes


def _connectors(system) -> Iterable:
    for element in system.elements:
        if isinstance(element, System):
            yield from _connectors(element)
        else:
            yield from element.connectors


