"""PdPositionController FMU: PD outer loop and the virtual-control inversion of eq. (30)-(32) (SPEC §8)."""

from __future__ import annotations

import math

from ..core.parameters import AxisPdGains, QuadrotorParameters
from ..core.position import PositionInputs, PositionParameters, PositionState, position_parameters, position_step
from ..fmi.slave import DefaultExperiment, SampledBlock
from ..fmi.variables import boolean_parameter, input, output, parameter

_P = QuadrotorParameters()
_G = AxisPdGains()

_THRUST = ("x", "y", "z", "vx", "vy", "vz", "x_d", "y_d", "z_d", "vx_d", "vy_d", "vz_d", "ax_d", "ay_d", "az_d")
_ANGLES = _THRUST + ("psi_d",)


def _axis_gains(axis: str):
    return (
        parameter(f"kP_{axis}", _G.kP, "1/s2", f"{axis}: proportional gain, v = c_ff a_d - kP e - kD e' - kI int(e)"),
        parameter(f"kD_{axis}", _G.kD, "1/s", f"{axis}: derivative gain"),
        parameter(f"kI_{axis}", _G.kI, "1/s3", f"{axis}: integral gain (0 = the paper's PD)"),
    )


class PdPositionController(SampledBlock):
    """PD position controller with inversion (SPEC §8): position errors -> thrust u1 and desired roll/pitch.

    Discrete-time, sample period Tc, direct feedthrough; doStep advances the optional error integrals.
    """

    DEFAULT_EXPERIMENT = DefaultExperiment(0.0, 1.0, 1e-3)  # <= 1000 steps: fmpy keeps the step
    OUTPUT_NAMES = ("u1", "phi_d", "theta_d", "v_x", "v_y", "v_z")
    VARIABLES = (
        *_axis_gains("x"),
        *_axis_gains("y"),
        *_axis_gains("z"),
        parameter("m", _P.m, "kg", "nominal mass used by the inversion"),
        parameter("g", _P.g, "m/s2", "gravitational acceleration"),
        parameter("c_ff", 1.0, "1", "weight of the acceleration feed-forward (1 = ours, 0 = the paper)"),
        parameter("tilt_max", math.radians(35.0), "rad", "limit on |phi_d| and |theta_d|"),
        boolean_parameter("guards", True, "SPEC §16: lift vz + g >= g/4, vertical thrust m (vz + g) kept under the "
                          "tilt clamp, integrals frozen while limited (false: the angles are only clamped)"),
        parameter("Tc", 1e-3, "s", "sample period; the communication step must divide it"),
        input("x", 0.0, "m", "measured position x"),
        input("y", 0.0, "m", "measured position y"),
        input("z", 0.0, "m", "measured position z (up)"),
        input("vx", 0.0, "m/s", "measured velocity x"),
        input("vy", 0.0, "m/s", "measured velocity y"),
        input("vz", 0.0, "m/s", "measured velocity z"),
        input("x_d", 1.0, "m", "desired position x (start: a 1 m step)"),
        input("y_d", 0.0, "m", "desired position y"),
        input("z_d", 0.0, "m", "desired position z"),
        input("vx_d", 0.0, "m/s", "desired velocity x"),
        input("vy_d", 0.0, "m/s", "desired velocity y"),
        input("vz_d", 0.0, "m/s", "desired velocity z"),
        input("ax_d", 0.0, "m/s2", "desired acceleration x (feed-forward)"),
        input("ay_d", 0.0, "m/s2", "desired acceleration y (feed-forward)"),
        input("az_d", 0.0, "m/s2", "desired acceleration z (feed-forward)"),
        input("psi_d", 0.0, "rad", "desired yaw angle"),
        output("u1", "N", "total thrust command, u1 = m |v + g e3|", _THRUST, "discrete"),
        output("phi_d", "rad", "desired roll angle for the attitude loop", _ANGLES, "discrete"),
        output("theta_d", "rad", "desired pitch angle for the attitude loop", _ANGLES, "discrete"),
        output("v_x", "m/s2", "virtual control: desired acceleration x", ("x", "vx", "x_d", "vx_d", "ax_d"), "discrete"),
        output("v_y", "m/s2", "virtual control: desired acceleration y", ("y", "vy", "y_d", "vy_d", "ay_d"), "discrete"),
        output("v_z", "m/s2", "virtual control: desired acceleration z", ("z", "vz", "z_d", "vz_d", "az_d"), "discrete"),
    )

    def initial_state(self) -> PositionState:
        return PositionState()

    def configure(self) -> PositionParameters:
        return position_parameters(
            AxisPdGains(self.kP_x, self.kD_x, self.kI_x),
            AxisPdGains(self.kP_y, self.kD_y, self.kI_y),
            AxisPdGains(self.kP_z, self.kD_z, self.kI_z),
            m=self.m, g=self.g, c_ff=self.c_ff, tilt_max=self.tilt_max, Tc=self.Tc, guards=self.guards,
        )

    def sample(self, state: PositionState):
        u = PositionInputs(self.x, self.y, self.z, self.vx, self.vy, self.vz,
                           self.x_d, self.y_d, self.z_d, self.vx_d, self.vy_d, self.vz_d,
                           self.ax_d, self.ay_d, self.az_d, self.psi_d)
        return position_step(state, u, self._config)
