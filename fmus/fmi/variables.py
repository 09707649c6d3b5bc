"""Declarative description of a block's FMI interface: one Variable per input, output and parameter.

The same declarations drive the blocks' value references and attributes at run time, the generated
modelDescription.xml of the FMI 2.0 and the FMI 3.0 FMU (units, ModelStructure with output dependencies)
and the docs tables.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, NamedTuple, Union

Causality = Literal["parameter", "input", "output"]
Value = Union[float, int, bool]

#: SI base-unit exponents (kg, m, s, rad) of every unit the blocks use.
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "s": {"s": 1},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "1/s3": {"s": -3},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "m.s": {"m": 1, "s": 1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "rad/s3": {"rad": 1, "s": -3},
    "rad.s": {"rad": 1, "s": 1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.s2": {"kg": 1, "m": 1},
    "N.m.s2": {"kg": 1, "m": 2},
}


class Item(NamedTuple):
    """One item of an Enumeration: its name (what tools show and users type), its value (the code the block
    computes with: fixed, so that saved files and states keep their meaning) and a description."""

    name: str
    value: int
    description: str = ""


@dataclass(frozen=True)
class Variable:
    """One FMI scalar variable of a block."""

    name: str
    causality: Causality
    start: Value
    unit: str
    description: str
    type: Literal["Real", "Integer", "Boolean", "Enumeration"] = "Real"
    #: outputs only: the inputs this output feeds through to (direct feedthrough); () = none
    depends_on: tuple[str, ...] = ()
    #: outputs only: 'continuous' or 'discrete' (piecewise constant between samples)
    variability: str = ""
    min: float | None = None
    max: float | None = None
    #: Enumerations only: the name of the type (the modelDescription's TypeDefinitions) and its items
    declared_type: str = ""
    items: tuple[Item, ...] = ()

    def __post_init__(self) -> None:
        if self.unit not in UNITS:
            raise ValueError(f"variable {self.name}: unit {self.unit!r} is not in fmus.fmi.variables.UNITS (the "
                             f"units: {', '.join(UNITS)})")
        if self.depends_on and self.causality != "output":
            raise ValueError(f"variable {self.name}: only outputs declare dependencies")
        if (self.type == "Enumeration") != bool(self.items) or (self.type == "Enumeration") != bool(self.declared_type):
            raise ValueError(f"variable {self.name}: an Enumeration, and only one, has a declared type and items")
        if self.items:
            names, values = [i.name for i in self.items], [i.value for i in self.items]
            if len(set(names)) != len(names) or len(set(values)) != len(values):
                raise ValueError(f"variable {self.name}: the items' names and values must be unique")
            if self.start not in values or isinstance(self.start, bool):
                raise ValueError(f"variable {self.name}: the start value {self.start!r} is not an item's value")

    def item_name(self, value: int) -> str:
        """The name of the item of an Enumeration with `value`. Raises KeyError for no such item."""
        return {i.value: i.name for i in self.items}[value]

    @property
    def fmi_variability(self) -> str:
        if self.causality == "parameter":
            return "fixed"
        if self.variability:
            return self.variability
        return "continuous" if self.type == "Real" else "discrete"


def parameter(name: str, start: Value, unit: str, description: str, **kw) -> Variable:
    """A Real parameter (fixed after initialization): its name, start value, unit (a key of UNITS) and
    description; `kw` any other Variable field (min, max). Raises ValueError for an unknown unit."""
    return Variable(name, "parameter", start, unit, description, **kw)


def integer_parameter(name: str, start: int, description: str, min: int, max: int) -> Variable:
    """An Integer parameter with its range [min, max] (unit 1)."""
    return Variable(name, "parameter", start, "1", description, type="Integer", min=min, max=max)


def enumeration_parameter(name: str, start: int, description: str, declared_type: str,
                          items: tuple[Item, ...]) -> Variable:
    """A parameter whose values are the named `items` of the type `declared_type` (FMI's Enumeration: tools show
    the names; FMI 2.0 carries it as fmi2Integer, FMI 3.0 as fmi3Int64)."""
    return Variable(name, "parameter", start, "1", description, type="Enumeration", declared_type=declared_type,
                    items=tuple(items))


def boolean_parameter(name: str, start: bool, description: str) -> Variable:
    """A Boolean parameter."""
    return Variable(name, "parameter", start, "1", description, type="Boolean")


def input(name: str, start: float, unit: str, description: str) -> Variable:  # noqa: A001 - FMI term
    """A Real input: its name, the value it has until something sets it, its unit (a key of UNITS) and
    description. Raises ValueError for an unknown unit."""
    return Variable(name, "input", start, unit, description)


def output(name: str, unit: str, description: str, depends_on: tuple[str, ...] = (), variability: str = "continuous") -> Variable:
    """A Real output: its name, unit (a key of UNITS), description, the inputs it depends on directly within a
    step (`depends_on`, the model description's dependencies; () for none) and its variability ('discrete'
    for a sampled block's held outputs). Raises ValueError for an unknown unit."""
    return Variable(name, "output", 0.0, unit, description, depends_on=depends_on, variability=variability)
