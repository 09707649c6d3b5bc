"""`quadcosim analyze`: model §18's linear analysis of a system's own attitude loop, and the co-simulation
that checks it.

The loop is read from the system (its ISMC's gains, width, switching function and period, the
controller's nominal and the plant's true inertias, the allocator's coefficients, the motor's time
constant, the sensors' attitude and gyro delays, the master's algorithm) and analysed by
`orchestrator.studies.linear` over a grid of widths and motor time constants. For `sign`, the
describing-function limit cycle is put next to the one measured in a co-simulation of the system itself
(flown through the study executors).

What the model assumes about our blocks (see model §18): `MotorDynamics` latches the
command at the start of each period and hands the plant the exact mean thrust of the continuous response,
so the co-simulated motor is the continuous lag 1/(tau_m s + 1) behind a ZOH (`motor_held=False`), not
a motor whose output is sampled and held (which would add a sample of delay); an allocator whose b-hat,
l-hat, d-hat differ from the plant's scales the loop gain by (b l)/(b-hat l-hat) (roll, pitch) and d/d-hat
(yaw), folded here into the plant's inertia; the attitude estimator is not modelled.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from fmus.core.parameters import AxisIsmcGains, QuadrotorParameters

from ..engine.overrides import parse_value, resolve_overrides
from ..engine.system import System
from ..project import load_system
from ..errors import InputError
from .executors import execute
from .injection import measure_loop_gain, measured_crossover
from .linear import AXES, SWITCHING, axis_loop, margins_table, switching_name
from .session import pack_system

log = logging.getLogger(__name__)

#: the widths analysed when none are given [rad/s] (the system's own is added)
DEFAULT_WIDTHS: tuple[float, ...] = (3e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 3e-2, 0.1, 1.0)
#: the motor time constants analysed when none are given [s] (model §14's studies; the system's own is added)
DEFAULT_MOTOR_TIME_CONSTANTS: tuple[float, ...] = (0.0, 0.01, 0.02, 0.05)
#: a flight "oscillates" when s_phi's ripple over its last quarter exceeds this share of the width
OSCILLATION_SHARE = 0.5
#: the initial roll error [rad] that excites every mode of a checking flight
EXCITATION_RAD = 0.02
#: simulated time of a checking flight [s]: the last quarter is measured
FLIGHT_S = 4.0
#: axis -> the ISMC parameter suffix and the inertia's name
AXIS_SUFFIX = {"roll": "phi", "pitch": "theta", "yaw": "psi"}
INERTIA = {"roll": "Ix", "pitch": "Iy", "yaw": "Iz"}


@dataclass(frozen=True)
class LoopSetting:
    """A system's attitude loop as the linear analysis sees it."""

    system: Path
    attitude: str  # the ISMC's component name
    switching: str
    width: float  # rad/s
    period_s: float  # the ISMC's Tc
    step_s: float  # the communication step
    tau_m: float  # s, the motor's (0 without a motor block)
    motors: str | None  # the MotorDynamics component, if any
    delay_samples: int
    gains: dict[str, AxisIsmcGains]  # per axis
    nominal: QuadrotorParameters  # the controller's inertias
    plant: QuadrotorParameters  # the true inertias, scaled by the allocator's coefficient mismatch
    plant_component: str | None = None
    notes: tuple[str, ...] = ()  # what the model leaves out of this system


def _typed(system: System, overrides: dict[str, object]) -> dict[str, object]:
    typed: dict[str, object] = {}
    for comp, items in resolve_overrides(system, overrides).items():
        for var, value in items:
            typed[f"{comp}.{var.name}"] = value
    return typed


def _value(system: System, typed: dict[str, object], component: str, name: str) -> float | None:
    """A parameter's number in a run: --set, else the parameter set's, else the FMU's start (None if absent)."""
    key = f"{component}.{name}"
    if key in typed:
        return float(typed[key])  # type: ignore[arg-type]
    variable = system.models[component].variables.get(name)
    if variable is None:
        return None
    for p in reversed(system.components[component].parameters):
        if p.name == name:
            return float(parse_value(variable, p.value, f"{system.origin.name}: {key}"))  # type: ignore[arg-type]
    return float(variable.start) if variable.start is not None else None


def _component_with(system: System, *names: str) -> str | None:
    for comp, model in system.models.items():
        if all(n in model.variables for n in names):
            return comp
    return None


def loop_setting(system: System, parameters: dict[str, object] | None = None, algorithm: str = "ordered") -> LoopSetting:
    """The attitude loop of `system` with `parameters` ('Component.variable' -> value) applied.

    Raises:
        InputError: for a bad name or value, or a system without an ISMC attitude controller (the linear
            analysis is of the ISMC's law: the super-twisting and the PID have none of its parameters).
    """
    typed = _typed(system, dict(parameters or {}))
    ismc = _component_with(system, "lambda1_phi", "switching", "width")
    if ismc is None:
        raise InputError(f"{system.origin.name}: no ISMC attitude controller (a component with lambda1_phi, switching "
                         "and width): the linear analysis of model §18 is of the ISMC's law")

    def number(comp: str, name: str, default: float) -> float:
        v = _value(system, typed, comp, name)
        return default if v is None else v

    gains = {axis: AxisIsmcGains(*(number(ismc, f"{k}_{AXIS_SUFFIX[axis]}", getattr(AxisIsmcGains(), k))
                                   for k in ("k1", "k2", "lambda1", "lambda2"))) for axis in AXES}
    switching = system.models[ismc].variables["switching"]  # an Enumeration: its items name the functions
    if not switching.items:
        raise InputError(f"{system.origin.name}: {ismc}.switching is {switching.type}, not the Enumeration of the "
                         "switching functions (an FMU of an older build? run `quadcosim build`)")
    try:
        function = switching.enumeration_name(int(number(ismc, "switching", 1)))
    except ValueError as error:
        raise InputError(f"{system.origin.name}: {ismc}.switching: {error}") from None
    width = number(ismc, "width", 0.01)
    period = number(ismc, "Tc", 1e-3)
    step = system.structure.step_size or period
    table = QuadrotorParameters()
    nominal = replace(table, **{n: number(ismc, n, getattr(table, n)) for n in ("Ix", "Iy", "Iz")})
    plant_name = _component_with(system, "Ix", "Iy", "Iz", "input_mode")
    true = {n: number(plant_name, n, getattr(table, n)) for n in ("Ix", "Iy", "Iz")} if plant_name else \
        {n: getattr(nominal, n) for n in ("Ix", "Iy", "Iz")}
    notes: list[str] = []
    allocator = _component_with(system, "Omega1_cmd", "alpha", "priority")
    if allocator and plant_name:
        coeff = {n: (number(allocator, n, getattr(table, n)), number(plant_name, n, getattr(table, n)))
                 for n in ("b", "d", "l")}
        torque_ratio = (coeff["b"][1] * coeff["l"][1]) / (coeff["b"][0] * coeff["l"][0])
        yaw_ratio = coeff["d"][1] / coeff["d"][0]
        # the plant makes (b l)/(b-hat l-hat) of the commanded torque: as if its inertia were that much smaller
        true = {"Ix": true["Ix"] / torque_ratio, "Iy": true["Iy"] / torque_ratio, "Iz": true["Iz"] / yaw_ratio}
    plant = replace(table, **true)
    motors = _component_with(system, "tau_m", "Omega1_cmd")
    tau = number(motors, "tau_m", 0.0) if motors else 0.0
    delay = 1 if algorithm == "jacobi" else 0
    sensors = _component_with(system, "delay_gyro", "delay_attitude")
    if sensors:
        delays = [number(sensors, f"delay_{g}", 0.0) for g in ("attitude", "gyro")]
        delay += int(round(max(delays) / period))
        if delays[0] != delays[1]:
            notes.append(f"the attitude and gyro delays differ ({delays[0]:g} s, {delays[1]:g} s): the larger is modelled")
        slow = [g for g in ("attitude", "gyro") if number(sensors, f"sample_period_{g}", period) > period * (1 + 1e-9)]
        if slow:
            notes.append(f"the {' and '.join(slow)} sampled slower than Tc is not modelled")
    if _component_with(system, "tau_c", "phi_meas") is not None:
        notes.append("the attitude estimator (complementary filter) is not modelled")
    return LoopSetting(system.origin, ismc, function, width, period, step, tau, motors, delay, gains,
                       nominal, plant, plant_name, tuple(notes))


def margins_rows(setting: LoopSetting, widths: Iterable[float], motor_time_constants: Iterable[float],
                 functions: Sequence[str] = SWITCHING, axes: Sequence[str] = AXES) -> list[dict[str, Any]]:
    """orchestrator.studies.linear.margins_table of the system's loop (its period, gains, inertias, delay)."""
    return margins_table(widths, [setting.period_s], motor_time_constants, functions, parameters=setting.nominal,
                         plant=setting.plant, gains=setting.gains, axes=axes, delay_samples=setting.delay_samples,
                         motor_held=False)


# ---- the co-simulation as the judge --------------------------------------------------------------------------
def flight_assignments(setting: LoopSetting, switching: str, width: float | None, tau_m: float,
                       excitation_rad: float = EXCITATION_RAD) -> dict[str, object]:
    """The values that fly the system's loop at one point of the analysis (roll started `excitation_rad` off).

    Raises:
        InputError: for tau_m > 0 in a system without a motor block.
    """
    values: dict[str, object] = {f"{setting.attitude}.switching": switching_name(switching)}
    if width is not None and switching_name(switching) != "sign":
        values[f"{setting.attitude}.width"] = width
    if setting.motors:
        values[f"{setting.motors}.tau_m"] = tau_m
    elif tau_m > 0.0:
        raise InputError(f"{setting.system.name} has no motor block: it cannot fly tau_m = {tau_m:g} s")
    if excitation_rad and setting.plant_component:
        values[f"{setting.plant_component}.phi0"] = excitation_rad
    return values


def can_fly(setting: LoopSetting, tau_m: float) -> bool:
    return tau_m == 0.0 or setting.motors is not None


def measured_regime(metrics: dict[str, Any], switching: str, width: float | None) -> str:
    """'diverged' | 'failed' (status), 'limit cycle' (sign), 'oscillates' (the roll sliding variable's ripple in
    the last quarter above OSCILLATION_SHARE w) or 'settles'."""
    status = metrics.get("status", "ok")
    if status != "ok":
        return str(status)
    if switching_name(switching) == "sign":
        return "limit cycle"
    amplitude = float(metrics.get("s_phi_ripple_amplitude_rad_s", math.nan))
    if not math.isfinite(amplitude) or width is None:
        return "unknown"
    return "oscillates" if amplitude > OSCILLATION_SHARE * width else "settles"


def agrees(predicted_stable: bool, regime: str) -> bool | None:
    """Does a flight's regime confirm the prediction? (None when the flight did not say: failed, unknown.)"""
    if regime in ("oscillates", "diverged", "limit cycle"):
        return not predicted_stable
    if regime == "settles":
        return predicted_stable
    return None


@dataclass
class Flight:
    switching: str
    width: float | None
    tau_m: float
    metrics: dict[str, Any] = field(default_factory=dict)

    @property
    def regime(self) -> str:
        return measured_regime(self.metrics, self.switching, self.width)


def fly(setting: LoopSetting, points: Sequence[tuple[str, float | None, float]], *,
        parameters: dict[str, object] | None = None, stop_time: float = FLIGHT_S, executor: str = "serial",
        workers: int | None = None, on_flight: Callable[[Flight], None] | None = None) -> list[Flight]:
    """Fly (switching, width, tau_m) points of the system's loop through the study executors and measure each.

    Raises:
        InputError: for a point the system cannot fly (tau_m > 0 without a motor block) or bad parameters.
    """
    cases = []
    for i, (switching, width, tau) in enumerate(points):
        values = {**dict(parameters or {}), **flight_assignments(setting, switching, width, tau)}
        cases.append({"index": i, "id": f"flight{i}", "assignments": values})
    settings = {"stop_time": stop_time, "step": setting.step_s, "algorithm": "ordered", "origin": "analyze",
                "metrics": ["s_phi_ripple_amplitude_rad_s", "s_phi_ripple_frequency_hz", "rmse_phi_rad",
                            "rotor_ripple_amplitude_rad_s", "rotor_ripple_frequency_hz"]}
    flights = [Flight(s, w, t) for s, w, t in points]

    def done(row: dict[str, Any]) -> None:
        flight = flights[row["case"]]
        flight.metrics = row
        if on_flight is not None:
            on_flight(flight)

    if cases:
        execute(pack_system(setting.system), cases, settings, done, executor=executor,
                workers=min(workers or 2, len(cases)))
    return flights


def attach_measurements(rows: list[dict[str, Any]], flights: Sequence[Flight]) -> None:
    """Write each sign flight's measured limit cycle into the roll rows of margins.csv with its tau_m."""
    for flight in flights:
        if switching_name(flight.switching) != "sign" or flight.metrics.get("status") != "ok":
            continue
        for row in rows:
            if row["axis"] == "roll" and row["switching"] == "sign" and row["tau_m"] == flight.tau_m:
                row["measured_cycle_amplitude_rad_s"] = flight.metrics["s_phi_ripple_amplitude_rad_s"]
                row["measured_cycle_frequency_hz"] = flight.metrics["s_phi_ripple_frequency_hz"]


# ---- the loop gain measured by injection (model §18) -------------------------------------------------------------
#: the columns of injection.csv, in order
INJECTION_COLUMNS: tuple[str, ...] = (
    "axis", "switching", "width", "period_s", "tau_m", "delay_samples",
    "crossover_rad_s", "measured_crossover_rad_s", "phase_margin_deg", "measured_phase_margin_deg",
    "measured_gain_db", "measured_phase_deg", "predicted_phase_deg", "amplitude_Nm", "s_peak_rad_s", "inside_layer",
)


def injection_rows(setting: LoopSetting, rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """For every stable roll row of margins.csv with a gain crossover: the loop gain measured there by injecting
    a sinusoid at the actuator of the FMI-free loop (`injection.measure_loop_gain`: measured_gain_db and
    measured_phase_deg at the predicted crossover_rad_s) and the crossover and phase margin found from injections
    alone (`injection.measured_crossover`), next to the predictions. Sign rows and unstable ones are left out
    (no linear loop to measure)."""
    out = []
    for r in rows:
        if r["axis"] != "roll" or r["switching"] == "sign" or not r["stable"] or not math.isfinite(r["crossover_rad_s"]):
            continue
        loop = axis_loop("roll", r["switching"], r["width"], r["period_s"], r["tau_m"], parameters=setting.nominal,
                         plant=setting.plant, gains=setting.gains["roll"], delay_samples=r["delay_samples"],
                         motor_held=r["motor_held"])
        at = measure_loop_gain(loop, r["crossover_rad_s"], parameters=setting.nominal)
        found = measured_crossover(loop, parameters=setting.nominal)
        out.append({"axis": "roll", "switching": r["switching"], "width": r["width"], "period_s": r["period_s"],
                    "tau_m": r["tau_m"], "delay_samples": r["delay_samples"], "crossover_rad_s": r["crossover_rad_s"],
                    "measured_crossover_rad_s": found.crossover_rad_s, "phase_margin_deg": r["phase_margin_deg"],
                    "measured_phase_margin_deg": found.phase_margin_deg, "measured_gain_db": at.measured_gain_db,
                    "measured_phase_deg": at.measured_phase_deg, "predicted_phase_deg": at.predicted_phase_deg,
                    "amplitude_Nm": at.amplitude_Nm, "s_peak_rad_s": max(at.s_peak_rad_s, found.measurement.s_peak_rad_s),
                    "inside_layer": at.inside_layer and found.measurement.inside_layer})
        log.info("analyze: injected %s w=%g tau_m=%g: crossover %.4g rad/s (predicted %.4g), PM %.3f deg (%.3f)",
                 r["switching"], r["width"], r["tau_m"], found.crossover_rad_s, r["crossover_rad_s"],
                 found.phase_margin_deg, r["phase_margin_deg"])
    return out


@dataclass
class Analysis:
    """What `quadcosim analyze` computed: the loop, margins.csv's rows, the checking flights and, with
    `inject`, the loop gain measured by injection (the rows of injection.csv)."""

    setting: LoopSetting
    widths: list[float]
    motor_time_constants: list[float]
    rows: list[dict[str, Any]]
    flights: list[Flight]
    injections: list[dict[str, Any]] = field(default_factory=list)


def _positive_grid(values: Iterable[float] | None, default: Sequence[float], own: float, option: str,
                   allow_zero: bool) -> list[float]:
    chosen = list(values) if values else [*default, own]
    for v in chosen:
        if not math.isfinite(v) or v < 0.0 or (v == 0.0 and not allow_zero):
            raise InputError(f"{option}: {v:g} is not a {'non-negative' if allow_zero else 'positive'} number")
    return sorted(set(chosen))


def analyze(path: Path, *, parameters: dict[str, object] | None = None, widths: Iterable[float] | None = None,
            motor_time_constants: Iterable[float] | None = None, functions: Sequence[str] = SWITCHING,
            flights: bool = True, stop_time: float = FLIGHT_S, executor: str = "serial", workers: int | None = None,
            on_flight: Callable[[Flight], None] | None = None, inject: bool = False) -> Analysis:
    """The margins of the system's loop over `widths` x `motor_time_constants` (every axis and function), with
    `flights` the sign limit cycle measured at every tau_m the system can fly, and with `inject` the roll loop
    gain at crossover measured by sinusoid injection for the system's smooth function (`injection_rows`).

    Raises:
        InputError: for a bad option or parameter, or a system without the ISMC.
    """
    names = [switching_name(f) for f in functions]
    with load_system(path) as system:
        setting = loop_setting(system, parameters)
    for note in setting.notes:
        log.warning("analyze: %s", note)
    grid_w = _positive_grid(widths, DEFAULT_WIDTHS, setting.width, "--widths", allow_zero=False)
    grid_t = _positive_grid(motor_time_constants, DEFAULT_MOTOR_TIME_CONSTANTS, setting.tau_m,
                            "--motor-time-constants", allow_zero=True)
    rows = margins_rows(setting, grid_w, grid_t, names)
    measured: list[Flight] = []
    if flights and "sign" in names:
        points = [("sign", None, t) for t in grid_t if can_fly(setting, t)]
        skipped = [t for t in grid_t if not can_fly(setting, t)]
        if skipped:
            log.info("analyze: %s has no motor block; the sign limit cycle is measured at tau_m = 0 only",
                     setting.system.name)
        measured = fly(setting, points, parameters=parameters, stop_time=stop_time, executor=executor,
                       workers=workers, on_flight=on_flight)
        attach_measurements(rows, measured)
    injections: list[dict[str, Any]] = []
    if inject:
        smooth = setting.switching if setting.switching != "sign" else "sat"
        injections = injection_rows(setting, [r for r in rows if r["switching"] == smooth])
    return Analysis(setting, grid_w, grid_t, rows, measured, injections)
