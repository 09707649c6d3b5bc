"""The loop gain at the actuator measured by sinusoid injection (model §18's cross-check of `linear`).

One attitude axis is flown about hover with a constant reference (zero attitude, hover thrust; the position
loop is open, as in the linear model, where the desired angle is a feed-forward that does not enter the loop
broken at the actuator) and a small sinusoid is added to the torque the law commands, at the point where
`linear.open_loop` breaks the loop:

    u_applied[k] = u_c[k] + d sin(w t_k)        (held over [t_k, t_k+1), like every command)

Then u_applied = u_c + d and u_c = -L u_applied, so L(e^{jwTc}) = -U_c / U_applied, where U_c and U_applied
are the single-frequency Fourier coefficients of the sampled sequences at w over whole periods after a
settling time. The coefficients are the least-squares fit of sin, cos, a constant and a ramp over the window
(for a sinusoid over whole periods that is the Fourier correlation; the constant and the ramp keep what is
left of the slow closed-loop mode, -0.44 rad/s with Table 2, from leaking into it).

The run is the real code, without FMI: the ISMC of `fmus/core/ismc.py` (its switching function, width,
integral and the measured Euler rates), the allocator and the motors of the realistic loop
(`fmus/core/realistic_loop.actuate`: the command latched each period and the plant handed its RMS speed over
the period, as `MotorDynamics` does, or with `motor_held` the speed at t_k held) and the nonlinear plant of
`fmus/core/plant.py` integrated by RK4. Nothing of `linear` is used to produce the measurement, so the
comparison checks the model's assumptions: the linearisation inside the boundary layer (|s| < w must hold:
`LoopGainMeasurement.inside_layer`), the double integrator per unit inertia, the ZOH, the delay, and the
motor as a lag on the torque (the rotor speeds linearised about hover; the RMS-held motor as the continuous
lag behind a ZOH).
"""

from __future__ import annotations

import cmath
import logging
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TypeVar

import numpy as np

from fmus.core.ismc import IsmcInputs, IsmcState, ismc_parameters, ismc_step
from fmus.core.mixer import from_speeds
from fmus.core.motor import motor_parameters
from fmus.core.parameters import QuadrotorParameters
from fmus.core.plant import Forcing, advance, euler_rates, plant_model
from fmus.core.realistic_loop import actuate

from .linear import TABLE1, AxisLoop, frequency_response, open_loop

log = logging.getLogger(__name__)

#: default injected amplitude as a share of the width: the predicted |s| = share * w (see `default_amplitude`).
#: sat is linear on the whole layer; tanh and erf bend by (|s|/w)^2 / 3 (a gain error of about (|s|/w)^2 / 4 in
#: the describing function), quasi s/(|s| + w) at once by |s|/w (about 0.85 |s|/w): smaller shares for them
LAYER_SHARE: dict[str, float] = {"sat": 0.3, "tanh": 0.03, "erf": 0.03, "quasi": 0.003}
#: default settling time [s] before the window: 5 time constants of the -4.56 rad/s mode of Table 2 ...
SETTLE_S = 1.0
#: ... doubled (up to MAX_SETTLE_S) while the estimates over the two halves of the window differ by more than this
SETTLED = 1e-4
MAX_SETTLE_S = 16.0
#: default number of whole periods in the window (at least MIN_WINDOW_S of it)
PERIODS = 10
MIN_WINDOW_S = 0.5
#: runs at most this many more times with the default amplitude resized on the measured |s|
RESIZE_TRIES = 2
#: the plant's RK4 step [s]
INTERNAL_STEP_S = 1e-4
#: which torque and which attitude each axis uses: index in (u2, u3, u4), in (phi, theta, psi) and the inertia
_AXIS_INDEX = {"roll": 0, "pitch": 1, "yaw": 2}
_INERTIA = {"roll": "Ix", "pitch": "Iy", "yaw": "Iz"}


@dataclass(frozen=True)
class LoopGainMeasurement:
    """L at one frequency, measured by injection and predicted by `linear.open_loop`."""

    omega_rad_s: float
    amplitude_Nm: float  # d, the injected torque's amplitude
    measured: complex  # -U_c / U_applied
    predicted: complex  # L(e^{j w Tc}) of linear.open_loop
    s_peak_rad_s: float  # max |s| of the axis over the window
    width: float  # the boundary-layer width w [rad/s]
    window_s: float  # the length of the window (whole periods)
    settle_s: float
    settling_error: float  # |L(first half of the window) - L(second half)| / |L|: what is left of the transient

    @property
    def inside_layer(self) -> bool:
        """|s| < w over the window: the switching function was linear, the measurement is of the linear loop."""
        return self.s_peak_rad_s < self.width

    @property
    def measured_gain_db(self) -> float:
        return 20.0 * math.log10(abs(self.measured))

    @property
    def predicted_gain_db(self) -> float:
        return 20.0 * math.log10(abs(self.predicted))

    @property
    def measured_phase_deg(self) -> float:
        return math.degrees(cmath.phase(self.measured))

    @property
    def predicted_phase_deg(self) -> float:
        return math.degrees(cmath.phase(self.predicted))

    @property
    def gain_ratio(self) -> float:
        """|measured| / |predicted| (1 = agreement)."""
        return abs(self.measured) / abs(self.predicted)

    @property
    def phase_error_deg(self) -> float:
        """arg(measured / predicted) in (-180, 180] (0 = agreement)."""
        return math.degrees(cmath.phase(self.measured / self.predicted))


def default_amplitude(loop: AxisLoop, omega_rad_s: float, share: float | None = None) -> float:
    """d [N m] that keeps |s| near share * w (default: LAYER_SHARE of the loop's function). Inside the layer the
    law makes s' = -lambda s + d/I (instant actuator, continuous time), so |s| = (d/I) / |jw + lambda|. With a
    motor lag the actual |s| differs (twice as much at crossover with tau_m = 20 ms, more near a resonance);
    `measure_loop_gain` resizes on the measured |s| and reports it (`s_peak_rad_s`)."""
    share = LAYER_SHARE[loop.switching] if share is None else share
    return share * loop.width * loop.inertia_nominal * abs(complex(loop.lambda_eff, omega_rad_s))


M = TypeVar("M")  # what one injection run measures


def window_samples(omega_rad_s: float, period_s: float, periods: int = PERIODS) -> int:
    """The samples of period_s in the measuring window at omega_rad_s: `periods` whole periods, more whole
    periods where those last less than MIN_WINDOW_S."""
    window = max(periods * 2.0 * math.pi / omega_rad_s, MIN_WINDOW_S)
    window = math.ceil(window * omega_rad_s / (2.0 * math.pi)) * 2.0 * math.pi / omega_rad_s  # whole periods
    return int(round(window / period_s))


def secant_on_log_w(measure: Callable[[float], M], target: Callable[[M], float], start: float, top: float,
                    tolerance: float, max_iterations: int) -> tuple[float, M, int] | None:
    """Secant iterations on log w for target(measure(w)) = 0 from `start` (kept below 0.9 `top`), the first
    slope -1 (|L| ~ 1/w near a rate feedback's crossover), a slope that is not negative replaced by -1.

    Returns: (w, its measurement, the iterations), or None when `max_iterations` do not reach `tolerance`."""
    w = min(start, 0.9 * top)
    m = measure(w)
    previous: tuple[float, float] | None = None
    for i in range(1, max_iterations + 1):
        g = target(m)
        if abs(g) < tolerance:
            return w, m, i
        slope = -1.0 if previous is None else (g - previous[1]) / (math.log(w) - previous[0])
        if not slope < 0.0:
            slope = -1.0
        previous = (math.log(w), g)
        w = min(math.exp(math.log(w) - g / slope), 0.9 * top)
        m = measure(w)
    return None


def _fourier(t: np.ndarray, y: np.ndarray, omega: float) -> complex:
    """The complex amplitude Y of y = Im(Y e^{jwt}) + c0 + c1 t (least squares; over whole periods, the
    single-frequency Fourier correlation)."""
    M = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t), t - t.mean()])
    (a, b, _, _), *_ = np.linalg.lstsq(M, y, rcond=None)
    return complex(a, b)  # a sin + b cos = Im((a + jb) e^{jwt})


def _fly(loop: AxisLoop, omega_rad_s: float, amplitude: float, first: int, n: int,
         parameters: QuadrotorParameters, internal_step_s: float) -> tuple[np.ndarray, np.ndarray, float]:
    """n samples of the loop with amplitude sin(w t_k) [N m] added to the axis's torque: (u_c, u_applied, the
    peak |s| from sample `first` on)."""
    Tc = loop.period_s
    axis = _AXIS_INDEX[loop.axis]
    inertia = _INERTIA[loop.axis]
    nominal = replace(parameters, **{inertia: loop.inertia_nominal})
    true = replace(parameters, **{inertia: loop.inertia_true})
    gains = loop.gains
    ismc = ismc_parameters(nominal, gains, gains, gains, switching=loop.switching, width=loop.width, Tc=Tc)
    plant = plant_model(true)
    motors = motor_parameters(tau_m=loop.tau_m, Omega_max=true.Omega_max, period=Tc)

    hover = true.hover_rotor_speed_rad_s
    speeds = (hover,) * 4  # the motors' state
    held = from_speeds(*speeds, true.b, true.d, true.l, true.Omega_max)
    thrust = true.m * true.g
    x = (0.0,) * 12
    state = IsmcState()
    pipeline: deque[tuple[float, float, float]] = deque([(0.0, 0.0, 0.0)] * loop.delay_samples)
    commanded = np.empty(n)
    applied = np.empty(n)
    s_peak = 0.0
    for k in range(n):
        t = k * Tc
        rates = euler_rates(x, plant)
        out, state = ismc_step(state, IsmcInputs(x[6], x[7], x[8], *rates, 0.0, 0.0, 0.0, 0.0, 0.0, held.Omega_d),
                               ismc)
        torques = [out.u2, out.u3, out.u4]
        commanded[k] = torques[axis]
        torques[axis] += amplitude * math.sin(omega_rad_s * t)
        applied[k] = torques[axis]
        if k >= first:
            s_peak = max(s_peak, abs((out.s_phi, out.s_theta, out.s_psi)[axis]))
        pipeline.append((torques[0], torques[1], torques[2]))
        u2, u3, u4 = pipeline.popleft()
        _, ends, rms = actuate(speeds, thrust, u2, u3, u4, nominal, motors)
        delivered: tuple[float, float, float, float] = speeds if (loop.motor_held and loop.tau_m > 0.0) else rms
        rotor = from_speeds(*delivered, true.b, true.d, true.l, true.Omega_max)
        x = advance(x, Tc, Forcing(rotor.u1, rotor.u2, rotor.u3, rotor.u4, rotor.Omega_d), plant, internal_step_s)
        speeds, held = ends, rotor

    return commanded, applied, s_peak


def measure_loop_gain(loop: AxisLoop, omega_rad_s: float, amplitude_Nm: float | None = None, *,
                      settle_s: float | None = None, periods: int = PERIODS,
                      parameters: QuadrotorParameters = TABLE1,
                      internal_step_s: float = INTERNAL_STEP_S) -> LoopGainMeasurement:
    """Fly `loop`'s axis about hover with d sin(w t) added to its commanded torque and measure L(e^{jwTc}).

    Args:
        loop: the case (axis, gains, switching function and width, Tc, tau_m, delay, held motor, inertias) as
            `linear` describes it; the run implements each of these with the code's own functions.
        omega_rad_s: the injected frequency w [rad/s], below the Nyquist frequency pi/Tc.
        amplitude_Nm: d [N m]; by default `default_amplitude`, and if |s| then peaks above three times
            the intended share of w (the guess ignores motor and delay) the run is repeated with d scaled to
            bring it to the share (the loop is linear: |s| is proportional to d).
        settle_s: time [s] let pass before the window; by default SETTLE_S, doubled up to MAX_SETTLE_S while the
            estimates over the two halves of the window differ by more than SETTLED (a lightly damped loop).
        periods: whole periods in the window (more if they last less than MIN_WINDOW_S).
        parameters: the airframe's other parameters (mass, b, d, l, rotor limits); the axis's inertia is
            loop.inertia_true in the plant and loop.inertia_nominal in the controller.
        internal_step_s: the plant's RK4 step [s].

    Returns:
        The measured and the predicted L and the peak |s|, which should be below w (see `inside_layer`).

    Raises:
        ValueError: for sign (no linear gain), a continuous-time loop (nothing to sample), or a frequency
            that is not in (0, pi/Tc).
    """
    if loop.switching == "sign":
        raise ValueError("sign(s) has no linear loop gain to measure: use a smooth switching function")
    if not loop.discrete:
        raise ValueError("the injection runs the sampled loop: period_s must be > 0")
    Tc = loop.period_s
    if not 0.0 < omega_rad_s < math.pi / Tc:
        raise ValueError(f"the frequency must be in (0, pi/Tc) = (0, {math.pi / Tc:g}) rad/s (got {omega_rad_s})")
    count = window_samples(omega_rad_s, Tc, periods)
    settle = SETTLE_S if settle_s is None else settle_s

    def attempt(d: float, settle: float) -> tuple[complex, float, float]:
        """(L over the window, the two halves' relative disagreement, peak |s|)."""
        first = int(round(settle / Tc))
        commanded, applied, s_peak = _fly(loop, omega_rad_s, d, first, first + count, parameters, internal_step_s)
        t = np.arange(first, first + count) * Tc

        def gain(part: slice) -> complex:
            return -_fourier(t[part], commanded[first:][part], omega_rad_s) / \
                _fourier(t[part], applied[first:][part], omega_rad_s)

        half = count // 2
        whole, early, late = gain(slice(None)), gain(slice(None, half)), gain(slice(half, None))
        return whole, abs(early - late) / abs(whole), s_peak

    if amplitude_Nm is None:
        share = LAYER_SHARE[loop.switching]
        d = default_amplitude(loop, omega_rad_s, share)
        measured, spread, s_peak = attempt(d, settle)
        for _ in range(RESIZE_TRIES):  # the guess ignores the motor and the delay: resize on the measured |s|
            if s_peak <= min(3.0 * share, 0.9) * loop.width:
                break
            d *= share * loop.width / s_peak
            measured, spread, s_peak = attempt(d, settle)
    else:
        d = amplitude_Nm
        measured, spread, s_peak = attempt(d, settle)
    while settle_s is None and spread > SETTLED and 2.0 * settle <= MAX_SETTLE_S:
        # a lightly damped loop (small phase margin) is still ringing: the halves of the window disagree
        settle *= 2.0
        measured, spread, s_peak = attempt(d, settle)
    predicted = complex(frequency_response(open_loop(loop), [omega_rad_s])[0])
    result = LoopGainMeasurement(omega_rad_s, d, measured, predicted, s_peak, loop.width, count * Tc, settle, spread)
    log.debug("injection %s w=%g tau_m=%g at %g rad/s: |L| %.4g (predicted %.4g), phase %.2f deg (%.2f), "
              "|s| %.3g of w %.3g", loop.axis, loop.width, loop.tau_m, omega_rad_s, abs(measured), abs(predicted),
              result.measured_phase_deg, result.predicted_phase_deg, s_peak, loop.width)
    if not result.inside_layer:
        log.warning("injection at %g rad/s: |s| reached %.3g, outside the layer w = %.3g: the loop was not linear "
                    "(lower the amplitude)", omega_rad_s, s_peak, loop.width)
    return result


@dataclass(frozen=True)
class MeasuredCrossover:
    """The gain crossover found from injections alone, and what `linear` predicts there."""

    crossover_rad_s: float  # where |L_measured| = 1
    phase_margin_deg: float  # 180 + arg L_measured there
    measurement: LoopGainMeasurement  # the last injection, at crossover_rad_s
    iterations: int


def measured_crossover(loop: AxisLoop, start_rad_s: float | None = None, *, tolerance: float = 1e-4,
                       max_iterations: int = 8, **options) -> MeasuredCrossover:
    """The gain crossover and phase margin of the measured loop: secant iterations on log|L| against log w,
    each point one injection run (`measure_loop_gain`, with `options`), until |log |L|| < tolerance.

    Nothing of the linear model steers the search: it starts from `start_rad_s`, by default the law's kD,
    the crossover of the rate feedback kD/s alone. The loop must have a single gain crossover near there
    (the attitude loop does, for widths above the chattering onset).

    Raises:
        ValueError: as `measure_loop_gain`; RuntimeError if the iterations do not converge.
    """
    top = math.pi / loop.period_s if loop.discrete else math.inf
    found = secant_on_log_w(lambda w: measure_loop_gain(loop, w, **options), lambda m: math.log(abs(m.measured)),
                            loop.pid.kD if start_rad_s is None else start_rad_s, top, tolerance, max_iterations)
    if found is not None:
        w, m, i = found
        return MeasuredCrossover(w, 180.0 + m.measured_phase_deg, m, i)
    raise RuntimeError(f"no measured gain crossover found from {start_rad_s} rad/s in {max_iterations} injections")
