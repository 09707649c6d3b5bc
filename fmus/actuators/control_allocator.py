"""ControlAllocator FMU: (u1..u4) -> rotor speed commands with nominal coefficients and saturation (SPEC §14)."""

from __future__ import annotations

from ..core.allocation import Allocation, allocate
from ..core.parameters import QuadrotorParameters
from ..fmi.slave import Block, DefaultExperiment
from ..fmi.variables import input, integer_parameter, output, parameter

_P = QuadrotorParameters()
_U = ("u1", "u2", "u3", "u4")
OUTPUT_NAMES = ("Omega1_cmd", "Omega2_cmd", "Omega3_cmd", "Omega4_cmd", "alpha",
                "u1_allocated", "u2_allocated", "u3_allocated", "u4_allocated")


class ControlAllocator(Block):
    """Control allocation (SPEC §14): thrust and torques -> rotor speed commands, with nominal b, d, l.

    The inverse of eq. (9) with the controller's nominal coefficients; when a rotor would leave
    [0, Omega_max], thrust priority scales the torques by the largest alpha in [0, 1] that fits (closed
    form), clamping u1 first if the thrust alone does not fit. Stateless, direct feedthrough. Alone it
    allocates its start values: hover thrust and a 1 N m roll command beyond the authority (alpha < 1).
    """

    DEFAULT_EXPERIMENT = DefaultExperiment(0.0, 1.0, 1e-2)
    VARIABLES = (
        parameter("b", _P.b, "N.s2", "nominal rotor thrust coefficient (the plant's true b may differ)"),
        parameter("d", _P.d, "N.m.s2", "nominal rotor drag coefficient"),
        parameter("l", _P.l, "m", "nominal arm length"),
        parameter("Omega_max", _P.Omega_max, "rad/s", "rotor speed limit of the allocation"),
        integer_parameter("priority", 0, "saturation: 0 thrust priority (SPEC §14: torques scaled by alpha), "
                          "1 attitude priority (torques kept, the thrust moved, scaled only if they do not fit)", 0, 1),
        input("u1", _P.m * _P.g, "N", "total thrust command (start: hover thrust m g)"),
        input("u2", 1.0, "N.m", "roll torque command (start: 1 N m, beyond the authority at hover: alpha < 1)"),
        input("u3", 0.0, "N.m", "pitch torque command"),
        input("u4", 0.0, "N.m", "yaw torque command"),
        output("Omega1_cmd", "rad/s", "speed command of rotor 1 (front, CCW)", _U),
        output("Omega2_cmd", "rad/s", "speed command of rotor 2 (right, CW)", _U),
        output("Omega3_cmd", "rad/s", "speed command of rotor 3 (rear, CCW)", _U),
        output("Omega4_cmd", "rad/s", "speed command of rotor 4 (left, CW)", _U),
        output("alpha", "1", "scale of the torques (1 = unsaturated, 0 = no torque authority left)", _U),
        output("u1_allocated", "N", "thrust of the command with the nominal coefficients", _U),
        output("u2_allocated", "N.m", "roll torque of the command with the nominal coefficients", _U),
        output("u3_allocated", "N.m", "pitch torque of the command with the nominal coefficients", _U),
        output("u4_allocated", "N.m", "yaw torque of the command with the nominal coefficients", _U),
    )

    def configure(self):
        for name in ("b", "d", "l", "Omega_max"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0 (got {getattr(self, name)!r})")
        if self.priority not in (0, 1):
            raise ValueError(f"priority must be 0 (thrust) or 1 (attitude) (got {self.priority!r})")
        return (self.b, self.d, self.l, self.Omega_max, self.priority)

    def compute_outputs(self) -> None:
        result: Allocation = allocate(self.u1, self.u2, self.u3, self.u4, *self._config)
        self.write(OUTPUT_NAMES, result)
