"""What every attitude controller of this project shares: its inputs, and the estimator of the desired
angles' derivatives (SPEC §8). A block that swaps in for the ISMC takes these inputs by these names."""

from __future__ import annotations

from ..fmi.variables import boolean_parameter, input, integer_parameter, parameter

ATTITUDE_INPUTS = (
    input("phi", 0.0, "rad", "measured roll angle"),
    input("theta", 0.0, "rad", "measured pitch angle"),
    input("psi", 0.0, "rad", "measured yaw angle"),
    input("phi_dot", 0.0, "rad/s", "measured roll Euler-angle rate"),
    input("theta_dot", 0.0, "rad/s", "measured pitch Euler-angle rate"),
    input("psi_dot", 0.0, "rad/s", "measured yaw Euler-angle rate"),
    input("phi_d", 0.1, "rad", "desired roll angle (from the position controller; start: a 0.1 rad step)"),
    input("theta_d", 0.0, "rad", "desired pitch angle (from the position controller)"),
    input("psi_d", 0.0, "rad", "desired yaw angle (from the reference)"),
    input("psi_d_dot", 0.0, "rad/s", "desired yaw rate (from the reference)"),
    input("psi_d_ddot", 0.0, "rad/s2", "desired yaw acceleration (from the reference)"),
)

DERIVATIVE_PARAMETERS = (
    integer_parameter("derivative_mode", 1, "desired roll/pitch derivatives: 0 zero, 1 filter (interval mean), "
                      "2 backward differences, 3 filter (instantaneous, biased)", 0, 3),
    parameter("omega_f", 100.0, "rad/s", "natural frequency of the derivative filter"),
    parameter("zeta_f", 1.0, "1", "damping ratio of the derivative filter"),
    boolean_parameter("yaw_ff", True, "use the reference's psi_d' and psi_d'' (false: take them as zero)"),
)

SAMPLE_PERIOD = parameter("Tc", 1e-3, "s", "sample period; the communication step must divide it")
