"""The LQG attitude controller (model §21): per axis a discrete LQR with an integral state on the model with the
motor lag, and a steady-state Kalman filter for the sensors' noise, gyro bias and delay.

Per axis and per unit inertia (the command u is an angular acceleration [rad/s^2], the torque I u), the model
sampled with a zero-order hold at Tc:

    a' = w,   w' = m,   tau_m m' = u - m        (angle, rate, the torque the rotors make / I)

is discretised exactly (`axis_model`). The LQR acts on (e, e', m - a_d'', int e), with u = a_d'' - K x, and its
gains come from the weights of Bryson's rule (`LqgWeights`) through the discrete Riccati equation. The Kalman
filter estimates (a, w, m, b): the gyro reads w + b, b a random walk, the attitude sensor a; their white noises,
the bias walk and the common delay D are the SensorModel's (model §15). With a delay of D samples the filter runs
on the measurements' time line and its estimate is carried to the present through the D commands sent since
(`predict`), which is the optimal estimate for a common delay. The design (`design_axis`) is plain Python
(`linalg.dare`), so that the block's defaults are computed, not typed in; `quadcosim design lqg` writes them
for a system's own plant, motors and sensors.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

from . import derivative_filter as dfilt
from .attitude_model import AxisModel, axis_model
from .ismc import IsmcInputs, attitude_errors, wrap_angle
from .linalg import Matrix, column, diagonal, kalman_gain, lqr_gain, zeros
from .motor import motor_parameters
from .parameters import QuadrotorParameters
from .sensors import REALISTIC_SENSORS


class LqgWeights(NamedTuple):
    """Bryson's rule: each weight is 1/tolerance^2 (math.inf: not weighted). Defaults and why: model §21."""

    angle_tolerance: float = 0.01  # rad
    rate_tolerance: float = math.inf  # rad/s
    integral_tolerance: float = 0.005  # rad s
    command_tolerance: float = 2.0  # rad/s^2, the angular-acceleration command


class LqgNoise(NamedTuple):
    """What the Kalman filter assumes, per sample: the SensorModel's noises and the model's errors (model §21)."""

    sigma_angle: float = REALISTIC_SENSORS["attitude"][0]  # rad, attitude white noise (SensorModel sigma_attitude)
    sigma_rate: float = REALISTIC_SENSORS["gyro"][0]  # rad/s, gyro white noise (sigma_gyro)
    bias_walk: float = REALISTIC_SENSORS["gyro"][1]  # rad/s per sqrt(s), gyro bias walk (bias_walk_gyro); 0: none
    disturbance: float = 1.0  # rad/s^2, unmodelled angular acceleration per sample (drifts, gusts, CG offset)
    torque: float = 0.1  # rad/s^2, error of the modelled rotor torque per sample (allocation, mismatch)


class AxisLqgGains(NamedTuple):
    """u = a_d'' - (k_e e + k_e_dot e' + k_m (m - a_d'') + k_int int e), and the filter's gain (rows: a, w, m, b;
    columns: the attitude and the gyro measurement)."""

    k_e: float  # 1/s^2
    k_e_dot: float  # 1/s
    k_m: float  # 1
    k_int: float  # 1/s^3
    l_a_angle: float  # 1
    l_a_gyro: float  # s
    l_w_angle: float  # 1/s
    l_w_gyro: float  # 1
    l_m_angle: float  # 1/s^2
    l_m_gyro: float  # 1/s
    l_b_angle: float  # 1/s
    l_b_gyro: float  # 1


def _tolerance_weight(tolerance: float, what: str) -> float:
    if not tolerance > 0.0:
        raise ValueError(f"the {what} tolerance must be > 0 (got {tolerance!r}; math.inf: not weighted)")
    return 0.0 if math.isinf(tolerance) else 1.0 / (tolerance * tolerance)


def lqr_model(tau_m: float, Tc: float) -> tuple[Matrix, Matrix]:
    """(A, B) of the LQR's model: (a, w, m) of `axis_model` and the integral I[k+1] = I[k] + Tc a[k]."""
    m = axis_model(tau_m, Tc)
    a = zeros(4, 4)
    for i in range(3):
        a[i][:3] = list(m.a[i])
    a[3][0], a[3][3] = Tc, 1.0
    return a, column([*m.b, 0.0])


def kalman_model(tau_m: float, Tc: float, bias: bool) -> tuple[Matrix, Matrix]:
    """(A, C) of the filter's model: (a, w, m[, b]) with the gyro reading w + b; without `bias` no b state."""
    m = axis_model(tau_m, Tc)
    n = 4 if bias else 3
    a = zeros(n, n)
    for i in range(3):
        a[i][:3] = list(m.a[i])
    if bias:
        a[3][3] = 1.0
    c = [[1.0, 0.0, 0.0] + [0.0] * (n - 3), [0.0, 1.0, 0.0] + [1.0] * (n - 3)]
    return a, c


def kalman_noise(noise: LqgNoise, Tc: float, bias: bool) -> tuple[Matrix, Matrix]:
    """(W, V): the disturbance enters as an acceleration held over the sample (G = (Tc^2/2, Tc, 0)), the torque
    error on m, the bias increment with variance bias_walk^2 Tc; V = diag(sigma_angle^2, sigma_rate^2)."""
    g = [0.5 * Tc * Tc, Tc, 0.0] + ([0.0] if bias else [])
    n = len(g)
    w = [[noise.disturbance ** 2 * g[i] * g[j] for j in range(n)] for i in range(n)]
    w[2][2] += noise.torque ** 2
    if bias:
        w[3][3] += noise.bias_walk ** 2 * Tc
    return w, diagonal([noise.sigma_angle ** 2, noise.sigma_rate ** 2])


def design_axis(tau_m: float, Tc: float, weights: LqgWeights = LqgWeights(),
                noise: LqgNoise = LqgNoise()) -> AxisLqgGains:
    """The LQR and Kalman gains of one axis (per unit inertia) from the motor lag, the sample period, the weights
    and the noise model.

    Raises ValueError for a tolerance <= 0, a sigma or the disturbance <= 0 (the filter needs them to be
    stabilising), a negative bias walk or torque error, or a Riccati equation without a stabilising solution.
    """
    for name in ("sigma_angle", "sigma_rate", "disturbance"):
        value = getattr(noise, name)
        if not (value > 0.0 and math.isfinite(value)):
            raise ValueError(f"the Kalman filter's {name} must be > 0 (got {value!r})")
    for name in ("bias_walk", "torque"):
        value = getattr(noise, name)
        if not (value >= 0.0 and math.isfinite(value)):
            raise ValueError(f"the Kalman filter's {name} must be >= 0 (got {value!r})")
    q = diagonal([_tolerance_weight(weights.angle_tolerance, "angle"),
                  _tolerance_weight(weights.rate_tolerance, "rate"), 0.0,
                  _tolerance_weight(weights.integral_tolerance, "integral")])
    command = _tolerance_weight(weights.command_tolerance, "command")
    if command == 0.0:
        raise ValueError("the command tolerance must be finite: an unweighted command has no optimal gain")
    a, b = lqr_model(tau_m, Tc)
    k = lqr_gain(a, b, q, [[command]])[0]
    bias = noise.bias_walk > 0.0
    ak, ck = kalman_model(tau_m, Tc, bias)
    w, v = kalman_noise(noise, Tc, bias)
    gain, _ = kalman_gain(ak, ck, w, v)
    rows = [list(r) for r in gain] + ([] if bias else [[0.0, 0.0]])
    return AxisLqgGains(k[0], k[1], k[2], k[3], *rows[0], *rows[1], *rows[2], *rows[3])


class LqgParameters(NamedTuple):
    Ix: float  # kg m^2, nominal inertias: torque = I u
    Iy: float
    Iz: float
    phi: AxisLqgGains
    theta: AxisLqgGains
    psi: AxisLqgGains
    model: AxisModel  # the filter's prediction model (the design's tau_m and Tc)
    delay: int  # D, the measurements' delay in samples
    derivative_mode: int
    filter: dfilt.FilterCoefficients | None
    yaw_feedforward: bool
    Tc: float


def lqg_parameters(Ix: float = 7.5e-3, Iy: float = 7.5e-3, Iz: float = 1.3e-2,
                   gains: tuple[AxisLqgGains, AxisLqgGains, AxisLqgGains] | None = None,
                   tau_m: float = 0.02, delay: float = 0.0, derivative_mode: int = dfilt.FILTER,
                   omega_f: float = 100.0, zeta: float = 1.0, yaw_feedforward: bool = True,
                   Tc: float = 1e-3) -> LqgParameters:
    """The law's constants; `gains` None designs them with the default weights and noise (`design_axis`).

    Raises ValueError for inertias or Tc <= 0, a negative tau_m, a delay [s] that is not a whole multiple of
    Tc, or an unknown derivative mode.
    """
    if not (Ix > 0.0 and Iy > 0.0 and Iz > 0.0):
        raise ValueError(f"the inertias must be > 0 (got {Ix!r}, {Iy!r}, {Iz!r})")
    model = axis_model(tau_m, Tc)
    n = round(delay / Tc)
    if not (delay >= 0.0 and abs(n * Tc - delay) <= 1e-9 * max(Tc, delay)):
        raise ValueError(f"the measurement delay {delay!r} s must be a whole multiple of Tc = {Tc!r} s")
    if derivative_mode not in dfilt.MODE_NAMES:
        raise ValueError(f"unknown derivative mode {derivative_mode!r}: use 0 zero, 1 filter, 2 diff, 3 inst")
    if gains is None:
        gains = (design_axis(tau_m, Tc),) * 3
    uses_filter = derivative_mode in (dfilt.FILTER, dfilt.FILTER_INSTANTANEOUS)
    return LqgParameters(Ix, Iy, Iz, *gains, model, int(n), derivative_mode,
                         dfilt.discretise(omega_f, zeta, Tc) if uses_filter else None, yaw_feedforward, Tc)


class AxisFilterState(NamedTuple):
    """The filter's a-priori estimate for the measurement of this sample (D samples old with a delay), the error
    integral and the commands sent since that measurement's instant (oldest first)."""

    a: float = 0.0  # rad
    w: float = 0.0  # rad/s
    m: float = 0.0  # rad/s^2
    b: float = 0.0  # rad/s
    integral: float = 0.0  # rad s
    commands: tuple[float, ...] = ()  # rad/s^2, the last D commands


class LqgState(NamedTuple):
    phi: AxisFilterState = AxisFilterState()
    theta: AxisFilterState = AxisFilterState()
    psi: AxisFilterState = AxisFilterState()
    phi_d_filter: dfilt.DerivativeState = dfilt.DerivativeState()
    theta_d_filter: dfilt.DerivativeState = dfilt.DerivativeState()
    started: bool = False


class LqgOutputs(NamedTuple):
    u2: float  # N m
    u3: float
    u4: float
    e_phi: float  # rad, error of the estimated attitude
    e_theta: float
    e_psi: float
    phi_hat: float  # rad, the present attitude estimate
    theta_hat: float
    psi_hat: float


def axis_update(x: AxisFilterState, angle: float, rate: float, g: AxisLqgGains,
                model: AxisModel) -> tuple[tuple[float, float, float, float], tuple[float, float, float]]:
    """(the filtered estimate (a, w, m, b) at the measurement's instant, the predicted present (a, w, m)) from the
    measured angle [rad] and Euler-angle rate [rad/s]; the angle's innovation is wrapped to (-pi, pi]."""
    r_angle = wrap_angle(angle - x.a)
    r_rate = rate - x.w - x.b
    a = x.a + g.l_a_angle * r_angle + g.l_a_gyro * r_rate
    w = x.w + g.l_w_angle * r_angle + g.l_w_gyro * r_rate
    m = x.m + g.l_m_angle * r_angle + g.l_m_gyro * r_rate
    b = x.b + g.l_b_angle * r_angle + g.l_b_gyro * r_rate
    present = predict((a, w, m), x.commands, model)
    return (a, w, m, b), present


def predict(x: tuple[float, float, float], commands: tuple[float, ...], model: AxisModel) -> tuple[float, float, float]:
    """The model's state after the commands (oldest first), from x = (a, w, m)."""
    a, w, m = x
    (a11, a12, a13), (_, a22, a23), (_, _, a33) = model.a
    b1, b2, b3 = model.b
    for u in commands:
        a, w, m = a11 * a + a12 * w + a13 * m + b1 * u, a22 * w + a23 * m + b2 * u, a33 * m + b3 * u
    return a, w, m


def axis_command(e: float, e_dot: float, m: float, accel_d: float, integral: float, g: AxisLqgGains) -> float:
    """u [rad/s^2] = a_d'' - (k_e e + k_e_dot e' + k_m (m - a_d'') + k_int int e)."""
    return accel_d - (g.k_e * e + g.k_e_dot * e_dot + g.k_m * (m - accel_d) + g.k_int * integral)


def axis_next(x: AxisFilterState, filtered: tuple[float, float, float, float], u: float, e: float,
              model: AxisModel, Tc: float) -> AxisFilterState:
    """The state for the next sample: the prediction through the command of the measurement's instant (u itself
    without a delay), the integral advanced by Tc e, the command appended to the delay line."""
    a, w, m, b = filtered
    commands = x.commands + (u,)
    a, w, m = predict((a, w, m), commands[:1], model)
    return AxisFilterState(a, w, m, b, x.integral + Tc * e, commands[1:])


def initial_axis(angle: float, rate: float, delay: int) -> AxisFilterState:
    """At the first sample: the estimate starts at the measurements, at rest torque-wise, with no bias; the
    commands before the start are the hover's (zero torque)."""
    return AxisFilterState(angle, rate, 0.0, 0.0, 0.0, (0.0,) * delay)


def lqg_step(x: LqgState, u: IsmcInputs, p: LqgParameters) -> tuple[LqgOutputs, LqgState]:
    """Outputs at sample k and the state at k+1. `u` has the fields of IsmcInputs (Omega_d is not read)."""
    if x.started:
        axes = (x.phi, x.theta, x.psi)
    else:
        axes = (initial_axis(u.phi, u.phi_dot, p.delay), initial_axis(u.theta, u.theta_dot, p.delay),
                initial_axis(u.psi, u.psi_dot, p.delay))
    gains = (p.phi, p.theta, p.psi)
    measured = ((u.phi, u.phi_dot), (u.theta, u.theta_dot), (u.psi, u.psi_dot))
    updates = [axis_update(s, angle, rate, g, p.model) for s, (angle, rate), g in zip(axes, measured, gains)]
    (ap, wp, mp), (at, wt, mt), (ay, wy, my) = (present for _, present in updates)
    estimated = IsmcInputs(ap, at, ay, wp, wt, wy, u.phi_d, u.theta_d, u.psi_d, u.psi_d_dot, u.psi_d_ddot, 0.0)
    e = attitude_errors(x.phi_d_filter, x.theta_d_filter, estimated, p.derivative_mode, p.Tc, p.filter,
                        p.yaw_feedforward)
    errors = ((e.e_phi, e.e_dot_phi, mp, e.accel_d_phi), (e.e_theta, e.e_dot_theta, mt, e.accel_d_theta),
              (e.e_psi, e.e_dot_psi, my, e.accel_d_psi))
    commands = [axis_command(err, err_dot, m, acc, s.integral, g)
                for (err, err_dot, m, acc), s, g in zip(errors, axes, gains)]
    nxt = [axis_next(s, filtered, c, err[0], p.model, p.Tc)
           for s, (filtered, _), c, err in zip(axes, updates, commands, errors)]
    out = LqgOutputs(p.Ix * commands[0], p.Iy * commands[1], p.Iz * commands[2], e.e_phi, e.e_theta, e.e_psi,
                     ap, at, ay)
    return out, LqgState(nxt[0], nxt[1], nxt[2], e.phi_d_filter, e.theta_d_filter, True)


class LqgDesign(NamedTuple):
    """A design and what it was made from: the block's parameters follow from it (model §21)."""

    tau_m: float  # s, the motors' time constant
    Tc: float  # s
    delay: float  # s, the attitude and gyro measurements' common delay
    inertias: tuple[float, float, float]  # kg m^2, Ix, Iy, Iz (torque = I u)
    weights: tuple[LqgWeights, LqgWeights, LqgWeights]  # roll, pitch, yaw
    noise: LqgNoise
    gains: tuple[AxisLqgGains, AxisLqgGains, AxisLqgGains]


def design(tau_m: float = 0.02, Tc: float = 1e-3, inertias: tuple[float, float, float] = (7.5e-3, 7.5e-3, 1.3e-2),
           weights: tuple[LqgWeights, LqgWeights, LqgWeights] = (LqgWeights(),) * 3, noise: LqgNoise = LqgNoise(),
           delay: float = 0.0) -> LqgDesign:
    """The three axes' gains (`design_axis`; an axis with the weights of one before reuses its gains: per unit
    inertia the axes' models are the same). Raises ValueError as design_axis and lqg_parameters do."""
    gains: list[AxisLqgGains] = []
    for i, w in enumerate(weights):
        same = next((gains[j] for j in range(i) if weights[j] == w), None)
        gains.append(same if same is not None else design_axis(tau_m, Tc, w, noise))
    lqg_parameters(*inertias, gains=(gains[0], gains[1], gains[2]), tau_m=tau_m, delay=delay, Tc=Tc)  # validates
    return LqgDesign(tau_m, Tc, delay, inertias, weights, noise, (gains[0], gains[1], gains[2]))


@lru_cache(maxsize=1)
def default_design() -> LqgDesign:
    """The design at the default weights and noise for Table 1's inertias, the 20 ms motors (model §14) and
    Tc = 1 ms: the LQG block's start values, computed once per process (the block's module runs at every
    instantiation, this one once)."""
    p = QuadrotorParameters()
    return design(motor_parameters().tau_m, 1e-3, (p.Ix, p.Iy, p.Iz))
