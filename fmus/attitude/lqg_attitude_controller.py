"""LqgAttitudeController FMU: per axis a discrete LQR with an integral state and a steady-state Kalman filter
(model §21), swapped in for the ISMC by an .ssd edit."""

from __future__ import annotations

from typing import Mapping

from ..core.ismc import IsmcInputs
from ..core.lqg import (AxisLqgGains, LqgDesign, LqgNoise, LqgParameters, LqgState, LqgWeights, default_design,
                        design, lqg_parameters, lqg_step)
from ..core.derivative_filter import REALISTIC_OMEGA_F
from ..core.parameters import QuadrotorParameters
from ..fmi.slave import DefaultExperiment, SampledBlock
from ..fmi.variables import output, parameter
from .interface import ATTITUDE_INPUTS, DERIVATIVE_PARAMETERS, SAMPLE_PERIOD

_P = QuadrotorParameters()
_AXES = (("phi", "roll"), ("theta", "pitch"), ("psi", "yaw"))
#: each gain: unit and meaning (the fields of AxisLqgGains)
_GAINS = {
    "k_e": ("1/s2", "LQR gain on the error e = a_hat - a_d"),
    "k_e_dot": ("1/s", "LQR gain on the error rate"),
    "k_m": ("1", "LQR gain on the rotors' torque per unit inertia, m_hat - a_d''"),
    "k_int": ("1/s3", "LQR gain on the error's integral"),
    "l_a_angle": ("1", "Kalman gain: angle estimate from the attitude innovation"),
    "l_a_gyro": ("s", "Kalman gain: angle estimate from the gyro innovation"),
    "l_w_angle": ("1/s", "Kalman gain: rate estimate from the attitude innovation"),
    "l_w_gyro": ("1", "Kalman gain: rate estimate from the gyro innovation"),
    "l_m_angle": ("1/s2", "Kalman gain: torque estimate from the attitude innovation"),
    "l_m_gyro": ("1/s", "Kalman gain: torque estimate from the gyro innovation"),
    "l_b_angle": ("1/s", "Kalman gain: gyro bias estimate from the attitude innovation"),
    "l_b_gyro": ("1", "Kalman gain: gyro bias estimate from the gyro innovation"),
}


def design_for(plant: Mapping[str, float], motors: Mapping[str, float] | None, sensors: Mapping[str, float] | None,
               Tc: float = 1e-3, weights: tuple[LqgWeights, LqgWeights, LqgWeights] = (LqgWeights(),) * 3,
               noise: LqgNoise = LqgNoise()) -> LqgDesign:
    """The design for a system's blocks, given their parameter values by name: the QuadrotorPlant's inertias, the
    MotorDynamics' tau_m (None: no motor block, tau_m = 0) and the SensorModel's attitude and gyro noise, gyro bias
    walk and delay (which replace those of `noise`; its disturbance and torque error are the filter's own weights).

    Raises ValueError (naming the parameters) when there is no sensor block, the attitude and gyro delays differ,
    or either is sampled slower than Tc: the steady-state filter needs a measurement of both at every sample.
    """
    if sensors is None:
        raise ValueError("the system has no SensorModel: the Kalman filter is designed for the sensors' noise "
                         "(sigma_attitude, sigma_gyro, bias_walk_gyro, delay_*)")
    delays = (sensors["delay_attitude"], sensors["delay_gyro"])
    if abs(delays[0] - delays[1]) > 1e-12:
        raise ValueError(f"delay_attitude = {delays[0]:g} s and delay_gyro = {delays[1]:g} s differ: the filter "
                         "carries one common delay to the present")
    for group in ("attitude", "gyro"):
        period = sensors[f"sample_period_{group}"]
        if abs(period - Tc) > 1e-9 * Tc:
            raise ValueError(f"sample_period_{group} = {period:g} s is not the controller's Tc = {Tc:g} s: the "
                             "steady-state filter needs a measurement at every sample")
    noise = noise._replace(sigma_angle=sensors["sigma_attitude"], sigma_rate=sensors["sigma_gyro"],
                           bias_walk=sensors["bias_walk_gyro"])
    tau_m = motors["tau_m"] if motors is not None else 0.0
    return design(tau_m, Tc, (plant["Ix"], plant["Iy"], plant["Iz"]), weights, noise, delays[0])


def parameter_values(d: LqgDesign) -> dict[str, float]:
    """The block's parameters that a design sets: every gain, the inertias, tau_m, delay and Tc, and the desired-angle
    filter at the sensed loop's REALISTIC_OMEGA_F (a design is for a loop with sensors: model §20)."""
    values = {f"{name}_{axis}": value for (axis, _), g in zip(_AXES, d.gains) for name, value in g._asdict().items()}
    values.update(zip(("Ix", "Iy", "Iz"), d.inertias))
    values.update(tau_m=d.tau_m, delay=d.delay, Tc=d.Tc, omega_f=REALISTIC_OMEGA_F)
    return values


def design_description(d: LqgDesign) -> str:
    """One line that says what a design was made from (the parameter set's description)."""
    def tolerances(w: LqgWeights) -> str:
        return (f"angle {w.angle_tolerance:g} rad, rate {w.rate_tolerance:g} rad/s, integral {w.integral_tolerance:g} "
                f"rad s, command {w.command_tolerance:g} rad/s2")
    axes = tolerances(d.weights[0]) if len(set(d.weights)) == 1 else "; ".join(
        f"{label} {tolerances(w)}" for (_, label), w in zip(_AXES, d.weights))
    n = d.noise
    return (f"model §21, quadcosim design lqg: Bryson tolerances {axes}; Kalman filter: sigma_angle {n.sigma_angle:g} "
            f"rad, sigma_rate {n.sigma_rate:g} rad/s, bias walk {n.bias_walk:g} rad/s/sqrt(s), disturbance "
            f"{n.disturbance:g} rad/s2, torque error {n.torque:g} rad/s2 per sample; tau_m {d.tau_m:g} s, Tc {d.Tc:g} s, "
            f"delay {d.delay:g} s; omega_f {REALISTIC_OMEGA_F:g} rad/s (model §20)")


def _gain_parameters(axis: str, label: str):
    gains = default_design().gains[[a for a, _ in _AXES].index(axis)]._asdict()
    return tuple(parameter(f"{name}_{axis}", gains[name], unit, f"{label}: {what} (quadcosim design lqg)")
                 for name, (unit, what) in _GAINS.items())


def _outputs():
    deps = {"phi": ("phi", "phi_dot", "phi_d"), "theta": ("theta", "theta_dot", "theta_d"),
            "psi": ("psi", "psi_dot", "psi_d", "psi_d_dot", "psi_d_ddot")}
    for torque, (axis, label) in zip(("u2", "u3", "u4"), _AXES):
        yield output(torque, "N.m", f"commanded {label} torque", deps[axis], "discrete")
    for axis, label in _AXES:
        yield output(f"e_{axis}", "rad", f"{label} error of the estimate, {axis}_hat - {axis}_d"
                     + (", wrapped to (-pi, pi]" if axis == "psi" else ""), deps[axis][:3], "discrete")
    for axis, label in _AXES:
        yield output(f"{axis}_hat", "rad", f"{label} angle estimated by the Kalman filter, at the present",
                     deps[axis][:2], "discrete")


class LqgAttitudeController(SampledBlock):
    """LQG attitude controller (model §21): a Kalman filter per axis and an LQR with an integral state.

    Per axis and unit inertia the model is the double integrator behind the motor lag tau_m; the filter
    estimates angle, rate, rotor torque and gyro bias from the measured angle and rate (a common delay
    carried to the present through the commands sent since), and u = I [a_d'' - K x]. The gains are
    designed by `quadcosim design lqg` from the plant, motors, sensors and stated weights; the defaults are
    that design for Table 1, 20 ms motors and the model §15 sensors. Discrete-time, sample period Tc, direct
    feedthrough (the interface of the PID: no Omega_d).
    """

    DEFAULT_EXPERIMENT = DefaultExperiment(0.0, 1.0, 1e-3)
    OUTPUT_NAMES = ("u2", "u3", "u4", "e_phi", "e_theta", "e_psi", "phi_hat", "theta_hat", "psi_hat")
    VARIABLES = (
        *(v for axis, label in _AXES for v in _gain_parameters(axis, label)),
        parameter("Ix", _P.Ix, "kg.m2", "nominal moment of inertia about x (torque = Ix u)"),
        parameter("Iy", _P.Iy, "kg.m2", "nominal moment of inertia about y"),
        parameter("Iz", _P.Iz, "kg.m2", "nominal moment of inertia about z"),
        parameter("tau_m", default_design().tau_m, "s", "motor time constant of the filter's model (the design's)"),
        parameter("delay", 0.0, "s", "delay of the attitude and gyro measurements (the design's), a whole "
                  "multiple of Tc: the filter's estimate is carried to the present"),
        *DERIVATIVE_PARAMETERS,
        SAMPLE_PERIOD,
        *ATTITUDE_INPUTS,
        *_outputs(),
    )
    # ---- generated by `python -m fmus.fmi.annotations` from VARIABLES: do not edit ----
    k_e_phi: float
    k_e_dot_phi: float
    k_m_phi: float
    k_int_phi: float
    l_a_angle_phi: float
    l_a_gyro_phi: float
    l_w_angle_phi: float
    l_w_gyro_phi: float
    l_m_angle_phi: float
    l_m_gyro_phi: float
    l_b_angle_phi: float
    l_b_gyro_phi: float
    k_e_theta: float
    k_e_dot_theta: float
    k_m_theta: float
    k_int_theta: float
    l_a_angle_theta: float
    l_a_gyro_theta: float
    l_w_angle_theta: float
    l_w_gyro_theta: float
    l_m_angle_theta: float
    l_m_gyro_theta: float
    l_b_angle_theta: float
    l_b_gyro_theta: float
    k_e_psi: float
    k_e_dot_psi: float
    k_m_psi: float
    k_int_psi: float
    l_a_angle_psi: float
    l_a_gyro_psi: float
    l_w_angle_psi: float
    l_w_gyro_psi: float
    l_m_angle_psi: float
    l_m_gyro_psi: float
    l_b_angle_psi: float
    l_b_gyro_psi: float
    Ix: float
    Iy: float
    Iz: float
    tau_m: float
    delay: float
    derivative_mode: int
    omega_f: float
    zeta_f: float
    yaw_ff: bool
    Tc: float
    phi: float
    theta: float
    psi: float
    phi_dot: float
    theta_dot: float
    psi_dot: float
    phi_d: float
    theta_d: float
    psi_d: float
    psi_d_dot: float
    psi_d_ddot: float
    u2: float
    u3: float
    u4: float
    e_phi: float
    e_theta: float
    e_psi: float
    phi_hat: float
    theta_hat: float
    psi_hat: float
    # ---- end of the generated annotations ----

    def initial_state(self) -> LqgState:
        return LqgState()

    def configure(self) -> LqgParameters:
        gains = tuple(AxisLqgGains(*(getattr(self, f"{name}_{axis}") for name in _GAINS)) for axis, _ in _AXES)
        return lqg_parameters(self.Ix, self.Iy, self.Iz, gains, tau_m=self.tau_m, delay=self.delay,  # type: ignore[arg-type]
                              derivative_mode=self.derivative_mode, omega_f=self.omega_f, zeta=self.zeta_f,
                              yaw_feedforward=self.yaw_ff, Tc=self.Tc)

    def sample(self, state: LqgState):
        u = IsmcInputs(self.phi, self.theta, self.psi, self.phi_dot, self.theta_dot, self.psi_dot,
                       self.phi_d, self.theta_d, self.psi_d, self.psi_d_dot, self.psi_d_ddot, 0.0)
        return lqg_step(state, u, self._config)
