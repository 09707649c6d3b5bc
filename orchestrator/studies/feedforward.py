"""The desired-angle feed-forward under the realistic world's sensors (model §8, §15): where the noise enters the
attitude loop, and the derivative filter's bandwidth chosen against the noise's spectrum.

The position loop samples position and velocity every 10 ms, 10 ms late and noisy (model §15). Its PD and the
inversion turn them into phi_d, a staircase at 100 Hz; the ISMC's desired-angle filter (model §8) differentiates
that staircase twice, and its phi_d'' enters the torque as feed-forward. This module models one attitude axis
(roll; pitch is the same) as a linear sampled system with four inputs:

* the noise-free command, the staircase of the true states as the sensors sample and delay them (here the
  helix's own angle through the inversion, held and delayed like the sensors do; the PD's correction is small);
* the command noise, the PD's response to the position and velocity noise, sqrt(kP^2 sp^2 + kD^2 sv^2)/g rad
  per sample, held over the position sensor's period;
* the attitude noise and the gyro noise, white at the control rate, which enter e and e' directly.

The loop is the ISMC's linear law at the gain lambda = lambda2 + lambda1 N(sigma_s), where N is the switching
function's random-input describing function at the spread sigma_s of s that the same model predicts (solved as a
fixed point: under noise s fills the layer and beyond, and the law's gain falls), the motor lag behind the ZOH,
and the double integrator. The outputs are the attitude error against the noise-free command, the torque at the
rotors and s; noise variances come from the inputs' spectra (a held white sequence has the spectrum
sin^2(N theta/2) / (N sin^2(theta/2)) per sample), the command's part from its spectrum over the flight.

Three feed-forwards are compared: the filter of model §8 at a bandwidth omega_f, none (`zero`), and the flat
outputs' analytic derivatives (`flat`: phi_d' and phi_d'' of the helix through the inversion, no noise, no lag).
`choose_bandwidth` picks the omega_f that minimises the predicted attitude error against the noise-free command;
the realistic world flies it (fmus/core/realistic_loop.REALISTIC_OMEGA_F, model §8).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any

import numpy as np
from scipy import optimize

from fmus.core.derivative_filter import discretise
from fmus.core.parameters import GRAVITY_M_S2, AxisIsmcGains, AxisPdGains, HelixParameters, QuadrotorParameters
from fmus.core.position import guarded_inversion
from fmus.core.reference import helix
from fmus.core.sensors import REALISTIC_SENSORS

from .linear import TABLE2, _control, linear_slope, random_input_gain, switching_name

FEEDFORWARDS = ("filter", "zero", "flat")
#: the noise inputs, in the model's input order after the command
SOURCES = ("command", "attitude", "gyro")
#: what the torque ripple is measured above (model §12)
RIPPLE_CUTOFF_HZ = 10.0
#: the candidate bandwidths of `choose_bandwidth` [rad/s] (the quick study's: a few of them)
CANDIDATES_RAD_S: tuple[float, ...] = (5.0, 7.5, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 50.0, 70.0, 100.0, 150.0,
                                       200.0)
QUICK_CANDIDATES_RAD_S: tuple[float, ...] = (10.0, 30.0, 100.0)
#: frequencies in [0, pi] over which the noise's spectra are integrated (the held sequence's lobes are 10 wide)
_NOISE_POINTS = 4097


@dataclass(frozen=True)
class NoiseSources:
    """The realistic sensors as the attitude loop of one axis sees them."""

    command_std_rad: float  # the PD's noise on the desired angle, per position sample
    hold_samples: int  # the position and velocity sample period in control periods
    delay_samples: int  # their delay in control periods
    attitude_std_rad: float
    gyro_std_rad_s: float
    pd: AxisPdGains = AxisPdGains()  # the position loop's gains, whose correction on the held states is the staircase

    def without(self, *sources: str) -> "NoiseSources":
        """These sources switched off ('command', 'attitude', 'gyro')."""
        unknown = set(sources) - set(SOURCES)
        if unknown:
            raise ValueError(f"unknown noise source {sorted(unknown)}: choose from {', '.join(SOURCES)}")
        off: dict[str, Any] = {f: 0.0 for s, f in (("command", "command_std_rad"), ("attitude", "attitude_std_rad"),
                                                   ("gyro", "gyro_std_rad_s")) if s in sources}
        return replace(self, **off)


def noise_sources(sensors: Mapping[str, tuple[float, float, float, float]] = REALISTIC_SENSORS,
                  pd: AxisPdGains = AxisPdGains(), period_s: float = 1e-3, g: float = GRAVITY_M_S2) -> NoiseSources:
    """The NoiseSources of model §15's sensor groups {group: (sigma, bias walk, delay [s], sample period [s])} under
    the PD `pd`: phi_d ~ -v_y/g about hover, so the command's noise is sqrt(kP^2 s_p^2 + kD^2 s_v^2)/g.

    Raises:
        ValueError: when position and velocity are sampled or delayed differently (the model has one staircase).
    """
    sp, _, dp, tp = sensors["position"]
    sv, _, dv, tv = sensors["velocity"]
    if abs(dp - dv) > 1e-12 or abs(tp - tv) > 1e-12:
        raise ValueError("the model needs position and velocity sampled and delayed alike")
    return NoiseSources(math.hypot(pd.kP * sp, pd.kD * sv) / g, max(1, round(tp / period_s)), round(dp / period_s),
                        sensors["attitude"][0], sensors["gyro"][0], pd)


@dataclass(frozen=True)
class FeedforwardLoop:
    """One attitude axis with its feed-forward: the ISMC of Table 2, a motor lag and the control period."""

    gains: AxisIsmcGains = TABLE2
    switching: str = "sat"
    width: float = 0.01  # rad/s
    period_s: float = 1e-3
    tau_m: float = 0.02  # s
    feedforward: str = "filter"  # filter | zero | flat
    omega_f: float = 100.0  # rad/s, the filter's bandwidth (feedforward = filter)
    zeta: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "switching", switching_name(self.switching))
        if self.feedforward not in FEEDFORWARDS:
            raise ValueError(f"unknown feed-forward {self.feedforward!r}: choose from {', '.join(FEEDFORWARDS)}")
        if not (self.period_s > 0.0 and self.tau_m >= 0.0 and self.omega_f > 0.0):
            raise ValueError("period_s and omega_f must be > 0, tau_m >= 0")


@dataclass(frozen=True)
class Prediction:
    """What the model predicts for one loop under one set of noise sources (angles in rad, torques in N m)."""

    loop: FeedforwardLoop
    lambda_eff: float  # the law's gain on s at the predicted spread of s [1/s]
    s_std_rad_s: float  # RMS of s (noise and command)
    error_rad: float  # RMS of the attitude error against the noise-free command
    error_command_rad: float  # its part from following the noise-free staircase
    error_noise_rad: float  # its part from the noise
    torque_ripple_Nm: float  # RMS above 10 Hz of the torque at the rotors (Ix x the axis's acceleration)
    ripple_by_source: dict[str, float] = field(default_factory=dict)  # command (its sampling included), attitude, gyro
    error_by_source: dict[str, float] = field(default_factory=dict)


def _model(loop: FeedforwardLoop, lam: float) -> tuple[np.ndarray, ...]:
    """(A, B, C, D) of the closed loop at gain `lam`: states (phi, phi', torque per unit inertia, filter x1, x2, I);
    inputs (noise-free command, command noise, attitude noise, gyro noise, phi_d' and phi_d'' of the flat outputs);
    outputs (attitude error against the noise-free command, torque per unit inertia at the rotors, s)."""
    T, g = loop.period_s, loop.gains
    if loop.tau_m > 0.0:
        Ac = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0 / loop.tau_m]])
        Bc = np.array([[0.0], [0.0], [1.0 / loop.tau_m]])
    else:  # an instant actuator: the torque state follows the command within the period
        Ac = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        Bc = np.array([[0.0], [1.0], [0.0]])
    held = _control().c2d(_control().ss(Ac, Bc, np.eye(3), np.zeros((3, 1))), T, "zoh")
    Ad, Bd = np.asarray(held.A), np.asarray(held.B)
    n, m = 6, 6
    zero_x, zero_w = np.zeros(n), np.zeros(m)
    rate_x, rate_w, acc_x, acc_w = zero_x.copy(), zero_w.copy(), zero_x.copy(), zero_w.copy()
    F = G = None
    if loop.feedforward == "filter":  # interval-mean derivatives of the filtered command (model §8)
        c = discretise(loop.omega_f, loop.zeta, T)
        F = np.array([[c.a11, c.a12], [c.a21, c.a22]])
        G = np.array([c.b1, c.b2])
        FI = F - np.eye(2)
        rate_x[3:5], acc_x[3:5] = FI[0] / T, FI[1] / T
        rate_w[0] = rate_w[1] = G[0] / T
        acc_w[0] = acc_w[1] = G[1] / T
    elif loop.feedforward == "flat":
        rate_w[4], acc_w[5] = 1.0, 1.0
    e_x, e_w = zero_x.copy(), zero_w.copy()
    e_x[0] = 1.0
    e_w[:3] = (-1.0, -1.0, 1.0)  # e = (phi + n_a) - (command + n_c)
    ed_x, ed_w = -rate_x, -rate_w
    ed_x[1] += 1.0
    ed_w[3] += 1.0  # e' = (phi' + n_g) - phi_d'
    s_x = ed_x + g.k1 * e_x
    s_x[5] += g.k2
    s_w = ed_w + g.k1 * e_w
    a_x = acc_x - g.k1 * ed_x - g.k2 * e_x - lam * s_x
    a_w = acc_w - g.k1 * ed_w - g.k2 * e_w - lam * s_w
    A, B = np.zeros((n, n)), np.zeros((n, m))
    A[:3, :3] = Ad
    A[:3, :] += Bd @ a_x[None, :]
    B[:3, :] = Bd @ a_w[None, :]
    if F is not None:
        A[3:5, 3:5] = F
        B[3:5, 0] = B[3:5, 1] = G
    A[5, :] += T * e_x
    A[5, 5] += 1.0
    B[5, :] = T * e_w
    C = np.vstack([np.eye(n)[0], np.eye(n)[2], s_x])
    D = np.vstack([np.array([-1.0, 0, 0, 0, 0, 0]), zero_w, s_w])
    return A, B, C, D


def _response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """H(e^{j theta}) for every theta: shape (len(theta), outputs, inputs)."""
    z = np.exp(1j * theta)
    M = z[:, None, None] * np.eye(len(A)) - A
    X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (len(z), *B.shape)))
    return C @ X + D


def _simulate(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """The outputs of x[k+1] = A x + B w, y = C x + D w from rest (the helix starts at rest) over the rows of `inputs`."""
    x = np.zeros(len(A))
    out = np.empty((len(inputs), len(C)))
    Bw = inputs @ B.T
    Dw = inputs @ D.T
    for k in range(len(inputs)):
        out[k] = C @ x
        x = A @ x + Bw[k]
    return out + Dw


def command_staircase(sources: NoiseSources, stop_time: float = 10.0, period_s: float = 1e-3,
                      reference: HelixParameters = HelixParameters(smoothness=4),
                      parameters: QuadrotorParameters = QuadrotorParameters()) -> tuple[np.ndarray, np.ndarray]:
    return _staircase(sources.hold_samples, sources.delay_samples, sources.pd, stop_time, period_s, reference,
                      parameters)


@lru_cache(maxsize=8)
def _staircase(hold: int, delay: int, pd: AxisPdGains, stop_time: float, period_s: float, reference: HelixParameters,
               parameters: QuadrotorParameters) -> tuple[np.ndarray, np.ndarray]:
    """(the desired roll of a vehicle on the helix measured without delay, the noise-free command) at every control
    period from 0 to stop_time [rad]. The command is the PD and the inversion on the states the position sensor
    holds: its sample D to D + Ts old against the reference now, v = a_d - kP (p_d(t_s) - p_d(t)) - kD (v_d(t_s) -
    v_d(t)) for a vehicle on the reference; the correction is a sawtooth at the sensor's rate."""
    t = np.arange(0.0, stop_time + 0.5 * period_s, period_s)
    tilt = math.radians(35.0)
    now = [helix(float(x), reference) for x in t]
    k = np.arange(len(t))
    held = np.maximum(k - k % hold - delay, 0)
    kP, kD = pd.kP, pd.kD

    def roll(r, s) -> float:
        v = (r.ax - kP * (s.x - r.x) - kD * (s.vx - r.vx), r.ay - kP * (s.y - r.y) - kD * (s.vy - r.vy),
             r.az - kP * (s.z - r.z) - kD * (s.vz - r.vz))
        return guarded_inversion(*v, r.psi, parameters.m, parameters.g, tilt)[1]

    smooth = np.array([roll(r, r) for r in now])
    staircase = np.array([roll(r, now[j]) for r, j in zip(now, held)])
    for a in (smooth, staircase):
        a.setflags(write=False)  # shared through the cache
    return smooth, staircase


def _spectra(sources: NoiseSources, theta: np.ndarray) -> np.ndarray:
    """Per-sample power spectra of the command, attitude and gyro noise at the angles theta (columns 1-3 of the
    inputs; two-sided, so that the variance is the mean over theta in [-pi, pi))."""
    N = sources.hold_samples
    half = theta / 2.0
    with np.errstate(invalid="ignore", divide="ignore"):
        held = np.where(np.abs(np.sin(half)) > 1e-12, np.sin(N * half) ** 2 / (N * np.sin(half) ** 2), float(N))
    return np.stack([sources.command_std_rad ** 2 * held, np.full_like(theta, sources.attitude_std_rad ** 2),
                     np.full_like(theta, sources.gyro_std_rad_s ** 2)], axis=1)


def predict(loop: FeedforwardLoop, sources: NoiseSources, *, inertia: float = QuadrotorParameters().Ix,
            stop_time: float = 10.0, reference: HelixParameters = HelixParameters(smoothness=4)) -> Prediction:
    """The attitude error against the noise-free command, the torque ripple at the rotors and the spread of s of
    `loop` under `sources` over a flight of `stop_time` along `reference` (see the module's docstring); the same
    arguments give the same (kept) Prediction.

    Raises:
        ValueError: when the law's gain has no stable fixed point (the linear model does not apply).
    """
    return _predict(loop, sources, inertia, stop_time, reference)


@lru_cache(maxsize=64)
def _predict(loop: FeedforwardLoop, sources: NoiseSources, inertia: float, stop_time: float,
             reference: HelixParameters) -> Prediction:
    T = loop.period_s
    smooth, staircase = command_staircase(sources, stop_time, T, reference)
    n = len(smooth)
    theta = np.linspace(0.0, math.pi, _NOISE_POINTS)  # the spectra are even, the responses Hermitian: [0, pi]
    weight = np.full(len(theta), 1.0 / (len(theta) - 1))  # the trapezoidal mean over [0, pi] = the mean over [-pi, pi)
    weight[0] = weight[-1] = 0.5 / (len(theta) - 1)
    spectra = _spectra(sources, theta)
    rate = np.gradient(smooth, T)
    inputs = np.zeros((n, 6))
    inputs[:, 0], inputs[:, 4], inputs[:, 5] = staircase, rate, np.gradient(rate, T)
    ripple_band = theta > 2.0 * math.pi * RIPPLE_CUTOFF_HZ * T

    def evaluate(lam: float) -> tuple[np.ndarray, np.ndarray]:
        A, B, C, D = _model(loop, lam)
        H = _response(A, B, C, D, theta)
        noise = np.abs(H[:, :, 1:4]) ** 2 * spectra[:, None, :]  # (theta, output, source)
        return noise, _simulate(A, B, C, D, inputs)

    def s_std(noise: np.ndarray, command: np.ndarray) -> float:
        return math.sqrt(float(weight @ noise[:, 2, :].sum(axis=1)) + float(np.mean(command[:, 2] ** 2)))

    def gain(lam: float) -> float:
        """The law's gain at the spread of s that the loop at `lam` predicts."""
        return loop.gains.lambda2 + loop.gains.lambda1 * random_input_gain(loop.switching, loop.width,
                                                                           max(s_std(*evaluate(lam)), 1e-30))

    # the gain inside the layer bounds the fixed point from above, lambda2 from below (N >= 0)
    top = loop.gains.lambda2 + loop.gains.lambda1 * (linear_slope(loop.switching) / loop.width
                                                     if loop.switching != "sign" else 1.0 / (1e-3 * loop.width + 1e-12))
    low = loop.gains.lambda2 * (1.0 + 1e-9)
    if gain(top) >= top:
        lam = top  # s stays inside the layer: the linear law
    else:
        try:
            lam = optimize.brentq(lambda x: gain(x) - x, low, top, xtol=1e-6, rtol=1e-6)
        except ValueError:
            raise ValueError(f"the gain on s has no fixed point for {loop}") from None
    noise, command = evaluate(lam)
    error_noise = {s: math.sqrt(float(weight @ noise[:, 0, i])) for i, s in enumerate(SOURCES)}
    ripple_noise = {s: inertia * math.sqrt(float(weight @ (noise[:, 1, i] * ripple_band))) for i, s in enumerate(SOURCES)}
    command_torque = np.fft.rfft(command[:, 1])
    band = np.fft.rfftfreq(n, T) > RIPPLE_CUTOFF_HZ
    share = np.full(len(command_torque), 2.0)
    share[0] = 1.0
    if n % 2 == 0:
        share[-1] = 1.0
    ripple_command = inertia * math.sqrt(float(np.sum(share[band] * np.abs(command_torque[band]) ** 2)) / n ** 2)
    error_command = math.sqrt(float(np.mean(command[:, 0] ** 2)))
    noise_error = math.sqrt(sum(v * v for v in error_noise.values()))
    ripple = {"command": math.hypot(ripple_noise["command"], ripple_command), "attitude": ripple_noise["attitude"],
              "gyro": ripple_noise["gyro"]}
    return Prediction(loop, lam, s_std(noise, command), math.hypot(error_command, noise_error), error_command,
                      noise_error, math.sqrt(sum(v * v for v in ripple.values())), ripple,
                      {"command": math.hypot(error_noise["command"], error_command), "attitude": error_noise["attitude"],
                       "gyro": error_noise["gyro"]})


@dataclass(frozen=True)
class BandwidthChoice:
    """The filter's bandwidth that minimises the predicted attitude error, with the predictions it was chosen from."""

    omega_f: float  # rad/s
    predictions: list[Prediction]  # one per candidate, in order
    zero: Prediction  # no feed-forward at all
    flat: Prediction  # the flat outputs' analytic derivatives

    @property
    def best(self) -> Prediction:
        return next(p for p in self.predictions if p.loop.omega_f == self.omega_f)

    def at(self, omega_f: float) -> Prediction:
        """The prediction at one of the candidates (ValueError if it was not one)."""
        for p in self.predictions:
            if math.isclose(p.loop.omega_f, omega_f):
                return p
        raise ValueError(f"omega_f = {omega_f:g} rad/s is not among the candidates")


def choose_bandwidth(sources: NoiseSources, loop: FeedforwardLoop = FeedforwardLoop(),
                     candidates: Sequence[float] = CANDIDATES_RAD_S, **options) -> BandwidthChoice:
    """Predict the loop at each candidate omega_f (and without feed-forward, and with the flat outputs') and pick the
    omega_f of least attitude error against the noise-free command; `options` go to `predict`."""
    predictions = [predict(replace(loop, feedforward="filter", omega_f=w), sources, **options) for w in candidates]
    best = min(predictions, key=lambda p: p.error_rad)
    return BandwidthChoice(best.loop.omega_f, predictions, predict(replace(loop, feedforward="zero"), sources, **options),
                           predict(replace(loop, feedforward="flat"), sources, **options))
