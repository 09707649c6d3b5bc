"""IndiAttitudeController FMU: incremental nonlinear dynamic inversion on the filtered angular acceleration and the
measured rotor speeds, with a linear outer law on the attitude (model §22), swapped in for the ISMC by an .ssd
edit (its rotor-speed inputs come from the sensor block)."""

from __future__ import annotations

from ..core.indi import (OMEGA_A, ZETA_A, AxisIndiGains, IndiInputs, IndiParameters, IndiState, indi_parameters,
                         indi_step)
from ..core.parameters import QuadrotorParameters
from ..fmi.slave import DefaultExperiment, SampledBlock
from ..fmi.variables import input, output, parameter
from .interface import ATTITUDE_INPUTS, DERIVATIVE_PARAMETERS, SAMPLE_PERIOD

_P = QuadrotorParameters()
_G = AxisIndiGains()
_AXES = (("phi", "roll"), ("theta", "pitch"), ("psi", "yaw"))
_ROTORS = ("Omega1", "Omega2", "Omega3", "Omega4")
_HOVER = _P.hover_rotor_speed_rad_s


def _gains(axis: str, label: str):
    return (
        parameter(f"kP_{axis}", _G.kP, "1/s2", f"{label}: outer law nu = a_d'' - kP e - kD e', proportional gain"),
        parameter(f"kD_{axis}", _G.kD, "1/s", f"{label}: outer law, derivative gain"),
    )


class IndiAttitudeController(SampledBlock):
    """INDI attitude controller (model §22): u = I (nu - alpha) + the torque of the measured rotor speeds.

    Per axis the angular acceleration alpha is the backward difference of the measured rate and the applied
    torque that of the measured rotor speeds (eq. 9, nominal b, d, l), both through the same second-order
    low-pass (omega_a, zeta_a), so that the increment cancels the applied torque and whatever else acts;
    the outer law nu = a_d'' - kP e - kD e' is linear. `sync` delays alpha by the rotor speeds' extra delay.
    Discrete-time, sample period Tc, direct feedthrough. Alone it answers its default roll step at hover.
    """

    DEFAULT_EXPERIMENT = DefaultExperiment(0.0, 1.0, 1e-3)
    OUTPUT_NAMES = ("u2", "u3", "u4", "e_phi", "e_theta", "e_psi", "accel_phi", "accel_theta", "accel_psi")
    VARIABLES = (
        *(v for axis, label in _AXES for v in _gains(axis, label)),
        parameter("Ix", _P.Ix, "kg.m2", "nominal moment of inertia about x (the control effectiveness)"),
        parameter("Iy", _P.Iy, "kg.m2", "nominal moment of inertia about y"),
        parameter("Iz", _P.Iz, "kg.m2", "nominal moment of inertia about z"),
        parameter("b", _P.b, "N.s2", "nominal rotor thrust coefficient: measured speeds -> torques (eq. 9)"),
        parameter("d", _P.d, "N.m.s2", "nominal rotor drag coefficient"),
        parameter("l", _P.l, "m", "nominal arm length"),
        parameter("omega_a", OMEGA_A, "rad/s", "natural frequency of the filter of the acceleration and the torque"),
        parameter("zeta_a", ZETA_A, "1", "damping ratio of that filter"),
        parameter("sync", 0.0, "s", "delay of the acceleration estimate, a whole multiple of Tc: the rotor-speed "
                  "measurement's delay minus the gyro's, so that both filtered signals describe one interval"),
        *DERIVATIVE_PARAMETERS,
        SAMPLE_PERIOD,
        *ATTITUDE_INPUTS,
        *(input(r, _HOVER, "rad/s", f"measured speed of rotor {r[-1]} (from the sensors; start: hover)")
          for r in _ROTORS),
        output("u2", "N.m", "commanded roll torque", ("phi", "phi_d", "phi_dot", "Omega2", "Omega4"), "discrete"),
        output("u3", "N.m", "commanded pitch torque", ("theta", "theta_d", "theta_dot", "Omega1", "Omega3"),
               "discrete"),
        output("u4", "N.m", "commanded yaw torque", ("psi", "psi_d", "psi_dot", "psi_d_dot", "psi_d_ddot", *_ROTORS),
               "discrete"),
        output("e_phi", "rad", "roll error phi - phi_d", ("phi", "phi_d"), "discrete"),
        output("e_theta", "rad", "pitch error theta - theta_d", ("theta", "theta_d"), "discrete"),
        output("e_psi", "rad", "yaw error, wrapped to (-pi, pi]", ("psi", "psi_d"), "discrete"),
        output("accel_phi", "rad/s2", "filtered roll angular acceleration alpha", ("phi_dot",), "discrete"),
        output("accel_theta", "rad/s2", "filtered pitch angular acceleration", ("theta_dot",), "discrete"),
        output("accel_psi", "rad/s2", "filtered yaw angular acceleration", ("psi_dot",), "discrete"),
    )

    def initial_state(self) -> IndiState:
        return IndiState()

    def configure(self) -> IndiParameters:
        gains = tuple(AxisIndiGains(getattr(self, f"kP_{a}"), getattr(self, f"kD_{a}")) for a, _ in _AXES)
        return indi_parameters(self.Ix, self.Iy, self.Iz, self.b, self.d, self.l, gains,  # type: ignore[arg-type]
                               omega_a=self.omega_a, zeta_a=self.zeta_a, sync=self.sync,
                               derivative_mode=self.derivative_mode, omega_f=self.omega_f, zeta=self.zeta_f,
                               yaw_feedforward=self.yaw_ff, Tc=self.Tc)

    def sample(self, state: IndiState):
        u = IndiInputs(self.phi, self.theta, self.psi, self.phi_dot, self.theta_dot, self.psi_dot,
                       self.phi_d, self.theta_d, self.psi_d, self.psi_d_dot, self.psi_d_ddot,
                       self.Omega1, self.Omega2, self.Omega3, self.Omega4)
        return indi_step(state, u, self._config)
