"""The block kit: what you need to write your own quadcosim block, the same machinery our blocks use.

    from fmus.kit import SampledBlock, input, output, parameter

A block is a class with a tuple of declarations, `VARIABLES` (each `parameter`, `input` and `output` with its
unit, a unit of `UNITS`, and each output with the inputs it depends on directly), and its law:

* `SampledBlock`, a discrete-time law with sample period `Tc` (declare `parameter("Tc", ...)`):
  `initial_state()` and `sample(state) -> (outputs, next_state)`, the outputs written to `OUTPUT_NAMES`;
* `Block`, its continuous sibling: `configure()` (check the parameters, derive constants),
  `compute_outputs()` (write the outputs) and `advance(t, h)` (integrate over one communication step).

Each variable is an attribute of the instance (`self.phi`). `quadcosim block build my_block.py` makes an FMI
2.0 and an FMI 3.0 FMU of it, with FMU state, units and dependencies, a documentation page and byte-reproducible
archives; `quadcosim block new NAME --interface attitude-controller` writes a template (docs/own-block.md).
This module only re-exports: the one implementation is in fmus.fmi.
"""

from __future__ import annotations

from .fmi.slave import Block, BlockError, DefaultExperiment, SampledBlock, StateError, plain, rebuild
from .fmi.variables import (UNITS, Item, Variable, boolean_parameter, enumeration_parameter, input,
                            integer_parameter, output, parameter)

__all__ = ["UNITS", "Block", "BlockError", "DefaultExperiment", "Item", "SampledBlock", "StateError", "Variable",
           "boolean_parameter", "enumeration_parameter", "input", "integer_parameter", "output", "parameter",
           "plain", "rebuild"]
