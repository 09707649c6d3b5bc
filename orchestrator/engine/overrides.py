"""Values given to a run by name ('Component.variable' -> value): checked against the FMUs and typed."""

from __future__ import annotations

from ..errors import InputError, a_or_an, did_you_mean
from ..ssp.literals import LiteralError, parse_literal
from .fmu import FmuVariable
from .system import System, missing_variable_hint

Resolved = dict[str, list[tuple[FmuVariable, object]]]  # component -> [(variable, typed value)]


def parse_value(var: FmuVariable, text: object, what: str) -> object:
    """A value for an FMU variable from a command-line, API or sweep literal (orchestrator.ssp.literals).

    Raises: InputError naming `what`, the text and the type wanted (an Enumeration: its items).
    """
    if var.type == "Enumeration" and var.items is not None:
        try:
            return var.enumeration_value(text if not isinstance(text, str) else _number_or_name(text))
        except ValueError as error:
            raise InputError(f"{what}: {error}") from None
    try:
        return parse_literal(var.type, text)
    except LiteralError as error:
        message = {"value": "has no value", "number": f"is not a number ({var.name} is Real)",
                   "finite": "is not a finite number",
                   "integer": f"is not an integer ({var.name} is {var.type})",
                   "boolean": "is not a Boolean (use true or false)"}[error.expected]
        raise InputError(f"{what}: {text!r} {message}") from None


def _number_or_name(text: str) -> object:
    text = text.strip()
    return int(text) if text.lstrip("+-").isdigit() else text


def split_name(system: System, name: str, what: str) -> tuple[str, FmuVariable]:
    """('Component', variable) of 'Component.variable', with a suggestion for a typo."""
    comp, sep, var = name.partition(".")
    if not sep or not var:
        raise InputError(f"{what}: {name!r} must be 'Component.variable'")
    if comp not in system.components:
        raise InputError(f"{what}: no component {comp!r}{did_you_mean(comp, system.components)}")
    model = system.models[comp]
    if var not in model.variables:
        raise InputError(f"{what}: component {comp!r} ({model.path.name}) has no variable {var!r}"
                         f"{missing_variable_hint(model, var, system.renamed)}")
    return comp, model.variables[var]


def resolve_overrides(system: System, overrides: dict[str, object], what: str = "--set") -> Resolved:
    """Every 'Component.variable' -> value checked (a parameter or an input) and typed."""
    resolved: Resolved = {}
    for name, raw in overrides.items():
        comp, var = split_name(system, name, what)
        if not var.supported:
            raise InputError(f"{what}: {var.unsupported_reason()}")
        if var.causality not in ("parameter", "input"):
            raise InputError(f"{what}: {name} is {a_or_an(var.causality)}; only parameters and inputs take values")
        resolved.setdefault(comp, []).append((var, parse_value(var, raw, f"{what} {name}")))
    return resolved


def expand_shortcuts(system: System, shortcuts: dict[str, object]) -> dict[str, object]:
    """'variable' -> value for every component that has a parameter of that name ('Component.variable')."""
    overrides: dict[str, object] = {}
    for var, value in shortcuts.items():
        owners = [c for c, m in system.models.items() if var in m.variables and m.variables[var].causality == "parameter"]
        if not owners:
            raise InputError(f"no component of {system.origin} has a parameter {var!r}")
        for c in owners:
            overrides[f"{c}.{var}"] = value
    return overrides


def parameter_value(system: System, overrides: dict[str, object], component: str, name: str) -> object:
    """A parameter's value in a run: the override, else the parameter set's, else the FMU's start value
    (None when the FMU has no such variable)."""
    if f"{component}.{name}" in overrides:
        return overrides[f"{component}.{name}"]
    for p in reversed(system.components[component].parameters):
        if p.name == name:
            return p.value
    variable = system.models[component].variables.get(name)
    return variable.start if variable is not None else None
