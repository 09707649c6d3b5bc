"""Black-box margins: the loop gain measured through the co-simulation, by the LoopInjection block (model §18).

The FMI-free `injection` adds d sin(w t_k) to the torque inside its own loop of our laws; here the LoopInjection
FMU adds it between whatever attitude controller a system has and the allocator, and the loop gain at w is
read from the co-simulation's results: L = -U_c / U_applied, the single-frequency Fourier coefficients of the
block's input (the controller's command, u_applied - d) and output (what reaches the allocator) over whole periods after a
settling time (`injection._fourier`, the same fit). Nothing of the controller's equations is used, so it
measures a controller that is only an FMU.

The loop is flown about hover with the position loop open, as the linear model has it (`HOVER`): the reference
at rest at the origin and no horizontal position feedback, so the desired angles stay 0 and only the injected
axis moves. The gain crossover (|L| = 1) and the phase crossover (arg L = -180 deg) are found by secant
iterations on the measurements alone; the phase and gain margins follow.
"""

from __future__ import annotations

import cmath
import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import project
from ..engine.simulation import Simulation
from ..engine.system import System
from ..errors import InputError
from .injection import _fourier, secant_on_log_w, window_samples

log = logging.getLogger(__name__)

#: the component the system's LoopInjection block is, and the axes it injects into (its `axis` codes)
INJECTION = "Injection"
AXIS_CODE = {"roll": 1, "pitch": 2, "yaw": 3}
_TORQUE = {"roll": "u2", "pitch": "u3", "yaw": "u4"}
#: about hover with the position loop open (the linear model's loop broken at the actuator): the reference at rest
#: at the origin, no horizontal position feedback (the desired roll and pitch stay 0), the plant's RK4 at 1e-4 s
HOVER: dict[str, object] = {"Reference.R": 0.0, "Reference.H": 0.0, "Reference.vc": 0.0, "Reference.Psi": 0.0,
                            **{f"PositionController.{k}_{a}": 0.0 for k in ("kP", "kD", "kI") for a in ("x", "y")},
                            "Plant.internal_step": 1e-4}
SETTLE_S = 1.0


@dataclass(frozen=True)
class CosimLoopGain:
    """L at one frequency, measured through the co-simulation."""

    omega_rad_s: float
    amplitude_Nm: float
    measured: complex  # -U_c / U_applied
    window_s: float
    settle_s: float

    @property
    def gain_db(self) -> float:
        return 20.0 * math.log10(abs(self.measured))

    @property
    def phase_deg(self) -> float:
        return math.degrees(cmath.phase(self.measured))


def cosim_loop_gain(system: System, omega_rad_s: float, amplitude_Nm: float, *, axis: str = "roll",
                    parameters: Mapping[str, object] | None = None, settle_s: float = SETTLE_S,
                    period_s: float = 1e-3, isolate: bool | tuple[str, ...] = False) -> CosimLoopGain:
    """Fly `system` (which has a LoopInjection component named Injection) about hover with d sin(w t_k) added to
    one axis's torque, and measure L(e^{jwTc}) = -U_c / U_applied from the block's inputs and outputs.

    Parameters: `parameters` on top of HOVER; `period_s` the injection's (and the controller's) sample period;
    `isolate` the FMUs run in a process of their own (RunSettings.isolate).
    Returns: the CosimLoopGain. Raises: InputError for a system without the block, an unknown axis, or a run that
    does not finish (its error names the component and the time)."""
    if INJECTION not in system.components:
        raise InputError(f"{system.origin.name}: no component {INJECTION!r} (a LoopInjection block between the "
                         "attitude controller and the allocator, as in ssp/RealisticInjection.ssd)")
    if axis not in AXIS_CODE:
        raise InputError(f"axis must be one of {', '.join(AXIS_CODE)} (got {axis!r})")
    if not 0.0 < omega_rad_s < math.pi / period_s:
        raise InputError(f"the frequency must be in (0, pi/Tc) = (0, {math.pi / period_s:g}) rad/s (got {omega_rad_s})")
    count = window_samples(omega_rad_s, period_s)
    first = int(round(settle_s / period_s))
    torque = _TORQUE[axis]
    values = {**HOVER, **dict(parameters or {}), f"{INJECTION}.axis": AXIS_CODE[axis],
              f"{INJECTION}.amplitude": amplitude_Nm, f"{INJECTION}.omega": omega_rad_s, f"{INJECTION}.Tc": period_s}
    settings = project.run_settings(stop_time=(first + count - 1) * period_s, step=period_s,
                                    record=[f"{INJECTION}.*"], overrides=values, isolate=isolate)
    with Simulation(system, settings) as sim:
        result = sim.run()
    if result.error is not None:
        raise result.error
    data = result.data
    t = np.asarray(data["time"])[first:first + count]
    applied = np.asarray(data[f"{INJECTION}.{torque}"])[first:first + count]
    commanded = applied - np.asarray(data[f"{INJECTION}.d"])[first:first + count]  # the block's input, u_c
    L = -_fourier(t, commanded, omega_rad_s) / _fourier(t, applied, omega_rad_s)
    log.debug("co-simulated injection at %g rad/s: |L| %.5g, phase %.3f deg", omega_rad_s, abs(L),
              math.degrees(cmath.phase(L)))
    return CosimLoopGain(omega_rad_s, amplitude_Nm, complex(L), count * period_s, settle_s)


def _secant(measure: Callable[[float], CosimLoopGain], target: Callable[[CosimLoopGain], float], start: float,
            top: float, tolerance: float, max_iterations: int, what: str) -> tuple[float, CosimLoopGain, int]:
    """The frequency where target(measure(w)) = 0 (injection.secant_on_log_w). Raises: RuntimeError if none."""
    found = secant_on_log_w(measure, target, start, top, tolerance, max_iterations)
    if found is None:
        raise RuntimeError(f"no {what} found from {start:g} rad/s in {max_iterations} co-simulated injections")
    return found


@dataclass(frozen=True)
class CosimMargins:
    """The margins of the loop broken at the actuator, from co-simulated injections alone."""

    crossover_rad_s: float  # |L| = 1
    phase_margin_deg: float  # 180 + arg L there
    phase_crossover_rad_s: float  # arg L = -180 deg
    gain_margin_db: float  # -20 log10 |L| there
    runs: int


def cosim_margins(path: str | Path, amplitude: Callable[[float], float], *, axis: str = "roll",
                  parameters: Mapping[str, object] | None = None, start_rad_s: float = 100.0,
                  phase_start_rad_s: float | None = None, period_s: float = 1e-3, tolerance: float = 1e-4,
                  max_iterations: int = 10, isolate: bool | tuple[str, ...] = False) -> CosimMargins:
    """The gain and phase margins of `path`'s loop measured through the co-simulation (`cosim_loop_gain` at each
    iterate; `amplitude(w)` the injected torque [N m] at w, small enough to keep a smooth law in its linear
    region). The search starts at `start_rad_s` (the gain crossover) and `phase_start_rad_s` (default three times
    the crossover found).

    Raises: InputError as `cosim_loop_gain`; RuntimeError when an iteration does not converge."""
    from ..engine.system import load_system

    with load_system(project.system_path(path)) as system:
        def measure(w: float) -> CosimLoopGain:
            return cosim_loop_gain(system, w, amplitude(w), axis=axis, parameters=parameters, period_s=period_s,
                                   isolate=isolate)

        top = math.pi / period_s
        wc, at_c, n1 = _secant(measure, lambda m: math.log(abs(m.measured)), start_rad_s, top, tolerance,
                               max_iterations, "gain crossover")

        # arg(-L): 0 where L is a negative real (arg L = -180 deg), decreasing through it as w grows
        wp, at_p, n2 = _secant(measure, lambda m: cmath.phase(-m.measured), phase_start_rad_s or 3.0 * wc, top,
                               tolerance, max_iterations, "phase crossover")
    return CosimMargins(wc, 180.0 + at_c.phase_deg, wp, -at_p.gain_db, n1 + n2)
