"""ReferenceTrajectory FMU: the helix of SPEC §10 as functions of the communication time."""

from __future__ import annotations

from ..core.parameters import HelixParameters
from ..core.reference import SMOOTHNESS, helix
from ..fmi.slave import Block, DefaultExperiment, rebuild
from ..fmi.variables import integer_parameter, output, parameter

_H = HelixParameters()
OUTPUT_NAMES = ("x_d", "y_d", "z_d", "vx_d", "vy_d", "vz_d", "ax_d", "ay_d", "az_d", "psi_d", "psi_d_dot", "psi_d_ddot")


class ReferenceTrajectory(Block):
    """Reference helix (SPEC §10): desired position, velocity, acceleration and yaw at the current time.

    Starts at rest at the origin with a smooth phase ramp; outputs depend only on time. smoothness = 4
    (SPEC §17) makes every desired signal continuous up to its 4th derivative (the snap, which the
    attitude loop's feed-forward of phi_d'' needs); 2 (default) is the SPEC §10 helix.
    """

    FEEDTHROUGH = False
    DEFAULT_EXPERIMENT = DefaultExperiment(0.0, 30.0, 0.1)
    VARIABLES = (
        parameter("R", _H.R, "m", "helix radius"),
        parameter("omega", _H.omega, "rad/s", "angular rate along the helix after the ramp"),
        parameter("Tr", _H.Tr, "s", "duration of the smooth phase ramp"),
        parameter("H", _H.H, "m", "initial climb height"),
        parameter("Tz", _H.Tz, "s", "duration of the initial climb"),
        parameter("vc", _H.vc, "m/s", "climb rate along the helix"),
        parameter("Psi", _H.Psi, "rad", "peak desired yaw, psi_d = (Psi/2)(1 - cos(omega_psi t))"),
        parameter("omega_psi", _H.omega_psi, "rad/s", "angular frequency of the yaw oscillation"),
        integer_parameter("smoothness", 2, "2: SPEC §10 (z C2, phase C3); 4: SPEC §17, S4 in z, phase and yaw "
                          "(continuous to the snap; the yaw runs on the ramped time)", 2, 4),
        output("x_d", "m", "desired position x"),
        output("y_d", "m", "desired position y"),
        output("z_d", "m", "desired position z (up)"),
        output("vx_d", "m/s", "desired velocity x"),
        output("vy_d", "m/s", "desired velocity y"),
        output("vz_d", "m/s", "desired velocity z"),
        output("ax_d", "m/s2", "desired acceleration x"),
        output("ay_d", "m/s2", "desired acceleration y"),
        output("az_d", "m/s2", "desired acceleration z"),
        output("psi_d", "rad", "desired yaw angle"),
        output("psi_d_dot", "rad/s", "desired yaw rate"),
        output("psi_d_ddot", "rad/s2", "desired yaw acceleration"),
    )

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._t = 0.0

    def configure(self) -> HelixParameters:
        for name in ("omega", "Tr", "Tz"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0 (got {getattr(self, name)!r})")
        if self.smoothness not in SMOOTHNESS:
            raise ValueError(f"smoothness must be 2 or 4 (got {self.smoothness!r})")
        return HelixParameters(self.R, self.omega, self.Tr, self.H, self.Tz, self.vc, self.Psi, self.omega_psi,
                               self.smoothness)

    def setup_experiment(self, start_time: float, stop_time: float | None = None, tolerance: float | None = None) -> None:
        super().setup_experiment(start_time, stop_time, tolerance)
        self._t = start_time

    def state_values(self) -> dict:
        return {"t": self._t}

    def restore_values(self, values: dict) -> None:
        self._t = rebuild(0.0, values["t"], "t")

    def compute_outputs(self) -> None:
        self.write(OUTPUT_NAMES, helix(self._t, self._config))

    def advance(self, current_time: float, step_size: float) -> None:
        self._t = current_time + step_size
