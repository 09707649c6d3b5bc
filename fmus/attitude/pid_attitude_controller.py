"""PidAttitudeController FMU: a conventional computed-torque PID that swaps in for the ISMC."""

from __future__ import annotations

from ..core.parameters import QuadrotorParameters
from ..core.pid_attitude import AxisPidGains, PidInputs, PidParameters, PidState, pid_parameters, pid_step
from ..fmi.slave import DefaultExperiment, SampledBlock
from ..fmi.variables import boolean_parameter, input, integer_parameter, output, parameter
from .interface import ATTITUDE_INPUTS, DERIVATIVE_PARAMETERS, SAMPLE_PERIOD

_ROLL = ("phi", "phi_d", "phi_dot", "theta_dot", "psi_dot", "Omega_d")  # the drifts with drift_ff
_PITCH = ("theta", "theta_d", "theta_dot", "phi_dot", "psi_dot", "Omega_d")
_YAW = ("psi", "psi_d", "psi_dot", "psi_d_dot", "psi_d_ddot", "phi_dot", "theta_dot")

_P = QuadrotorParameters()
_G = AxisPidGains()


def _gains(axis: str, label: str):
    return (
        parameter(f"kP_{axis}", _G.kP, "1/s2", f"{label}: proportional gain, u = I (a_d'' - kP e - kD e' - kI int(e))"),
        parameter(f"kD_{axis}", _G.kD, "1/s", f"{label}: derivative gain"),
        parameter(f"kI_{axis}", _G.kI, "1/s3", f"{label}: integral gain"),
    )


class PidAttitudeController(SampledBlock):
    """Computed-torque PID attitude controller: the same interface as the ISMC minus the sliding variables.

    Discrete-time, sample period Tc, direct feedthrough; doStep advances the integrals and filters.
    By default it cancels no drift and reads no Omega_d; with drift_ff it cancels the cross-coupling and
    gyroscopic terms as the ISMC does, and with the gains of parameters/PidAttitudeController-matched.ssv
    it is then the ISMC's linear law inside the boundary layer (SPEC §16).
    """

    DEFAULT_EXPERIMENT = DefaultExperiment(0.0, 1.0, 1e-3)
    OUTPUT_NAMES = ("u2", "u3", "u4", "e_phi", "e_theta", "e_psi")
    VARIABLES = (
        *_gains("phi", "roll"),
        *_gains("theta", "pitch"),
        *_gains("psi", "yaw"),
        parameter("Ix", _P.Ix, "kg.m2", "nominal moment of inertia about x"),
        parameter("Iy", _P.Iy, "kg.m2", "nominal moment of inertia about y"),
        parameter("Iz", _P.Iz, "kg.m2", "nominal moment of inertia about z"),
        boolean_parameter("drift_ff", False, "cancel the cross-coupling and gyroscopic terms of eq. (8) as the ISMC "
                          "does (uses Jr, gyro and the Omega_d input); false: a plain computed-torque PID"),
        parameter("Jr", _P.Jr, "kg.m2", "nominal rotor inertia (drift_ff only)"),
        integer_parameter("gyro", 0, "sign of the gyroscopic term in u3 (drift_ff only): 0 = +a4 phi' Omega_d "
                          "(corrected), 1 = as printed", 0, 1),
        *DERIVATIVE_PARAMETERS,
        SAMPLE_PERIOD,
        *ATTITUDE_INPUTS,
        input("Omega_d", 0.0, "rad/s", "gyroscopic rotor-speed sum of the last applied command (drift_ff only)"),
        output("u2", "N.m", "commanded roll torque", _ROLL, "discrete"),
        output("u3", "N.m", "commanded pitch torque", _PITCH, "discrete"),
        output("u4", "N.m", "commanded yaw torque", _YAW, "discrete"),
        output("e_phi", "rad", "roll error phi - phi_d", ("phi", "phi_d"), "discrete"),
        output("e_theta", "rad", "pitch error theta - theta_d", ("theta", "theta_d"), "discrete"),
        output("e_psi", "rad", "yaw error, wrapped to (-pi, pi]", ("psi", "psi_d"), "discrete"),
    )

    def initial_state(self) -> PidState:
        return PidState()

    def configure(self) -> PidParameters:
        return pid_parameters(
            self.Ix, self.Iy, self.Iz,
            AxisPidGains(self.kP_phi, self.kD_phi, self.kI_phi),
            AxisPidGains(self.kP_theta, self.kD_theta, self.kI_theta),
            AxisPidGains(self.kP_psi, self.kD_psi, self.kI_psi),
            derivative_mode=self.derivative_mode, omega_f=self.omega_f, zeta=self.zeta_f,
            yaw_feedforward=self.yaw_ff, Tc=self.Tc, drift_ff=self.drift_ff, Jr=self.Jr, gyro=self.gyro)

    def sample(self, state: PidState):
        u = PidInputs(self.phi, self.theta, self.psi, self.phi_dot, self.theta_dot, self.psi_dot,
                      self.phi_d, self.theta_d, self.psi_d, self.psi_d_dot, self.psi_d_ddot, self.Omega_d)
        return pid_step(state, u, self._config)
