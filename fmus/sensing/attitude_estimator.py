"""AttitudeEstimator FMU: the complementary filter of SPEC §15 between the sensors and the attitude controller."""

from __future__ import annotations

from ..core.estimator import EstimatorState, blend, estimator_step
from ..fmi.slave import DefaultExperiment, SampledBlock
from ..fmi.variables import input, output, parameter

_AXES = (("phi", "roll"), ("theta", "pitch"), ("psi", "yaw"))


class AttitudeEstimator(SampledBlock):
    """Attitude estimator (SPEC §15): per axis a complementary filter of the gyro rate and the attitude.

    a_hat[k+1] = alpha (a_hat[k] + Tc w[k]) + (1 - alpha) a_meas[k+1], alpha = tau_c / (tau_c + Tc): the
    measured attitude below 1/tau_c, the integrated rate above; a rate bias b leaves an error tau_c b.
    Starts at the first measurement; the rates pass through. Alone: a 0.05 rad/s roll-rate bias on a
    level attitude measurement settles at an error of tau_c 0.05 = 5 mrad within a few tau_c.
    """

    DEFAULT_EXPERIMENT = DefaultExperiment(0.0, 1.0, 1e-3)
    OUTPUT_NAMES = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")
    VARIABLES = (
        parameter("tau_c", 0.1, "s", "crossover time constant: the attitude measurement is trusted below 1/tau_c"),
        parameter("Tc", 1e-3, "s", "sample period; the communication step must divide it"),
        *(input(f"{a}_meas", 0.0, "rad", f"measured {label} angle") for a, label in _AXES),
        input("phi_dot_meas", 0.05, "rad/s", "measured roll Euler-angle rate (start: a 0.05 rad/s bias)"),
        input("theta_dot_meas", 0.0, "rad/s", "measured pitch Euler-angle rate"),
        input("psi_dot_meas", 0.0, "rad/s", "measured yaw Euler-angle rate"),
        *(output(a, "rad", f"estimated {label} angle", (f"{a}_meas",), "discrete") for a, label in _AXES),
        *(output(f"{a}_dot", "rad/s", f"{label} Euler-angle rate (the measurement, passed through)",
                 (f"{a}_dot_meas",), "discrete") for a, label in _AXES),
    )

    def initial_state(self) -> EstimatorState:
        return EstimatorState()

    def configure(self) -> float:
        return blend(self.tau_c, self.Tc)

    def sample(self, state: EstimatorState):
        rates = (self.phi_dot_meas, self.theta_dot_meas, self.psi_dot_meas)
        estimate, nxt = estimator_step(state, (self.phi_meas, self.theta_meas, self.psi_meas), rates,
                                       self._config, self.Tc)
        return estimate + rates, nxt
