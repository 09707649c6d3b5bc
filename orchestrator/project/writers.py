"""The generic SSP writers bound to our blocks' unit table (`fmus.fmi.variables.UNITS`): orchestrator.ssp knows no
block, so the units its files define come from the caller."""

from __future__ import annotations

from functools import partial

from fmus.fmi.variables import UNITS

from ..ssp import writer

parameter_set = partial(writer.parameter_set, units=UNITS)
system_structure = partial(writer.system_structure, units=UNITS)
ComponentSpec = writer.ComponentSpec
