"""SuperTwistingAttitudeController FMU: the ISMC's surface with a super-twisting law (SPEC §16)."""

from __future__ import annotations

from ..core.ismc import IsmcInputs
from ..core.parameters import AxisIsmcGains, QuadrotorParameters
from ..core.sta import (ALPHA_FACTOR, BETA_FACTOR, DEFAULT_L, AxisStaGains, StaParameters, StaState, levant_gains,
                        sta_parameters, sta_step)
from ..fmi.slave import DefaultExperiment, SampledBlock
from ..fmi.variables import boolean_parameter, output, parameter
from .interface import (ATTITUDE_INPUTS, DERIVATIVE_PARAMETERS, GYRO_PARAMETER, NOMINAL_INERTIAS, OMEGA_D_INPUT,
                        SAMPLE_PERIOD, SLIDING_OUTPUT_NAMES, SLIDING_OUTPUTS)

_P = QuadrotorParameters()
_G = AxisIsmcGains()
_AXES = (("phi", "roll"), ("theta", "pitch"), ("psi", "yaw"))



def _axis_parameters(axis: str, label: str):
    return (
        parameter(f"k1_{axis}", _G.k1, "1/s", f"{label}: sliding-surface gain on the error, s = e' + k1 e + k2 int(e)"),
        parameter(f"k2_{axis}", _G.k2, "1/s2", f"{label}: sliding-surface gain on the integral of the error"),
        parameter(f"lambda2_{axis}", _G.lambda2, "1/s", f"{label}: linear term -lambda2 s of the law"),
        parameter(f"L_{axis}", DEFAULT_L, "rad/s3", f"{label}: bound L of |d/dt(matched disturbance / inertia)|; "
                  f"alpha = alpha_factor sqrt(L), beta = beta_factor L (default: model §16)"),
    )


class SuperTwistingAttitudeController(SampledBlock):
    """Super-twisting attitude controller (SPEC §16): the ISMC's surface and feed-forward, continuous control.

    nu = -alpha |s|^(1/2) sgn(s) + z, z' = -beta sgn(s), plus -lambda2 s: the switching is integrated into z,
    so the torque is continuous; s -> 0 in finite time if |d/dt(Delta/I)| <= L. Discrete-time, sample
    period Tc, direct feedthrough (the interface of the ISMC, plus the integral terms z).
    """

    DEFAULT_EXPERIMENT = DefaultExperiment(0.0, 1.0, 1e-3)  # a 0.1 rad roll step, as the ISMC alone
    OUTPUT_NAMES = SLIDING_OUTPUT_NAMES + ("z_phi", "z_theta", "z_psi")
    VARIABLES = (
        *(v for axis, label in _AXES for v in _axis_parameters(axis, label)),
        parameter("alpha_factor", ALPHA_FACTOR, "1", "alpha = alpha_factor sqrt(L) (Levant: 1.5)"),
        parameter("beta_factor", BETA_FACTOR, "1", "beta = beta_factor L (Levant: 1.1)"),
        *NOMINAL_INERTIAS,
        *DERIVATIVE_PARAMETERS,
        GYRO_PARAMETER,
        boolean_parameter("ism_init", False, "I(0) = -(e'(0) + k1 e(0))/k2, so s(0) = 0 (SPEC §16); false: I(0) = 0"),
        SAMPLE_PERIOD,
        *ATTITUDE_INPUTS,
        OMEGA_D_INPUT,
        *SLIDING_OUTPUTS,
        output("z_phi", "rad/s2", "roll integral term z of the super-twisting law", (), "discrete"),
        output("z_theta", "rad/s2", "pitch integral term z", (), "discrete"),
        output("z_psi", "rad/s2", "yaw integral term z", (), "discrete"),
    )

    def initial_state(self) -> StaState:
        return StaState()

    def configure(self) -> StaParameters:
        for name in ("Ix", "Iy", "Iz", "Tc"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0 (got {getattr(self, name)!r})")
        surfaces, gains = [], []
        for axis, _ in _AXES:
            surfaces.append(AxisIsmcGains(getattr(self, f"k1_{axis}"), getattr(self, f"k2_{axis}"), 0.0,
                                          getattr(self, f"lambda2_{axis}")))
            try:
                gains.append(AxisStaGains(*levant_gains(getattr(self, f"L_{axis}"), self.alpha_factor, self.beta_factor)))
            except ValueError as error:
                raise ValueError(f"L_{axis}: {error}") from None
        return sta_parameters(
            QuadrotorParameters(Ix=self.Ix, Iy=self.Iy, Iz=self.Iz, Jr=self.Jr), tuple(surfaces), tuple(gains),
            derivative_mode=self.derivative_mode, omega_f=self.omega_f, zeta=self.zeta_f,
            yaw_feedforward=self.yaw_ff, Tc=self.Tc, gyro=self.gyro, ism_init=self.ism_init)

    def sample(self, state: StaState):
        u = IsmcInputs(self.phi, self.theta, self.psi, self.phi_dot, self.theta_dot, self.psi_dot,
                       self.phi_d, self.theta_d, self.psi_d, self.psi_d_dot, self.psi_d_ddot, self.Omega_d)
        return sta_step(state, u, self._config)
