"""Linear analysis of the ISMC attitude loop (model §18): margins, poles, limit cycles and the sliding bounds.

Inside the boundary layer every smooth switching function is linear, sw(s) ~ c s / w (c = 1 for sat,
quasi and tanh, 2/sqrt(pi) for erf), and the ISMC of `fmus/core/ismc.py` is, per unit inertia, the
PID law u/I = ff - Kd e' - Kp e - Ki I with

    lambda = lambda2 + lambda1 c / w,   Kd = k1 + lambda,   Kp = k2 + lambda k1,   Ki = lambda k2

(this is the "matched PID" of model §16). The model here is what the code does, not a textbook idealisation:

* the law reads the measured angle and the measured rate (the plant's Euler-angle rate, or the gyro):
  there is no numerical derivative in the feedback path (the derivative filter only acts on the desired
  angle, i.e. on the feed-forward, which does not enter the loop broken at the actuator);
* the integral is I[k+1] = I[k] + Tc e[k] (forward Euler: I[k] holds the errors up to k-1);
* the torque computed at t_k is held over [t_k, t_k+1) (ZOH); with the `ordered` master there is no
  computation delay, with the `jacobi` master the attitude loop has one sample of delay
  (`delay_samples = 1`; measured: the onset moves from w = 5e-4 to 1e-3 at 1 ms, as predicted here);
* the motor (model §14) is a first-order lag 1/(tau_m s + 1) on the torque (the lag of each rotor speed,
  linearised about hover, is the lag of the torque it makes). Either the rotor speeds reach the plant
  continuously (a real airframe, `motor_held=False`), or, as in a co-simulation where the motor block
  has no direct feedthrough, its output is sampled and held over each communication step
  (`motor_held=True`: about Tc/2 of extra lag, and a whole sample of delay in the limit tau_m -> 0).

The loop is broken at the actuator: L = (what the controller commands) / (what was injected there), so
the closed loop is 1 + L = 0. With period_s = 0, tau_m = 0 it is L(s) = (Kd s^2 + Kp s + Ki) / s^3, whose
closed-loop poles are -lambda and the roots of s^2 + k1 s + k2 (-4.56 and -0.438 with Table 2). With
period_s > 0 the plant (double integrator and motor) is discretised exactly for a held input (c2d, ZOH)
and every figure is computed from the discrete loop L(z) on the unit circle up to the Nyquist frequency.

python-control builds and evaluates the systems; the margins are found here by a dense frequency
sweep of the exact L(e^{jwT}) refined by root finding, because python-control's polynomial margin
search is unreliable for this loop (a triple pole at z = 1 sampled at 1 ms: it reports spurious
crossovers near 3 rad/s, and its FRD fallback reports gain margins of 0 at 1e-3 rad/s).

For `sign` there is no linear gain: the relay -I lambda1 sgn(s) around the linear part that is left
(the same law with lambda = lambda2) makes a limit cycle, predicted by the describing function
N(A) = 4 I lambda1 / (pi A) and, exactly for a sampled relay, by the periodic solutions of the
discrete loop (see `sampled_relay_limit_cycles`).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache
from itertools import pairwise
from typing import TYPE_CHECKING

import numpy as np
from scipy import integrate, optimize

from fmus.core.parameters import AxisIsmcGains, QuadrotorParameters
from fmus.core.switching import NAMES, function_of, name_of

if TYPE_CHECKING:
    import control


def _control():
    """python-control, imported on first use: it imports matplotlib.pyplot, which importing our library must not."""
    import control

    return control

log = logging.getLogger(__name__)

AXES: tuple[str, ...] = ("roll", "pitch", "yaw")
SMOOTH: tuple[str, ...] = ("sat", "quasi", "tanh", "erf")
SWITCHING: tuple[str, ...] = tuple(NAMES.values())  # sign first, then the smooth ones
#: slope of sw(s) at 0 times w: sat, quasi, tanh have slope 1/w, erf 2/(sqrt(pi) w)
LINEAR_SLOPE: dict[str, float] = {"sat": 1.0, "quasi": 1.0, "tanh": 1.0, "erf": 2.0 / math.sqrt(math.pi)}
#: the paper prints tanh(s) and erf(s) with no width, i.e. w = 1 (model FIX 7, the "paper-literal" rows)
PAPER_LITERAL_WIDTHS: dict[str, float] = {"tanh": 1.0, "erf": 1.0}

#: frequency sweep: from this [rad/s] (below every time constant of the loop) ...
OMEGA_MIN_RAD_S = 1e-3
#: ... up to the Nyquist frequency, or this [rad/s] for a continuous-time loop
OMEGA_MAX_CONTINUOUS_RAD_S = 1e6
SWEEP_POINTS = 6000

#: the columns of margins.csv, in order
MARGINS_COLUMNS: tuple[str, ...] = (
    "axis", "switching", "width", "period_s", "tau_m", "delay_samples", "motor_held",
    "lambda_eff", "Kd", "Kp", "Ki",
    "phase_margin_deg", "crossover_rad_s", "gain_margin_db", "gain_margin_rad_s", "gain_reduction_margin_db",
    "delay_margin_s", "sensitivity_peak", "sensitivity_peak_rad_s", "stable", "stable_outside_layer", "regime",
    "critical_width", "poles", "slowest_pole_rad_s", "spectral_radius",
    "inertia_kg_m2", "matched_disturbance_Nm", "cg_offset_equivalent_m",
    "s0_rad_s", "reaching_time_s", "reaching_time_bound_s",
    "limit_cycle_amplitude_rad_s", "limit_cycle_frequency_hz", "limit_cycle_torque_Nm", "limit_cycle_rotor_ripple_rad_s",
    "sampled_cycle_amplitude_rad_s", "sampled_cycle_frequency_hz", "sampled_cycle_period_samples",
    "sampled_cycle_family_min_samples", "sampled_cycle_family_max_samples",
    "measured_cycle_amplitude_rad_s", "measured_cycle_frequency_hz",
    "delay_margin_samples", "phase_margin_one_sample_deg", "sensitivity_peak_one_sample", "stable_one_sample",
    "esc_latency_s", "phase_margin_esc_deg", "sensitivity_peak_esc", "stable_esc",
)
#: an ESC that takes a new command at its next 500 Hz frame: up to 2 ms late (the margins' ESC-latency columns)
ESC_LATENCY_S = 2e-3
#: the whole samples of extra delay that `delay_margin_samples` tries at most
MAX_DELAY_SAMPLES = 200


#: Table 1 and Table 2 (frozen, shared as defaults)
TABLE1 = QuadrotorParameters()
TABLE2 = AxisIsmcGains()


# ---- the gains ----------------------------------------------------------------------------------------
def switching_name(switching: str | int) -> str:
    """'sat' for 'sat', 'SAT' or 1 (the core's names of its laws: this analysis calls them, no FMU); raises
    ValueError naming the valid choices."""
    return name_of(switching)


def linear_slope(switching: str | int) -> float:
    """c in sw(s) ~ c s / w near s = 0 (sat, quasi, tanh: 1; erf: 2/sqrt(pi)).

    Raises:
        ValueError: for `sign` (it has no linear part) or an unknown name.
    """
    name = switching_name(switching)
    if name not in LINEAR_SLOPE:
        raise ValueError("sign(s) has no linear part: analyse it with describing_function_limit_cycle")
    return LINEAR_SLOPE[name]


def effective_lambda(gains: AxisIsmcGains, switching: str | int, width: float) -> float:
    """lambda = lambda2 + lambda1 c / w [1/s]: the linear gain on s inside the boundary layer.

    Raises:
        ValueError: for sign, or a width that is not > 0.
    """
    c = linear_slope(switching)
    if not width > 0.0:
        raise ValueError(f"the boundary-layer width must be > 0 (got {width})")
    return gains.lambda2 + gains.lambda1 * c / width


def width_for(switching: str | int, width: float, paper_literal: bool = False) -> float:
    """The width a case really uses: w = 1 for tanh and erf in the paper-literal setting (model FIX 7)."""
    name = switching_name(switching)
    return PAPER_LITERAL_WIDTHS.get(name, width) if paper_literal else width


@dataclass(frozen=True)
class MatchedPid:
    """The ISMC's linear law inside the layer as a PID per unit inertia (model §16):
    u = I [ff - kD e' - kP e - kI sum(Tc e)], the parameter names of `fmus/core/pid_attitude.py`."""

    kD: float  # 1/s
    kP: float  # 1/s^2
    kI: float  # 1/s^3


def matched_pid(gains: AxisIsmcGains, lam: float) -> MatchedPid:
    """Kd = k1 + lambda, Kp = k2 + lambda k1, Ki = lambda k2 for the effective lambda [1/s]."""
    return MatchedPid(gains.k1 + lam, gains.k2 + lam * gains.k1, lam * gains.k2)


#: Gauss-Hermite nodes and weights (probabilists' form) for the expectations over a Gaussian s
_HERMITE = np.polynomial.hermite_e.hermegauss(161)


def random_input_gain(switching: str | int, width: float, sigma: float) -> float:
    """N(sigma) = E[s sw(s)] / sigma^2 for a zero-mean Gaussian s of standard deviation sigma [rad/s]: the
    random-input describing function (Booton's statistical linearisation) of sw, in 1/(rad/s).

    sat has the closed form erf(w / (sqrt 2 sigma)) / w and sign sqrt(2/pi) / sigma; quasi, tanh and erf are
    integrated (161-point Gauss-Hermite). sigma -> 0 gives the slope at 0 (c / w), sigma >> w the sign's.
    The ISMC's gain on s under such a spread is lambda2 + lambda1 N(sigma).

    Raises:
        ValueError: for sigma <= 0, or a smooth function with a width <= 0.
    """
    name = switching_name(switching)
    if not sigma > 0.0:
        raise ValueError(f"the spread of s must be > 0 (got {sigma})")
    if name == "sign":
        return math.sqrt(2.0 / math.pi) / sigma
    if not width > 0.0:
        raise ValueError(f"the boundary-layer width must be > 0 (got {width})")
    if name == "sat":
        return math.erf(width / (math.sqrt(2.0) * sigma)) / width
    x, weights = _HERMITE
    sw = function_of(name)
    values = np.array([sw(float(sigma * xi), width) for xi in x])
    return float(np.sum(weights * x * values) / (math.sqrt(2.0 * math.pi) * sigma))


# ---- one axis -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AxisLoop:
    """One attitude axis of the ISMC loop, as the code runs it (see the module docstring).

    Attributes:
        axis: roll, pitch or yaw (names the inertia; the loop per unit inertia is the same for all three).
        gains: the ISMC gains of Table 2.
        switching: sign, sat, quasi, tanh or erf.
        width: boundary-layer width w [rad/s] (ignored for sign).
        period_s: control period Tc [s]; 0 is the continuous-time ideal (no sampling).
        tau_m: motor time constant [s]; 0 is an instant actuator (Part I).
        delay_samples: whole control periods of delay between the sample and the torque (0 = `ordered`).
        motor_held: the motor's output reaches the plant sampled and held at Tc (co-simulation) instead
            of continuously (airframe).
        inertia_nominal: the controller's inertia [kg m^2] (scales the torque).
        inertia_true: the plant's inertia [kg m^2]; the loop gain is inertia_nominal / inertia_true.
    """

    axis: str = "roll"
    gains: AxisIsmcGains = TABLE2
    switching: str = "sat"
    width: float = 0.01
    period_s: float = 1e-3
    tau_m: float = 0.0
    delay_samples: int = 0
    motor_held: bool = False
    inertia_nominal: float = TABLE1.Ix
    inertia_true: float = TABLE1.Ix

    def __post_init__(self) -> None:
        object.__setattr__(self, "switching", switching_name(self.switching))
        if self.axis not in AXES:
            raise ValueError(f"unknown axis {self.axis!r}: choose one of {', '.join(AXES)}")
        if self.period_s < 0.0 or self.tau_m < 0.0:
            raise ValueError(f"period_s and tau_m must be >= 0 (got {self.period_s}, {self.tau_m})")
        if self.delay_samples < 0 or int(self.delay_samples) != self.delay_samples:
            raise ValueError(f"delay_samples must be a whole number >= 0 (got {self.delay_samples})")
        if self.period_s == 0.0 and (self.delay_samples or self.motor_held):
            raise ValueError("a delay of whole samples or a held motor output needs period_s > 0")
        if not (self.inertia_nominal > 0.0 and self.inertia_true > 0.0):
            raise ValueError("the inertias must be > 0")
        if self.switching != "sign" and not self.width > 0.0:
            raise ValueError(f"the boundary-layer width must be > 0 (got {self.width})")

    @property
    def discrete(self) -> bool:
        return self.period_s > 0.0

    @property
    def lambda_eff(self) -> float:
        """lambda2 + lambda1 c / w inside the layer; lambda2 for sign (its linear part)."""
        if self.switching == "sign":
            return self.gains.lambda2
        return effective_lambda(self.gains, self.switching, self.width)

    @property
    def pid(self) -> MatchedPid:
        return matched_pid(self.gains, self.lambda_eff)

    @property
    def gain_ratio(self) -> float:
        """Nominal over true inertia: how much of the commanded acceleration the plant really gets."""
        return self.inertia_nominal / self.inertia_true


def inertia_of(axis: str, parameters: QuadrotorParameters) -> float:
    """Ix, Iy or Iz [kg m^2] for roll, pitch or yaw."""
    try:
        return {"roll": parameters.Ix, "pitch": parameters.Iy, "yaw": parameters.Iz}[axis]
    except KeyError:
        raise ValueError(f"unknown axis {axis!r}: choose one of {', '.join(AXES)}") from None


def axis_loop(axis: str = "roll", switching: str | int = "sat", width: float = 0.01, period_s: float = 1e-3,
              tau_m: float = 0.0, *, parameters: QuadrotorParameters = TABLE1,
              plant: QuadrotorParameters | None = None, gains: AxisIsmcGains = TABLE2,
              delay_samples: int = 0, motor_held: bool = False) -> AxisLoop:
    """The loop of one axis with the controller's nominal `parameters` and the true `plant` (default: the same).

    Raises:
        ValueError: for an unknown axis or switching function, or values out of range.
    """
    true = parameters if plant is None else plant
    return AxisLoop(axis, gains, switching_name(switching), width, period_s, tau_m, delay_samples, motor_held,
                    inertia_of(axis, parameters), inertia_of(axis, true))


# ---- state-space models -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Augmented:
    """x[k+1] = A x[k] + B a[k] (or x' = A x + B a): the actuator command a [rad/s^2, per nominal inertia]
    drives delay, motor and plant; C picks (e, e', I) from x, where I is the controller's integral."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray  # rows: e [rad], e' [rad/s], I [rad s]
    dt: float  # 0 = continuous time


def _augmented(loop: AxisLoop) -> _Augmented:
    return _augmented_model(loop.gain_ratio, loop.tau_m, loop.period_s, loop.delay_samples, loop.motor_held)


@lru_cache(maxsize=256)
def _augmented_model(g: float, tau: float, T: float, d: int, motor_held: bool) -> _Augmented:
    """The model does not depend on the law's gains: cached, so that a sweep over widths discretises once."""
    discrete = T > 0.0
    continuous_motor = tau > 0.0 and not motor_held
    if continuous_motor:  # states e, e', m (the torque the rotors make, per nominal inertia)
        Ac = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, g], [0.0, 0.0, -1.0 / tau]])
        Bc = np.array([[0.0], [0.0], [1.0 / tau]])
    else:
        Ac = np.array([[0.0, 1.0], [0.0, 0.0]])
        Bc = np.array([[0.0], [g]])
    if not discrete:
        A, B = Ac, Bc
    else:
        held = _control().c2d(_control().ss(Ac, Bc, np.eye(len(Ac)), np.zeros((len(Ac), 1))), T, "zoh")
        A, B = np.asarray(held.A), np.asarray(held.B)
        if tau > 0.0 and motor_held:
            # the motor block: m[k+1] = alpha m[k] + (1 - alpha) a[k] (exact), m[k] held at the plant's input
            alpha = math.exp(-T / tau)
            A = np.block([[A, B], [np.zeros((1, 2)), np.array([[alpha]])]])
            B = np.array([[0.0], [0.0], [1.0 - alpha]])
        if d:
            # a shift register: the plant is driven by the command of d samples ago
            n = len(A)
            Ad = np.zeros((n + d, n + d))
            Ad[:n, :n] = A
            Ad[:n, n + d - 1:n + d] = B
            for i in range(1, d):
                Ad[n + i, n + i - 1] = 1.0
            Bd = np.zeros((n + d, 1))
            Bd[n, 0] = 1.0
            A, B = Ad, Bd
    # the controller's integral: I[k+1] = I[k] + T e[k]   (or I' = e)
    n = len(A)
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n] = A
    Aa[n, 0] = T if discrete else 1.0
    Aa[n, n] = 1.0 if discrete else 0.0
    Ba = np.vstack([B, [[0.0]]])
    C = np.zeros((3, n + 1))
    C[0, 0], C[1, 1], C[2, n] = 1.0, 1.0, 1.0
    for m in (Aa, Ba, C):
        m.setflags(write=False)  # shared through the cache
    return _Augmented(Aa, Ba, C, T)


def _law_row(aug: _Augmented, pid: MatchedPid) -> np.ndarray:
    """y = kP e + kD e' + kI I, so that the law commands a = ff - y."""
    return np.array([[pid.kP, pid.kD, pid.kI]]) @ aug.C


def _dt(aug: _Augmented) -> float | bool:
    return aug.dt if aug.dt > 0.0 else 0


def open_loop(loop: AxisLoop) -> control.StateSpace:
    """L, the loop broken at the actuator: input the injected command [rad/s^2], output what the law commands
    back (with the sign flipped, so the closed loop is 1 + L = 0). Discrete with dt = Tc when period_s > 0."""
    aug = _augmented(loop)
    return _control().ss(aug.A, aug.B, _law_row(aug, loop.pid), np.zeros((1, 1)), _dt(aug))


def closed_loop_matrix(loop: AxisLoop, lam: float | None = None) -> np.ndarray:
    """The state matrix of the closed loop with the linear law at `lam` (default: the loop's lambda)."""
    aug = _augmented(loop)
    pid = loop.pid if lam is None else matched_pid(loop.gains, lam)
    return aug.A - aug.B @ _law_row(aug, pid)


def _system_stable(A: np.ndarray, sampled: bool) -> bool:
    """All eigenvalues of the closed-loop matrix inside the unit circle (or the left half-plane)."""
    eig = np.linalg.eigvals(A)
    return bool(np.max(np.abs(eig)) < 1.0) if sampled else bool(np.max(eig.real) < 0.0)


def closed_loop_poles(loop: AxisLoop) -> np.ndarray:
    """Closed-loop poles as continuous-time rates [1/s], s = ln(z)/Tc for a sampled loop, sorted by real part
    (slowest, i.e. largest real part, last). A pole at z = 0 (a pure delay) is -inf."""
    eig = np.linalg.eigvals(closed_loop_matrix(loop))
    if loop.discrete:
        with np.errstate(divide="ignore"):
            eig = np.log(eig.astype(complex)) / loop.period_s
    return eig[np.argsort(eig.real)]


def spectral_radius(loop: AxisLoop) -> float:
    """max |z| of the sampled closed loop (< 1: stable); for a continuous loop, exp(max Re(s))."""
    eig = np.linalg.eigvals(closed_loop_matrix(loop))
    return float(np.max(np.abs(eig))) if loop.discrete else float(math.exp(np.max(eig.real)))


def is_stable(loop: AxisLoop) -> bool:
    """The linearised closed loop inside the layer is asymptotically stable (from its poles)."""
    return _system_stable(closed_loop_matrix(loop), loop.discrete)


def is_stable_outside_layer(loop: AxisLoop) -> bool:
    """Stability with sw frozen at +-1, i.e. the linear law at lambda2 only: what bounds the flight when the
    loop inside the layer is unstable (then s leaves the layer and oscillates) or when sign is used."""
    return _system_stable(closed_loop_matrix(loop, loop.gains.lambda2), loop.discrete)


def frequency_response(system: control.LTI, omega: Sequence[float] | np.ndarray) -> np.ndarray:
    """system(jw), or system(e^{jwT}) for a sampled one, of a SISO system at the frequencies `omega` [rad/s]:
    C (xI - A)^-1 B + D by one batched linear solve (python-control's evaluation solves point by point)."""
    ss = _control().ss(system)
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    x = np.exp(1j * omega * ss.dt) if ss.isdtime(strict=True) else 1j * omega
    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    n = A.shape[0]
    if n == 0:
        return np.full(omega.shape, complex(D[0, 0]))
    M = x[:, None, None] * np.eye(n) - A
    X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (len(x), n, 1)))
    return (C @ X)[:, 0, 0] + D[0, 0]


def sweep_frequencies(loop: AxisLoop, points: int = SWEEP_POINTS) -> np.ndarray:
    """Log-spaced frequencies [rad/s] from OMEGA_MIN_RAD_S up to the Nyquist frequency pi/Tc (included)."""
    top = math.pi / loop.period_s if loop.discrete else OMEGA_MAX_CONTINUOUS_RAD_S
    return np.geomspace(OMEGA_MIN_RAD_S, top, points)


# ---- margins --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Crossing:
    omega_rad_s: float
    value: complex  # L at that frequency


@dataclass(frozen=True)
class LoopMargins:
    """Classical margins of L (see `loop_margins`); infinities where a margin does not exist."""

    phase_margin_deg: float  # the smallest over the gain crossovers, in (-180, 180]
    crossover_rad_s: float  # the gain crossover that sets it
    # The loop is conditionally stable (three integrators): k L is stable for k in an interval. Stable loop:
    # gain_margin_db > 0 is how much the gain may grow, gain_reduction_margin_db < 0 how much it may shrink.
    # Unstable loop: the stable interval nearest to k = 1 (both < 0 dB: the gain must drop that much).
    gain_margin_db: float  # +inf: the gain may grow without bound; nan: no stable gain at all
    gain_margin_rad_s: float  # the phase crossover that sets it
    gain_reduction_margin_db: float  # -inf: the gain may shrink to 0
    delay_margin_s: float  # extra loop delay that the tightest crossover tolerates, PM / w_c
    sensitivity_peak: float  # Ms = max |1/(1 + L)|; inf when the closed loop is unstable
    sensitivity_peak_rad_s: float
    nyquist_distance: float  # min |1 + L| over the sweep (1/Ms for a stable loop)
    stable: bool  # from the closed-loop poles
    gain_crossings: tuple[Crossing, ...] = field(default=())
    phase_crossings: tuple[Crossing, ...] = field(default=())


def _roots(f, omega: np.ndarray, values: np.ndarray) -> list[float]:
    """Where the sampled function changes sign, refined by Brent's method on f."""
    roots = []
    for i in np.nonzero(np.signbit(values[:-1]) != np.signbit(values[1:]))[0]:
        a, b = omega[i], omega[i + 1]
        fa, fb = f(a), f(b)
        if fa == 0.0:
            roots.append(a)
        elif np.signbit(fa) != np.signbit(fb):
            roots.append(optimize.brentq(f, a, b, xtol=1e-12 * b, rtol=1e-12))
    return roots


def _real_axis_crossings(at, omega: np.ndarray, values: np.ndarray, sampled: bool) -> list[float]:
    """Frequencies where the response crosses the real axis; for a sampled loop also the Nyquist frequency
    (the last of `omega`), where a real system's response is real."""
    found = [w for w in _roots(lambda w: at(w).imag, omega, values.imag) if w < omega[-1] * (1.0 - 1e-9)]
    if sampled:
        found.append(float(omega[-1]))
    return found


def _stable_gain_range(A: np.ndarray, BC: np.ndarray, sampled: bool,
                       phase: list[Crossing]) -> tuple[tuple[float, float], tuple[float, float]]:
    """((k_low, w_low), (k_high, w_high)): the loop k L (closed-loop matrix A - k B C) is stable for
    k_low < k < k_high, the interval that holds k = 1 or, for an unstable loop, the stable one nearest to it
    (nan if there is none).

    The critical gains are 1/|L| at the crossings of the negative real axis, where a closed-loop pole
    crosses the stability boundary; which intervals between them are stable is read from the poles.
    """
    edges = sorted({(1.0 / abs(c.value), c.omega_rad_s) for c in phase})
    bounds = [(0.0, math.nan)] + edges + [(math.inf, math.nan)]
    intervals: list[tuple[tuple[float, float], tuple[float, float]]] = []
    for (lo, w_lo), (hi, w_hi) in pairwise(bounds):
        if lo == 0.0:
            probe = 1.0 if math.isinf(hi) else hi / 2.0
        else:
            probe = 2.0 * lo if math.isinf(hi) else math.sqrt(lo * hi)
        if _system_stable(A - probe * BC, sampled):
            if intervals and intervals[-1][1][0] == lo:  # no change of stability at this edge: merge
                intervals[-1] = (intervals[-1][0], (hi, w_hi))
            else:
                intervals.append(((lo, w_lo), (hi, w_hi)))
    if not intervals:
        return (math.nan, math.nan), (math.nan, math.nan)

    def distance(iv) -> float:
        (lo, _), (hi, _) = iv
        if lo < 1.0 < hi:
            return 0.0
        return min(abs(math.log(lo)) if lo > 0.0 else math.inf, abs(math.log(hi)) if math.isfinite(hi) else math.inf)

    return min(intervals, key=distance)


def system_margins(L: control.LTI, points: int = SWEEP_POINTS) -> LoopMargins:
    """Gain, phase and delay margins, crossover and sensitivity peak of a strictly proper SISO loop L
    (closed loop 1 + L = 0), by a sweep of the exact frequency response from OMEGA_MIN_RAD_S up to the
    Nyquist frequency (or OMEGA_MAX_CONTINUOUS_RAD_S) refined by root finding; stability from the poles of
    the closed loop of L's state-space realisation (the margins alone cannot tell: the attitude loop is
    conditionally stable, its gain may neither shrink nor grow too much).

    For a sampled loop L is real at the Nyquist frequency: a negative L(-1) there is a phase crossover
    (the one that sets the chattering onset without a motor).

    Raises:
        ValueError: for a loop with direct feedthrough or more than one input or output.
    """
    ss = _control().ss(L)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    if B.shape[1] != 1 or C.shape[0] != 1 or np.any(D != 0.0):
        raise ValueError("system_margins needs a strictly proper SISO loop")
    sampled = bool(ss.isdtime(strict=True))
    top = math.pi / ss.dt if sampled else OMEGA_MAX_CONTINUOUS_RAD_S
    omega = np.geomspace(OMEGA_MIN_RAD_S, top, points)
    Lw = frequency_response(ss, omega)

    def at(w: float) -> complex:
        return complex(frequency_response(ss, np.array([w]))[0])

    gain = [Crossing(w, at(w)) for w in _roots(lambda w: math.log(abs(at(w))), omega, np.log(np.abs(Lw)))]
    phase = [Crossing(w, at(w)) for w in _real_axis_crossings(at, omega, Lw, sampled)]
    phase = [c for c in phase if c.value.real < 0.0]

    pms = [(math.degrees(math.remainder(math.pi + math.atan2(c.value.imag, c.value.real), 2 * math.pi)), c)
           for c in gain]
    if pms:
        pm, pm_crossing = min(pms, key=lambda p: p[0])
        pm_w = pm_crossing.omega_rad_s
        delay = min(math.radians(p) / c.omega_rad_s for p, c in pms)
    else:
        pm, pm_w, delay = math.inf, math.nan, math.inf
    BC = B @ C
    stable = _system_stable(A - BC, sampled)
    (gr, _), (gm, gm_w) = _stable_gain_range(A, BC, sampled, phase)
    distance = np.abs(1.0 + Lw)
    i = int(np.argmin(distance))
    lo, hi = omega[max(i - 1, 0)], omega[min(i + 1, len(omega) - 1)]
    best = optimize.minimize_scalar(lambda w: abs(1.0 + at(w)), bounds=(lo, hi), method="bounded",
                                    options={"xatol": 1e-10 * hi})
    w_ms, d_min = (float(best.x), float(best.fun)) if best.fun < distance[i] else (float(omega[i]), float(distance[i]))
    with np.errstate(divide="ignore"):
        return LoopMargins(pm, pm_w, float(20.0 * np.log10(gm)), gm_w, float(20.0 * np.log10(gr)), delay,
                           1.0 / d_min if stable else math.inf, w_ms, d_min, stable, tuple(gain), tuple(phase))


def loop_margins(loop: AxisLoop, points: int = SWEEP_POINTS) -> LoopMargins:
    """system_margins of the attitude loop broken at the actuator (`open_loop`); its `stable` is that of
    every state of the loop (`is_stable`), the realisation being the controller's and the plant's own."""
    return system_margins(open_loop(loop), points)


def period_two_amplitude(gains: AxisIsmcGains, period_s: float, gain_ratio: float = 1.0) -> float:
    """The exact period-2 cycle of the sampled loop under sign with an instant actuator and no delay: s alternates
    +-A with A = lambda1 g Tc / (2 - g (k1 + lambda2) Tc), g the loop gain I-hat / I [rad/s].

    Derivation: with the ZOH double integrator (gain g) and the law's linear part at lambda2, the relay's output v
    reaches s through G(z) = P / (1 + Q + lambda2 P), where P(z) = g [T/(z-1) + k1 T^2 (z+1)/(2 (z-1)^2) + k2 T^3
    (z+1)/(2 (z-1)^3)] takes the command to s and Q(z) = g [k1 T/(z-1) + k2 T^2 (z+1)/(2 (z-1)^2)] to k1 e' + k2 e.
    A period-2 sequence has its only harmonic at z = -1, where every (z+1) term vanishes: P(-1) = -g T/2,
    Q(-1) = -g k1 T/2, so G(-1) = -g T / (2 - g (k1 + lambda2) T) and A = lambda1 |G(-1)| exactly.
    The same G(-1) sets the onset of the smooth functions: inside the layer v = -(lambda1 c/w) s, and the closed loop
    has a pole at z = -1 when 1 + (lambda1 c/w) G(-1) = 0, i.e. below w = c A (`critical_width` without motor and
    delay). model §7's lambda1 Tc / (2 - lambda2 Tc) is the reaching law alone (k1 = 0); 1e-3 / 1.99 = 5.025e-4 at
    Tc = 1 ms against its 5.013e-4.

    Raises:
        ValueError: when 2 - g (k1 + lambda2) Tc <= 0 (no period-2 cycle: the linear part is unstable there).
    """
    denominator = 2.0 - gain_ratio * (gains.k1 + gains.lambda2) * period_s
    if not denominator > 0.0:
        raise ValueError(f"no period-2 cycle at Tc = {period_s:g} s: (k1 + lambda2) Tc >= 2")
    return gains.lambda1 * gain_ratio * period_s / denominator


def critical_width(loop: AxisLoop, low: float = 1e-9, high: float = 1e3) -> float:
    """The width below which the linear loop inside the layer is unstable (the discrete chattering onset).

    Without a motor and a delay it is the closed form c `period_two_amplitude` (the onset is at z = -1); otherwise a
    bisection on log w of the closed-loop poles (0 if stable at `low`, inf if unstable at `high`): motor lag and
    delay raise it (model §18).
    """
    if loop.switching == "sign":
        raise ValueError("sign has no width")
    if loop.discrete and loop.tau_m == 0.0 and loop.delay_samples == 0:
        return linear_slope(loop.switching) * period_two_amplitude(loop.gains, loop.period_s, loop.gain_ratio)
    if is_stable(replace(loop, width=low)):
        return 0.0
    if not is_stable(replace(loop, width=high)):
        return math.inf
    a, b = math.log(low), math.log(high)
    while b - a > 1e-9:
        m = 0.5 * (a + b)
        if is_stable(replace(loop, width=math.exp(m))):
            b = m
        else:
            a = m
    return math.exp(b)


# ---- sliding-mode bounds ----------------------------------------------------------------------------------
def surface_transfer(gains: AxisIsmcGains, omega_rad_s: float) -> float:
    """|T(jw)| = |jw (jw + k1) / ((jw)^2 + k1 jw + k2)|: the attitude error with the surface's integral k2 over the
    error without it (k2 = 0), for the same matched disturbance at w, inside the layer (s is then the same: the
    reaching law does not see k2). Below sqrt(k2) the integral removes much of the error, above it little."""
    jw = 1j * omega_rad_s
    return abs(jw * (jw + gains.k1) / (jw * jw + gains.k1 * jw + gains.k2))


def matched_disturbance_bound(gains: AxisIsmcGains, inertia: float) -> float:
    """I lambda1 [N m]: the largest matched torque disturbance that the switching term alone rejects
    (|Delta| < I lambda1 keeps s s' < 0 outside the layer, V = s^2/2). Beyond it s leaves zero and the
    rejection is the linear lambda2 s (and the integral k2, for a constant disturbance)."""
    return inertia * gains.lambda1


def cg_offset_equivalent(torque: float, parameters: QuadrotorParameters = TABLE1) -> float:
    """The centre-of-gravity offset [m] whose hover thrust m g makes `torque` [N m] about roll or pitch."""
    return torque / (parameters.m * parameters.g)


def initial_sliding_variable(gains: AxisIsmcGains, e0: float, e_dot0: float = 0.0) -> float:
    """s(0) = e'(0) + k1 e(0) with the paper's I(0) = 0 (model §6) [rad/s]."""
    return e_dot0 + gains.k1 * e0


def reaching_time(s0: float, gains: AxisIsmcGains, switching: str | int, width: float = 0.0,
                  period_s: float = 0.0) -> float:
    """Time [s] from |s(0)| = |s0| to the boundary layer |s| <= w (sign: to s = 0), under the reaching law the
    ISMC imposes on the nominal plant with an instant actuator, s' = -lambda1 sw(s) - lambda2 s (eq. 16).

    period_s = 0 integrates the continuous law: for sign and sat (sw = sgn outside the layer)
    t = ln((lambda1 + lambda2 |s0|) / (lambda1 + lambda2 w)) / lambda2 (w = 0 for sign), and
    t = int_w^|s0| ds / (lambda1 sw(s) + lambda2 s) for quasi, tanh and erf, whose sw < 1 at the layer's edge.
    period_s > 0 counts the steps of the law as the sampled loop runs it: on the exact ZOH step of the double
    integrator, s[k+1] = s[k] - Tc (1 + k1 Tc / 2) (lambda1 sw + lambda2 s) + O(Tc^2 (k1 e' + k2 e)); for sign
    the reaching ends at the first sign change of s (then s stays in a band of about lambda1 Tc).

    Raises:
        ValueError: for a width <= 0 with a smooth function, or a negative period.
    """
    name = switching_name(switching)
    if period_s < 0.0:
        raise ValueError(f"period_s must be >= 0 (got {period_s})")
    target = 0.0 if name == "sign" else width
    if name != "sign" and not width > 0.0:
        raise ValueError(f"the boundary-layer width must be > 0 (got {width})")
    s0 = abs(s0)
    if s0 <= target:
        return 0.0
    l1, l2 = gains.lambda1, gains.lambda2
    sw = function_of(name)
    if period_s > 0.0:
        step = period_s * (1.0 + gains.k1 * period_s / 2.0)
        s, k = s0, 0
        limit = int(10 * s0 / (step * max(l1 * min(1.0, sw(s0, width or 1.0)), 1e-12))) + 10
        while s > target and k < limit:
            s = s - step * (l1 * sw(s, width) + l2 * s)
            k += 1
            if name == "sign" and s <= 0.0:
                break
        return k * period_s
    if name in ("sign", "sat"):
        return math.log((l1 + l2 * s0) / (l1 + l2 * target)) / l2 if l2 > 0.0 else (s0 - target) / l1
    value, _ = integrate.quad(lambda s: 1.0 / (l1 * sw(s, width) + l2 * s), target, s0, limit=200)
    return float(value)


def reaching_time_bound(s0: float, gains: AxisIsmcGains) -> float:
    """|s0| / lambda1 [s]: the classical bound from V' <= -lambda1 |s| (it holds for every lambda2 >= 0 with
    sign; for the smooth functions it bounds the time to the layer only where sw(s) = 1 outside it, i.e. sat)."""
    return abs(s0) / gains.lambda1


# ---- sign: limit cycles -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LimitCycle:
    """A predicted oscillation of s under sign."""

    amplitude_rad_s: float  # of s: the peak over the cycle (the fundamental's, for the describing function)
    frequency_hz: float
    period_samples: float  # (1 / f) / Tc; nan for a continuous loop
    torque_amplitude_Nm: float  # the relay's +-I lambda1
    method: str  # "describing function" | "sampled relay" (exact periodic solution) | "sampled run"


def relay_linear_part(loop: AxisLoop) -> control.StateSpace:
    """G: the linear loop that sign(s) sees, from the relay's output v/I [rad/s^2] (added to the command)
    to s [rad/s], with the rest of the law closed (lambda = lambda2)."""
    aug = _augmented(loop)
    A = aug.A - aug.B @ _law_row(aug, matched_pid(loop.gains, loop.gains.lambda2))
    g = loop.gains
    C = np.array([[g.k1, 1.0, g.k2]]) @ aug.C
    return _control().ss(A, aug.B, C, np.zeros((1, 1)), _dt(aug))


def describing_function_limit_cycle(loop: AxisLoop, points: int = SWEEP_POINTS) -> LimitCycle | None:
    """Harmonic balance of the relay -I lambda1 sgn(s), N(A) = 4 I lambda1 / (pi A), with its linear part:
    G(jw) N(A) = -1 where G is real and negative; A = 4 lambda1 |G| / pi (G per unit inertia).

    Of several solutions the one with the largest amplitude is returned (the stable one for a relay by
    Loeb's criterion: -1/N(A) runs from 0 to -inf along the negative real axis). None when G never
    reaches the negative real axis (an ideal sliding mode: no lag, no sampling).

    For a sampled loop the relay's output is a sampled square wave: at the Nyquist frequency its
    fundamental is exactly its value (not 4/pi of it), so the describing function overestimates the
    period-2 cycle's amplitude by 4/pi there; `sampled_relay_limit_cycles` is exact.
    """
    G = relay_linear_part(loop)
    omega = sweep_frequencies(loop, points)
    Gw = frequency_response(G, omega)

    def at(w: float) -> complex:
        return complex(frequency_response(G, np.array([w]))[0])

    found = [(w, at(w)) for w in _real_axis_crossings(at, omega, Gw, loop.discrete)]
    found = [(w, g) for w, g in found if g.real < 0.0]
    if not found:
        return None
    w, g = max(found, key=lambda p: abs(p[1]))
    torque = matched_disturbance_bound(loop.gains, loop.inertia_nominal)
    period = 2 * math.pi / w / loop.period_s if loop.discrete else math.nan
    return LimitCycle(4.0 * loop.gains.lambda1 * abs(g) / math.pi, w / (2 * math.pi), period, torque,
                      "describing function")


def sampled_relay_limit_cycles(loop: AxisLoop, max_period_samples: int = 400) -> list[LimitCycle]:
    """The exact symmetric periodic solutions of the sampled loop under sign (Tsypkin's method, discrete):
    for each even period N the relay output v[k] = -lambda1 q[k], q = (+1 for N/2 samples, then -1), is
    passed through G(z) at the harmonics z = e^{j 2 pi m / N}; the cycle exists when the periodic response
    s[k] has the sign q[k] at every sample. Sorted by period.

    Each such cycle is locally stable (a small perturbation keeps the relay's pattern and decays with the
    stable linear part), so with a motor lag there is a whole family of coexisting cycles (at 1 ms and
    tau_m = 20 ms every even N up to about 32 samples): which one a flight ends on depends on how it got
    there (`relay_cycle_reached`). Without lag and delay there is only N = 2, of amplitude
    lambda1 Tc (1 + k1 Tc/2) / (2 - lambda2 Tc) ~ lambda1 Tc / 2.

    Raises:
        ValueError: for a continuous-time loop.
    """
    if not loop.discrete:
        raise ValueError("sampled_relay_limit_cycles needs a sampled loop (period_s > 0)")
    G = relay_linear_part(loop)
    torque = matched_disturbance_bound(loop.gains, loop.inertia_nominal)
    found = []
    for n in range(2, max_period_samples + 1, 2):
        q = np.where(np.arange(n) < n // 2, 1.0, -1.0)
        Q = np.fft.fft(-loop.gains.lambda1 * q)
        m = np.arange(n)
        Gm = frequency_response(G, 2 * math.pi * m / (n * loop.period_s))
        s = np.fft.ifft(Gm * Q).real
        if np.all(np.sign(s) == q):
            found.append(LimitCycle(float(np.max(np.abs(s))), 1.0 / (n * loop.period_s), float(n), torque,
                                    "sampled relay"))
    return found


def relay_cycle_reached(loop: AxisLoop, e0: float = 0.1, steps: int = 20000) -> LimitCycle | None:
    """The cycle that the sampled linear loop under sign settles on from an attitude error e0 [rad] at rest
    (a run of the discrete model: the relay and its linear part, no co-simulation). None when s does not
    settle on a periodic pattern within `steps` samples. Its period_samples is the mean period of one
    oscillation (the repeating pattern may hold several of unequal length).

    Raises:
        ValueError: for a continuous-time loop.
    """
    if not loop.discrete:
        raise ValueError("relay_cycle_reached needs a sampled loop (period_s > 0)")
    G = relay_linear_part(loop)
    A, B, C = np.asarray(G.A), np.asarray(G.B)[:, 0], np.asarray(G.C)[0]
    x = np.zeros(len(A))
    x[0] = e0
    s = np.empty(steps)
    l1 = loop.gains.lambda1
    for k in range(steps):
        s[k] = C @ x
        x = A @ x - B * (l1 * np.sign(s[k]))
    tail = np.sign(s[steps // 2:])
    # the shortest repeating pattern of the relay's signs (it may hold several unequal oscillations,
    # e.g. half-periods 21 21 20 19 19 20 at tau_m = 50 ms): its length over its number of oscillations
    for length in range(2, len(tail) // 3):
        if np.array_equal(tail[length:], tail[:-length]):
            break
    else:
        return None
    pattern = tail[-length - 1:]
    oscillations = np.count_nonzero(pattern[1:] != pattern[:-1]) / 2.0
    if oscillations == 0:
        return None
    n = length / oscillations
    torque = matched_disturbance_bound(loop.gains, loop.inertia_nominal)
    return LimitCycle(float(np.max(np.abs(s[-length:]))), 1.0 / (n * loop.period_s), float(n), torque, "sampled run")


def rotor_ripple_amplitude(torque_amplitude: float, axis: str,
                           parameters: QuadrotorParameters = TABLE1) -> float:
    """Rotor-speed amplitude [rad/s] that a torque amplitude [N m] needs about hover, through the allocator of
    model §14 (roll: u2 = l b (W4^2 - W2^2), each rotor +-u2/(2 l b) in W^2, dW = d(W^2)/(2 W_hover))."""
    w0 = parameters.hover_rotor_speed_rad_s
    if axis == "yaw":
        return torque_amplitude / (4.0 * parameters.d) / (2.0 * w0)
    return torque_amplitude / (2.0 * parameters.l * parameters.b) / (2.0 * w0)


def delay_margin_samples(loop: AxisLoop, limit: int = MAX_DELAY_SAMPLES) -> int:
    """The most whole samples of extra delay the sampled loop stays stable with (from the closed-loop poles: exact,
    unlike the continuous PM / w_c); -1 when it is unstable already, `limit` when it tolerates that many.

    Raises:
        ValueError: for a continuous-time loop.
    """
    if not loop.discrete:
        raise ValueError("delay_margin_samples needs a sampled loop (period_s > 0)")
    if not is_stable(loop):
        return -1
    for extra in range(1, limit + 1):
        if not is_stable(replace(loop, delay_samples=loop.delay_samples + extra)):
            return extra - 1
    return limit


def _delayed_margins(loop: AxisLoop, extra: int) -> tuple[float, float, bool]:
    """(phase margin [deg], Ms, stable) of the loop with `extra` more samples of delay."""
    m = loop_margins(replace(loop, delay_samples=loop.delay_samples + extra))
    return (m.phase_margin_deg if m.stable else math.nan), m.sensitivity_peak, m.stable


# ---- the table ----------------------------------------------------------------------------------------------
def _poles_text(poles: np.ndarray) -> str:
    def one(p: complex) -> str:
        if abs(p.imag) <= 1e-9 * max(1.0, abs(p)):
            return f"{p.real:.6g}"
        return f"{p.real:.6g}{p.imag:+.6g}j"
    return " ".join(one(complex(p)) for p in poles)


def margins_row(loop: AxisLoop, *, parameters: QuadrotorParameters = TABLE1,
                initial_error_rad: float = 0.1) -> dict[str, object]:
    """One row of margins.csv (the keys of MARGINS_COLUMNS) for `loop`.

    Linear figures are nan for sign, whose row carries the limit cycle (describing function, the cycle the
    sampled loop reaches, the range of the exact family); the limit-cycle figures are nan for the smooth
    functions. `regime` is "stable", "unstable" (inside the layer: with `stable_outside_layer` the flight
    chatters in a bounded band, as the switching functions saturate; without it, it diverges) or
    "limit cycle" (sign). The reaching time is for an initial attitude
    error `initial_error_rad` at rest, s(0) = k1 e(0).
    """
    nan = math.nan
    g = loop.gains
    torque = matched_disturbance_bound(g, loop.inertia_nominal)
    s0 = initial_sliding_variable(g, initial_error_rad)
    row: dict[str, object] = {c: nan for c in MARGINS_COLUMNS}
    row.update(axis=loop.axis, switching=loop.switching, width=nan if loop.switching == "sign" else loop.width,
               period_s=loop.period_s, tau_m=loop.tau_m, delay_samples=loop.delay_samples,
               motor_held=loop.motor_held, inertia_kg_m2=loop.inertia_nominal, matched_disturbance_Nm=torque,
               cg_offset_equivalent_m=nan if loop.axis == "yaw" else cg_offset_equivalent(torque, parameters),
               s0_rad_s=s0, reaching_time_bound_s=reaching_time_bound(s0, g),
               reaching_time_s=reaching_time(s0, g, loop.switching, loop.width, loop.period_s),
               stable_outside_layer=is_stable_outside_layer(loop))
    if loop.switching == "sign":
        row.update(stable=False, regime="limit cycle")
        df = describing_function_limit_cycle(loop)
        if df is not None:
            rotor = rotor_ripple_amplitude(4.0 / math.pi * torque, loop.axis, parameters)
            if loop.tau_m > 0.0:
                rotor /= math.hypot(1.0, 2 * math.pi * df.frequency_hz * loop.tau_m)
            row.update(limit_cycle_amplitude_rad_s=df.amplitude_rad_s, limit_cycle_frequency_hz=df.frequency_hz,
                       limit_cycle_torque_Nm=torque, limit_cycle_rotor_ripple_rad_s=rotor)
        if loop.discrete:
            reached = relay_cycle_reached(loop, initial_error_rad)
            if reached is not None:
                row.update(sampled_cycle_amplitude_rad_s=reached.amplitude_rad_s,
                           sampled_cycle_frequency_hz=reached.frequency_hz,
                           sampled_cycle_period_samples=reached.period_samples)
            family = [c.period_samples for c in sampled_relay_limit_cycles(loop)]
            if family:
                row.update(sampled_cycle_family_min_samples=min(family), sampled_cycle_family_max_samples=max(family))
        return row
    m = loop_margins(loop)
    pid = loop.pid
    poles = closed_loop_poles(loop)
    finite = poles[np.isfinite(poles.real)]
    row.update(lambda_eff=loop.lambda_eff, Kd=pid.kD, Kp=pid.kP, Ki=pid.kI,
               phase_margin_deg=m.phase_margin_deg, crossover_rad_s=m.crossover_rad_s,
               gain_margin_db=m.gain_margin_db, gain_margin_rad_s=m.gain_margin_rad_s,
               gain_reduction_margin_db=m.gain_reduction_margin_db, delay_margin_s=m.delay_margin_s,
               sensitivity_peak=m.sensitivity_peak, sensitivity_peak_rad_s=m.sensitivity_peak_rad_s,
               stable=m.stable, regime="stable" if m.stable else "unstable", critical_width=critical_width(loop),
               poles=_poles_text(poles), slowest_pole_rad_s=float(np.max(finite.real)) if len(finite) else nan,
               spectral_radius=spectral_radius(loop))
    if loop.discrete:
        esc = max(1, round(ESC_LATENCY_S / loop.period_s))
        pm1, ms1, st1 = _delayed_margins(loop, 1)
        pme, mse, ste = _delayed_margins(loop, esc)
        row.update(delay_margin_samples=delay_margin_samples(loop), phase_margin_one_sample_deg=pm1,
                   sensitivity_peak_one_sample=ms1, stable_one_sample=st1, esc_latency_s=esc * loop.period_s,
                   phase_margin_esc_deg=pme, sensitivity_peak_esc=mse, stable_esc=ste)
    return row


def margins_table(widths: Iterable[float], periods: Iterable[float], motor_time_constants: Iterable[float],
                  switching_functions: Iterable[str | int] = SWITCHING, *,
                  parameters: QuadrotorParameters = TABLE1,
                  plant: QuadrotorParameters | None = None,
                  gains: AxisIsmcGains | Mapping[str, AxisIsmcGains] = TABLE2,
                  axes: Sequence[str] = AXES, delay_samples: int = 0, motor_held: bool = False,
                  paper_literal: bool = False, initial_error_rad: float = 0.1) -> list[dict[str, object]]:
    """The rows of margins.csv: every axis x switching function x width x period x motor time constant
    (sign once per axis, period and tau_m, with width nan).

    Args:
        widths: boundary-layer widths w [rad/s] (> 0).
        periods: control periods Tc [s] (0 = the continuous-time ideal).
        motor_time_constants: tau_m [s] (0 = instant actuator).
        switching_functions: names or codes of the functions.
        parameters: the controller's nominal parameters (the inertias scale the torques; Table 1 by default).
        plant: the true plant's parameters, if they differ (the loop gain is then I_nominal / I_true).
        gains: the ISMC gains of Table 2, one set for all axes or one per axis name.
        axes: which of roll, pitch, yaw.
        delay_samples: whole samples of delay (0: the `ordered` master; 1: `jacobi`, or a computation delay).
        motor_held: the motor output reaches the plant sampled and held (co-simulation) rather than continuously.
        paper_literal: tanh and erf at w = 1 whatever `widths` says (model FIX 7), one row each.
        initial_error_rad: the attitude error at rest for the reaching-time columns.

    Returns:
        One dict per case with the keys of MARGINS_COLUMNS.

    Raises:
        ValueError: for an unknown axis or function or values out of range.
    """
    widths, periods, taus = list(widths), list(periods), list(motor_time_constants)
    names = [switching_name(f) for f in switching_functions]
    rows = []
    for axis in axes:
        g = gains[axis] if isinstance(gains, Mapping) else gains
        for period in periods:
            for tau in taus:
                for name in names:
                    if name == "sign":
                        cases = [0.0]
                    else:
                        cases = list(dict.fromkeys(width_for(name, w, paper_literal) for w in widths))
                    for w in cases:
                        loop = axis_loop(axis, name, w if name != "sign" else 1.0, period, tau, parameters=parameters,
                                         plant=plant, gains=g, delay_samples=delay_samples, motor_held=motor_held)
                        rows.append(margins_row(loop, parameters=parameters, initial_error_rad=initial_error_rad))
                        log.debug("margins %s %s w=%g Tc=%g tau=%g: %s", axis, name, w, period, tau,
                                  rows[-1]["regime"])
    return rows
