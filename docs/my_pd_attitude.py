"""A PD attitude controller written with the block kit: the tutorial's block (docs/own-block.md)."""

from __future__ import annotations

import math

from fmus.core.parameters import QuadrotorParameters
from fmus.kit import SampledBlock, input, output, parameter

_P = QuadrotorParameters()  # the nominal inertias Ix, Iy, Iz [kg m2]
_AXES = ("phi", "theta", "psi")


class PdAttitudeController(SampledBlock):
    """PD attitude controller: u = I (a_ff - kP e - kD w) per axis, e = measured - desired angle."""

    OUTPUT_NAMES = ("u2", "u3", "u4", "e_phi", "e_theta", "e_psi")
    VARIABLES = (
        parameter("kP", 100.0, "1/s2", "proportional gain: the square of the loop's natural frequency"),
        parameter("kD", 20.0, "1/s", "derivative gain: twice the damping ratio times the frequency"),
        parameter("Tc", 1e-3, "s", "sample period; the communication step must divide it"),
        *(input(a, 0.0, "rad", f"measured {a}") for a in _AXES),
        *(input(f"{a}_dot", 0.0, "rad/s", f"measured {a} rate") for a in _AXES),
        *(input(f"{a}_d", 0.0, "rad", f"desired {a}") for a in _AXES),
        input("psi_d_dot", 0.0, "rad/s", "desired yaw rate"),
        input("psi_d_ddot", 0.0, "rad/s2", "desired yaw acceleration"),
        input("Omega_d", 0.0, "rad/s", "the rotors' speed sum, which this law does not use"),
        output("u2", "N.m", "commanded roll torque", ("phi", "phi_d", "phi_dot"), "discrete"),
        output("u3", "N.m", "commanded pitch torque", ("theta", "theta_d", "theta_dot"), "discrete"),
        output("u4", "N.m", "commanded yaw torque", ("psi", "psi_d", "psi_dot", "psi_d_dot", "psi_d_ddot"),
               "discrete"),
        *(output(f"e_{a}", "rad", f"{a} error", (a, f"{a}_d"), "discrete") for a in _AXES),
    )

    def sample(self, state):
        e = (self.phi - self.phi_d, self.theta - self.theta_d, math.remainder(self.psi - self.psi_d, math.tau))
        rate = (self.phi_dot, self.theta_dot, self.psi_dot - self.psi_d_dot)
        feedforward = (0.0, 0.0, self.psi_d_ddot)
        a = [f - self.kP * ei - self.kD * ri for f, ei, ri in zip(feedforward, e, rate)]
        return (_P.Ix * a[0], _P.Iy * a[1], _P.Iz * a[2], *e), state  # no state: a PD remembers nothing
