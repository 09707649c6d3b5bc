"""IsmcAttitudeController FMU: the integral sliding-mode inner loop of SPEC §6-§8."""

from __future__ import annotations

from ..core.ismc import IsmcInputs, IsmcParameters, IsmcState, ismc_parameters, ismc_step
from ..core.parameters import AxisIsmcGains, QuadrotorParameters
from ..core.switching import DESCRIPTIONS, NAMES, SAT
from ..fmi.slave import DefaultExperiment, SampledBlock
from ..fmi.variables import Item, boolean_parameter, enumeration_parameter, parameter
from .interface import (ATTITUDE_INPUTS, DERIVATIVE_PARAMETERS, GYRO_PARAMETER, NOMINAL_INERTIAS, OMEGA_D_INPUT,
                        SAMPLE_PERIOD, SLIDING_OUTPUT_NAMES, SLIDING_OUTPUTS)

_P = QuadrotorParameters()
_G = AxisIsmcGains()
#: the Enumeration's items: the functions' names, with their codes as values (fmus/core/switching.py)
SWITCHING_FUNCTIONS = tuple(Item(name, code, DESCRIPTIONS[code]) for code, name in NAMES.items())


def _axis_gains(axis: str, label: str):
    return (
        parameter(f"k1_{axis}", _G.k1, "1/s", f"{label}: sliding-surface gain on the error, s = e' + k1 e + k2 int(e)"),
        parameter(f"k2_{axis}", _G.k2, "1/s2", f"{label}: sliding-surface gain on the integral of the error"),
        parameter(f"lambda1_{axis}", _G.lambda1, "rad/s2", f"{label}: reaching-law switching gain, s' = -lambda1 sw(s) - lambda2 s"),
        parameter(f"lambda2_{axis}", _G.lambda2, "1/s", f"{label}: reaching-law proportional gain"),
    )


class IsmcAttitudeController(SampledBlock):
    """Integral sliding-mode attitude controller (SPEC §6-§8): attitude errors -> torques u2, u3, u4.

    Discrete-time, sample period Tc: the outputs at a sample follow that sample's inputs at once
    (direct feedthrough); doStep advances the error integrals and the derivative filter.
    """

    DEFAULT_EXPERIMENT = DefaultExperiment(0.0, 1.0, 1e-3)  # <= 1000 steps: fmpy keeps the step
    OUTPUT_NAMES = SLIDING_OUTPUT_NAMES
    VARIABLES = (
        *_axis_gains("phi", "roll"),
        *_axis_gains("theta", "pitch"),
        *_axis_gains("psi", "yaw"),
        *NOMINAL_INERTIAS,
        enumeration_parameter("switching", SAT, "switching function sw(s) of the reaching law: sign, sat, quasi "
                              "s/(|s|+w), tanh(s/w) or erf(s/w)", "SwitchingFunction", SWITCHING_FUNCTIONS),
        parameter("width", 0.01, "rad/s", "boundary-layer width w of sat, quasi, tanh and erf (ignored by sign)"),
        *DERIVATIVE_PARAMETERS,
        GYRO_PARAMETER,
        boolean_parameter("ism_init", False, "true integral sliding mode (SPEC §16): I(0) = -(e'(0) + k1 e(0))/k2, "
                          "so s(0) = 0 and there is no reaching phase; false: I(0) = 0 (the paper)"),
        SAMPLE_PERIOD,
        *ATTITUDE_INPUTS,
        OMEGA_D_INPUT,
        *SLIDING_OUTPUTS,
    )

    def initial_state(self) -> IsmcState:
        return IsmcState()

    def configure(self) -> IsmcParameters:
        for name in ("Ix", "Iy", "Iz", "Tc"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0 (got {getattr(self, name)!r})")
        nominal = QuadrotorParameters(Ix=self.Ix, Iy=self.Iy, Iz=self.Iz, Jr=self.Jr)
        return ismc_parameters(
            nominal,
            AxisIsmcGains(self.k1_phi, self.k2_phi, self.lambda1_phi, self.lambda2_phi),
            AxisIsmcGains(self.k1_theta, self.k2_theta, self.lambda1_theta, self.lambda2_theta),
            AxisIsmcGains(self.k1_psi, self.k2_psi, self.lambda1_psi, self.lambda2_psi),
            switching=self.switching, width=self.width, derivative_mode=self.derivative_mode,
            omega_f=self.omega_f, zeta=self.zeta_f, yaw_feedforward=self.yaw_ff, Tc=self.Tc, gyro=self.gyro,
            ism_init=self.ism_init,
        )

    def sample(self, state: IsmcState):
        u = IsmcInputs(self.phi, self.theta, self.psi, self.phi_dot, self.theta_dot, self.psi_dot,
                       self.phi_d, self.theta_d, self.psi_d, self.psi_d_dot, self.psi_d_ddot, self.Omega_d)
        return ismc_step(state, u, self._config)

