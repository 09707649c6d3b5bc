"""The noise-free attitude command: the position loop's law applied after a run to the true states, as its
sensors sample and delay them (model §8, §15), from the same `fmus/core` functions the PD block runs.

The attitude controller tracks phi_d and theta_d, which the PD computes from the measured position and
velocity. Scored against that commanded angle, the attitude error holds the sensors' noise that the outer loop
passes on (the attitude may follow it or not: either way the number says little about the vehicle). Scored
against this command, it is the error against what the loop would have asked for without noise: the same law,
the same samples at the same instants and the same delays, only no noise and no bias. Without sensors (the
ideal world) the two commands are the same to rounding.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from fmus.core.parameters import AxisPdGains
from fmus.core.position import PositionInputs, PositionParameters, PositionState, position_parameters, position_step

from ..engine.overrides import parameter_value, parse_value
from ..engine.system import System

#: the true states the PD reads (the plant's outputs) and the reference's signals, in PositionInputs' order
STATES = ("x", "y", "z", "vx", "vy", "vz")
REFERENCE = ("x_d", "y_d", "z_d", "vx_d", "vy_d", "vz_d", "ax_d", "ay_d", "az_d", "psi_d")
#: the result columns the replay reads (besides time)
COMMAND_VARIABLES = frozenset(STATES + REFERENCE)


@dataclass(frozen=True)
class OuterLoop:
    """What recomputes the position loop's command: its law, and when its sensors sample which past state."""

    position: PositionParameters
    clock_s: float  # the sensors' clock (the PD's own period without sensors)
    delay_ticks: tuple[int, int]  # position, velocity: the delay in clock ticks
    period_ticks: tuple[int, int]  # position, velocity: the sample period in clock ticks


def component_with(system: System, *names: str) -> str | None:
    """The first component whose FMU has every variable of `names` (None if none has)."""
    for comp, model in system.models.items():
        if all(n in model.variables for n in names):
            return comp
    return None


def number(system: System, overrides: Mapping[str, Any], component: str, name: str, default: float) -> float:
    """A parameter's value in a run as a float (a Boolean as 0/1): the override, else the parameter set's, else the
    FMU's start; `default` when the FMU has no such parameter."""
    value = parameter_value(system, dict(overrides), component, name)
    if value is None:
        return default
    if isinstance(value, str):
        value = parse_value(system.models[component].variables[name], value, f"{component}.{name}")
    return float(value)  # type: ignore[arg-type]


def outer_loop_of(system: System, overrides: Mapping[str, Any] | None = None) -> OuterLoop | None:
    """The OuterLoop of `system` with `overrides` ('Component.variable' -> value), or None when it has no position
    controller of this project (a component with kP_x, c_ff and tilt_max)."""
    overrides = dict(overrides or {})
    pd = component_with(system, "kP_x", "c_ff", "tilt_max")
    if pd is None:
        return None

    def value(name: str, default: float, comp: str = pd) -> float:
        return number(system, overrides, comp, name, default)

    x, y, z = (AxisPdGains(value(f"kP_{a}", 2.0), value(f"kD_{a}", 1.0), value(f"kI_{a}", 0.0)) for a in "xyz")
    Tc = value("Tc", 1e-3)
    position = position_parameters(x, y, z, m=value("m", 0.65), g=value("g", 9.81), c_ff=value("c_ff", 1.0),
                                   tilt_max=value("tilt_max", math.radians(35.0)), Tc=Tc,
                                   guards=bool(value("guards", 1.0)))
    sensors = component_with(system, "delay_position", "sample_period_position", "delay_velocity")
    if sensors is None:
        return OuterLoop(position, Tc, (0, 0), (1, 1))
    clock = value("Tc", 1e-3, sensors)
    ticks = [[max(0, round(value(f"{kind}_{group}", 0.0, sensors) / clock)) for group in ("position", "velocity")]
             for kind in ("delay", "sample_period")]
    return OuterLoop(position, clock, (ticks[0][0], ticks[0][1]), (max(1, ticks[1][0]), max(1, ticks[1][1])))


def _column(results: Mapping[str, np.ndarray], variable: str, prefer: tuple[str, ...]) -> np.ndarray | None:
    matches = [name for name in results if name.endswith("." + variable)]
    for comp in prefer:
        if f"{comp}.{variable}" in matches:
            return np.asarray(results[f"{comp}.{variable}"], dtype=float)
    return np.asarray(results[sorted(matches)[0]], dtype=float) if matches else None


def noise_free_command(results: Mapping[str, np.ndarray], loop: OuterLoop) -> tuple[np.ndarray, np.ndarray] | None:
    """(phi_d, theta_d) [rad] at every recorded instant: `position_step` run at the PD's instants on the plant's
    true states as the sensors would have held them (each group sampled every period_ticks clock ticks, delay_ticks
    old, no noise, no bias) and the reference, held between the PD's samples. None when a column is missing.

    Raises:
        ValueError: when the recorded instants are not a whole multiple of the sensors' clock.
    """
    t = np.asarray(results["time"], dtype=float)
    columns = [_column(results, v, ("Plant",)) for v in STATES] + [_column(results, v, ("Reference",))
                                                                     for v in REFERENCE]
    if len(t) == 0 or any(c is None for c in columns):
        return None
    found = [c for c in columns if c is not None]  # every one
    true, ref = found[:len(STATES)], found[len(STATES):]
    step = float(np.median(np.diff(t))) if len(t) > 1 else loop.position.Tc
    per_tick = loop.clock_s / step
    if abs(per_tick - round(per_tick)) > 1e-6 or round(per_tick) < 1:
        raise ValueError(f"the recorded step {step:g} s does not divide the sensors' clock {loop.clock_s:g} s")
    per_tick = int(round(per_tick))
    pd_every = max(1, int(round(loop.position.Tc / step)))
    rows = len(t)
    held = [float(c[0]) for c in true]
    phi = np.empty(rows)
    theta = np.empty(rows)
    state = PositionState()
    out = None
    groups = (range(0, 3), range(3, 6))
    for k in range(rows):
        if k % per_tick == 0:
            tick = k // per_tick
            for g, members in enumerate(groups):
                if tick % loop.period_ticks[g] == 0:
                    source = max(0, (tick - loop.delay_ticks[g]) * per_tick)
                    for i in members:
                        held[i] = float(true[i][source])
        if k % pd_every == 0 or out is None:
            inputs = PositionInputs(*held, *(float(c[k]) for c in ref))
            out, state = position_step(state, inputs, loop.position)
        phi[k], theta[k] = out.phi_d, out.theta_d
    return phi, theta
