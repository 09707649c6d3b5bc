"""MotorDynamics FMU: four first-order rotors driven by an ESC that latches the command every period (SPEC §14)."""

from __future__ import annotations

from ..core.motor import MotorParameters, latched_command, motor_interval, motor_parameters
from ..core.parameters import QuadrotorParameters
from ..fmi.slave import DefaultExperiment, SampledBlock
from ..fmi.variables import input, output, parameter

_P = QuadrotorParameters()
_HOVER = _P.hover_rotor_speed_rad_s
_ROTORS = ("front, CCW", "right, CW", "rear, CCW", "left, CW")
_START = (300.0, 150.0, _HOVER, _HOVER)  # alone: rotor 1 steps up, rotor 2 down, 3 and 4 stay at hover


class MotorDynamics(SampledBlock):
    """Rotor speed dynamics (SPEC §14): tau_m Omega' = Omega_cmd - Omega per rotor, exact over each ESC period.

    Every ESC period Tc the command is latched (quantised, clamped to [0, Omega_max]); the speed follows
    the exact exponential (a ramp first under the rate limit). The outputs over a period are the RMS
    speeds sqrt(mean Omega^2) over it: a plant holding them gets the exact mean thrust and torques.
    They follow the commands latched at the period's start (direct feedthrough), and are held until the
    next period. tau_m = 0: the rotors reach the command at once (SPEC Part I). Starts at hover.
    """

    DEFAULT_EXPERIMENT = DefaultExperiment(0.0, 0.2, 1e-3)  # 10 time constants of the default step
    OUTPUT_NAMES = ("Omega1", "Omega2", "Omega3", "Omega4")
    VARIABLES = (
        parameter("tau_m", 0.02, "s", "motor time constant (0 = the rotors reach the command at once)"),
        parameter("Omega_max", _P.Omega_max, "rad/s", "rotor speed limit"),
        parameter("rate_max", 0.0, "rad/s2", "limit on |Omega'| (0 = none)"),
        parameter("quantum", 0.0, "rad/s", "ESC command resolution: the command is rounded to a multiple (0 = none)"),
        parameter("Tc", 1e-3, "s", "ESC update period: the command is latched every Tc and the outputs held; "
                  "the communication step must divide it"),
        parameter("Omega0", _HOVER, "rad/s", "initial speed of every rotor (hover: sqrt(m g / (4 b)))"),
        *(input(f"Omega{i}_cmd", _START[i - 1], "rad/s", f"speed command of rotor {i} ({_ROTORS[i - 1]})"
                + (f" (start: {_START[i - 1]:g} rad/s, a step from hover)" if i <= 2 else " (start: hover)"))
          for i in range(1, 5)),
        *(output(f"Omega{i}", "rad/s", f"RMS speed of rotor {i} ({_ROTORS[i - 1]}) over the current ESC period",
                 (f"Omega{i}_cmd",), "discrete") for i in range(1, 5)),
    )

    def initial_state(self) -> tuple[float, float, float, float]:
        return (_HOVER,) * 4  # replaced by Omega0 when the parameters are configured

    def configure(self) -> MotorParameters:
        p = motor_parameters(self.tau_m, self.Omega_max, self.rate_max, self.quantum, self.Tc)
        if not 0.0 <= self.Omega0 <= self.Omega_max:
            raise ValueError(f"Omega0 must lie in [0, Omega_max] (got {self.Omega0!r})")
        if not self._initialized:
            self._state = (self.Omega0,) * 4
        return p

    def sample(self, state):
        p = self._config
        commands = (self.Omega1_cmd, self.Omega2_cmd, self.Omega3_cmd, self.Omega4_cmd)
        ends, rms = [], []
        for omega, command in zip(state, commands):
            end, mean = motor_interval(omega, latched_command(command, p), p.period, p)
            ends.append(end)
            rms.append(mean)
        return tuple(rms), tuple(ends)
