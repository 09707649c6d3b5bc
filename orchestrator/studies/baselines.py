"""The fair baselines' design steps and their linear checks (model §16, §21, §22).

* `design_lqg`: the LQG's gains for a system's own plant inertias, motor time constant and sensors (read from
  the system, with its parameter sets and any overrides) and stated weights, through `fmus.core.lqg.design`;
  `quadcosim design lqg` writes them as a parameter set. The design's poles and the margins of the loop broken at
  the actuator come with it.
* `axis_controller`: the implemented LQG law of one axis (`fmus.core.lqg`'s functions) as a linear state-space
  system, found by probing those functions (they are affine): what the margins and the tests use, so that they
  judge the code and not a transcription of it.
* `pid_family`: the bandwidth-matched PID of model §16 over a range of lambda, as the levels of a sweep axis.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from fmus.attitude.lqg_attitude_controller import design_for
from fmus.core import lqg
from fmus.core.parameters import AxisIsmcGains
from fmus.core.pid_attitude import lambda_gains

from ..engine.system import System
from ..project import load_system
from ..errors import InputError
from .analysis import _component_with, _typed, _value
from .linear import LoopMargins, system_margins

log = logging.getLogger(__name__)

AXES = ("phi", "theta", "psi")
AXIS_LABELS = ("roll", "pitch", "yaw")
#: the parameters the LQG's design reads, per block (found in a system by these names)
PLANT_PARAMETERS = ("Ix", "Iy", "Iz")
MOTOR_PARAMETERS = ("tau_m",)
SENSOR_PARAMETERS = ("sigma_attitude", "sigma_gyro", "bias_walk_gyro", "bias_walk_attitude", "delay_attitude",
                     "delay_gyro", "sample_period_attitude", "sample_period_gyro")


@dataclass(frozen=True)
class LqgDesignResult:
    """A design of the LQG (model §21) for one system, with what it was read from and how the loop comes out."""

    design: lqg.LqgDesign
    system: Path | None  # None: the blocks' defaults
    sources: dict[str, str]  # 'plant', 'motors', 'sensors', 'controller' -> the component read (or a note)
    lqr_poles: tuple[np.ndarray, ...]  # per axis, eig(A - B K) [z-plane]
    filter_poles: tuple[np.ndarray, ...]  # per axis, eig(A - A L C) of the filter's prediction error
    margins: tuple[LoopMargins, ...]  # per axis, the loop broken at the actuator (plant, delay and the law)
    notes: tuple[str, ...] = field(default=())
    file: Path | None = None  # the parameter set written, if any

    def poles_rad_s(self, axis: int = 0) -> np.ndarray:
        """The design's poles of an axis as continuous-time equivalents ln(z)/Tc [1/s], slowest first."""
        z = np.concatenate([self.lqr_poles[axis], self.filter_poles[axis]]).astype(complex)
        s = np.log(z) / self.design.Tc
        return s[np.argsort(-s.real)]


def _read(system: System, typed: dict[str, object], component: str | None, names: Sequence[str]) -> dict[str, float] | None:
    if component is None:
        return None
    values: dict[str, float] = {}
    for n in names:
        v = _value(system, typed, component, n)
        if v is not None:
            values[n] = v
    return values


def design_lqg(path: Path | None, parameters: Mapping[str, object] | None = None,
               weights: lqg.LqgWeights | tuple[lqg.LqgWeights, lqg.LqgWeights, lqg.LqgWeights] = lqg.LqgWeights(),
               noise: lqg.LqgNoise = lqg.LqgNoise()) -> LqgDesignResult:
    """Design the LQG for the system at `path` (its QuadrotorPlant's inertias, MotorDynamics' tau_m and
    SensorModel's noise and delays, with `parameters` 'Component.variable' -> value applied), or for the
    blocks' defaults when `path` is None.

    Parameters: `weights` Bryson's tolerances, one for every axis or one per axis; `noise` the filter's
    disturbance and torque-error weights (its sensor figures are replaced by the system's).
    Returns: the LqgDesignResult. Raises: InputError for a system without a QuadrotorPlant or a SensorModel, or
    a design that cannot be made (a bad tolerance, delays that differ, sensors slower than Tc), naming why.
    """
    per_axis = weights if isinstance(weights[0], lqg.LqgWeights) else (weights,) * 3
    notes: list[str] = []
    motors: dict[str, float] | None
    sensors: dict[str, float] | None
    if path is None:
        from fmus.blocks import block_class

        def starts(name: str) -> dict[str, float]:
            return {v.name: float(v.start) for v in block_class(name).VARIABLES if v.causality == "parameter"}

        plant, motors, sensors = starts("QuadrotorPlant"), starts("MotorDynamics"), starts("SensorModel")
        Tc = starts("LqgAttitudeController")["Tc"]
        sources = {"plant": "QuadrotorPlant defaults", "motors": "MotorDynamics defaults",
                   "sensors": "SensorModel defaults", "controller": f"Tc = {Tc:g} s"}
    else:
        with load_system(path) as system:
            typed = _typed(system, dict(parameters or {}))
            plant_name = _component_with(system, "Ix", "Iy", "Iz", "input_mode")
            if plant_name is None:
                raise InputError(f"{path}: no QuadrotorPlant (a component with Ix, Iy, Iz and input_mode): the LQG "
                                 "is designed for the plant's inertias")
            motor_name = _component_with(system, "tau_m", "Omega1_cmd")
            sensor_name = _component_with(system, "delay_gyro", "delay_attitude")
            controller = "AttitudeController" if "AttitudeController" in system.models else None
            plant = _read(system, typed, plant_name, PLANT_PARAMETERS) or {}
            motors = _read(system, typed, motor_name, MOTOR_PARAMETERS)
            sensors = _read(system, typed, sensor_name, SENSOR_PARAMETERS)
            tc = _value(system, typed, controller, "Tc") if controller else None
            Tc = tc if tc is not None else 1e-3
            sources = {"plant": plant_name, "motors": motor_name or "none (tau_m = 0)",
                       "sensors": sensor_name or "none", "controller": f"{controller or 'none'} (Tc = {Tc:g} s)"}
        if motor_name is None:
            notes.append("no MotorDynamics: designed for rotors that reach their command at once (tau_m = 0)")
    if sensors and sensors.get("bias_walk_attitude", 0.0):
        notes.append("the attitude sensor's bias walk is not modelled by the filter")
    try:
        d = design_for(plant, motors, sensors, Tc, per_axis, noise)
    except ValueError as error:
        raise InputError(f"{path or 'the default blocks'}: cannot design the LQG: {error}") from None
    lqr_poles, filter_poles = zip(*(design_poles(d, i) for i in range(3)))
    margins = tuple(axis_margins(d, i) for i in range(3))
    for note in notes:
        log.warning("design lqg: %s", note)
    return LqgDesignResult(d, path, sources, lqr_poles, filter_poles, margins, tuple(notes))


def design_poles(d: lqg.LqgDesign, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """(eig(A - B K), eig(A - A L C)): the poles the design places for an axis, in the z-plane. By the separation
    principle the closed loop has these and, with a delay of D samples, 3 D more at z = 0 (the delay lines)."""
    g = d.gains[axis]
    a, b = (np.array(m) for m in lqg.lqr_model(d.tau_m, d.Tc))
    k = np.array([[g.k_e, g.k_e_dot, g.k_m, g.k_int]])
    bias = d.noise.bias_walk > 0.0
    ak, ck = (np.array(m) for m in lqg.kalman_model(d.tau_m, d.Tc, bias))
    gain = np.array([[g.l_a_angle, g.l_a_gyro], [g.l_w_angle, g.l_w_gyro], [g.l_m_angle, g.l_m_gyro],
                     [g.l_b_angle, g.l_b_gyro]])[:len(ak)]
    return np.linalg.eigvals(a - b @ k), np.linalg.eigvals(ak - ak @ gain @ ck)


# ---- the implemented law as a linear system ------------------------------------------------------------------
def linearise(step: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]], n_state: int,
              n_input: int, size: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of an affine map z, y -> (out, z_next) = (C z + D y + c0, A z + B y + a0), by central
    differences (exact up to round-off for an affine map)."""
    def columns(which: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        dz, dout = [], []
        for i in range(n):
            delta = np.zeros(n)
            delta[i] = size
            z0, y0 = np.zeros(n_state), np.zeros(n_input)
            if which == 0:
                plus, minus = step(z0 + delta, y0), step(z0 - delta, y0)
            else:
                plus, minus = step(z0, y0 + delta), step(z0, y0 - delta)
            dout.append((plus[0] - minus[0]) / (2 * size))
            dz.append((plus[1] - minus[1]) / (2 * size))
        return np.array(dz).T.reshape(n_state, n), np.array(dout).T.reshape(-1, n)

    A, C = columns(0, n_state)
    B, D = columns(1, n_input)
    return A, B, C, D


def axis_controller(d: lqg.LqgDesign, axis: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The LQG law of one axis, per unit inertia, about a reference at rest (a_d = 0): state z = (the filter's
    a, w, m, b, the error integral, the D commands in flight), input y = (measured angle, measured rate), output
    the command u [rad/s^2]. It runs `fmus.core.lqg`'s own axis functions."""
    g = d.gains[axis]
    model = lqg.axis_model(d.tau_m, d.Tc)
    delay = round(d.delay / d.Tc)

    def step(z: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a, w, m, b, integral = (float(v) for v in z[:5])
        s = lqg.AxisFilterState(a, w, m, b, integral, tuple(float(v) for v in z[5:]))
        filtered, present = lqg.axis_update(s, float(y[0]), float(y[1]), g, model)
        u = lqg.axis_command(present[0], present[1], present[2], 0.0, s.integral, g)
        nxt = lqg.axis_next(s, filtered, u, present[0], model, d.Tc)
        return np.array([u]), np.array([nxt.a, nxt.w, nxt.m, nxt.b, nxt.integral, *nxt.commands])

    return linearise(step, 5 + delay, 2)


def axis_plant(tau_m: float, Tc: float, delay: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of one axis per unit inertia with its sensors: x = (a, w, m) and, with a delay of D samples, the
    D past measurements of (a, w); the output is the measurement D samples old."""
    m = lqg.axis_model(tau_m, Tc)
    n = 3 + 2 * delay
    A = np.zeros((n, n))
    A[:3, :3] = np.array(m.a)
    B = np.zeros((n, 1))
    B[:3, 0] = m.b
    C = np.zeros((2, n))
    if delay == 0:
        C[0, 0], C[1, 1] = 1.0, 1.0
    else:  # a shift register of (a, w): slot j holds the measurement j + 1 samples old
        A[3, 0], A[4, 1] = 1.0, 1.0
        for j in range(1, delay):
            A[3 + 2 * j, 1 + 2 * j], A[4 + 2 * j, 2 + 2 * j] = 1.0, 1.0
        C[0, 1 + 2 * delay], C[1, 2 + 2 * delay] = 1.0, 1.0
    return A, B, C


def broken_loop(d: lqg.LqgDesign, axis: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of the loop broken at the actuator: input the command injected there [rad/s^2], output minus what
    the law commands back, so that the closed loop is 1 + L = 0 (strictly proper: the plant does not feed
    through)."""
    Ap, Bp, Cp = axis_plant(d.tau_m, d.Tc, round(d.delay / d.Tc))
    Ac, Bc, Cc, Dc = axis_controller(d, axis)
    n, m = len(Ap), len(Ac)
    A = np.zeros((n + m, n + m))
    A[:n, :n] = Ap
    A[n:, :n] = Bc @ Cp
    A[n:, n:] = Ac
    B = np.vstack([Bp, np.zeros((m, 1))])
    C = -np.hstack([Dc @ Cp, Cc])
    return A, B, C


def axis_margins(d: lqg.LqgDesign, axis: int) -> LoopMargins:
    """Gain, phase and delay margins, crossover and sensitivity peak of an axis's loop (`broken_loop`)."""
    import control

    A, B, C = broken_loop(d, axis)
    return system_margins(control.ss(A, B, C, np.zeros((1, 1)), d.Tc))


def closed_loop_poles(d: lqg.LqgDesign, axis: int) -> np.ndarray:
    """The z-plane poles of an axis's closed loop: the implemented law on the axis model with its sensors."""
    A, B, C = broken_loop(d, axis)
    return np.linalg.eigvals(A - B @ C)


# ---- the PID family over lambda (model §16) ---------------------------------------------------------------------
def pid_family(lambdas: Sequence[float], component: str = "AttitudeController",
               surfaces: Sequence[AxisIsmcGains] | None = None,
               derivative: Mapping[str, Any] | None = None) -> dict[str, dict[str, object]]:
    """The PidAttitudeController at each lambda [1/s] as the levels of a sweep axis: label -> 'Component.name'
    -> value. Each level is the ISMC's linear law at that gain (model §16: kD = k1 + lambda, kP = k2 + lambda k1,
    kI = lambda k2 on the ISMC's surfaces, the drifts cancelled) with the ISMC's desired-angle derivative filter,
    so the family passes through the matched PID at lambda = lambda2 + lambda1/w (105 1/s for Table 2, w = 0.01).

    Parameters: `surfaces` the (k1, k2) of roll, pitch and yaw (default: the ISMC block's); `derivative` the
    derivative filter's parameters (default: the ISMC block's derivative_mode, zeta_f and yaw_ff, and the realistic
    world's omega_f, REALISTIC_OMEGA_F: the family flies in the sensed loop, model §20).
    Raises: InputError for a lambda <= 0.
    """
    from fmus.blocks import block_class
    from fmus.core.derivative_filter import REALISTIC_OMEGA_F

    ismc = {v.name: v.start for v in block_class("IsmcAttitudeController").VARIABLES}
    if surfaces is None:
        surfaces = [AxisIsmcGains(float(ismc[f"k1_{a}"]), float(ismc[f"k2_{a}"])) for a in AXES]
    filter_values = dict(derivative) if derivative is not None else {
        **{n: ismc[n] for n in ("derivative_mode", "zeta_f", "yaw_ff")}, "omega_f": REALISTIC_OMEGA_F}
    levels: dict[str, dict[str, object]] = {}
    for lam in lambdas:
        try:
            gains = [lambda_gains(s, float(lam)) for s in surfaces]
        except ValueError as error:
            raise InputError(f"pid family: {error}") from None
        level: dict[str, object] = {f"{component}.drift_ff": True}
        for axis, g in zip(AXES, gains):
            level.update({f"{component}.kP_{axis}": g.kP, f"{component}.kD_{axis}": g.kD,
                          f"{component}.kI_{axis}": g.kI})
        level.update({f"{component}.{n}": v for n, v in filter_values.items()})
        levels[f"PID lambda={lam:g}"] = level
    return levels


def matched_lambda() -> float:
    """lambda2 + lambda1 c/w of the ISMC block's defaults (105 1/s): where the PID family meets the matched PID."""
    from fmus.blocks import block_class
    from fmus.core.pid_attitude import linear_layer_slope

    ismc = {v.name: v.start for v in block_class("IsmcAttitudeController").VARIABLES}
    return float(ismc["lambda2_phi"]) + float(ismc["lambda1_phi"]) * linear_layer_slope(
        int(ismc["switching"]), float(ismc["width"]))



def lqg_parameter_set(result: LqgDesignResult, component: str = "AttitudeController") -> bytes:
    """The design as an SSP parameter set (.ssv) of the LqgAttitudeController: every parameter, the design's gains,
    inertias, tau_m, delay and Tc, the rest at the block's defaults; its description says what it was made from."""
    from fmus.attitude.lqg_attitude_controller import LqgAttitudeController, design_description, parameter_values

    from ..project.writers import parameter_set

    return parameter_set(component, LqgAttitudeController.VARIABLES, parameter_values(result.design),
                         description=design_description(result.design))
