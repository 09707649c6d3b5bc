"""What every attitude controller of this project shares: its inputs, and the estimator of the desired
angles' derivatives (model §8); and what the sliding-mode ones (ISMC, super-twisting) share besides: the
nominal inertias, the gyroscopic input and their torque, surface and error outputs. A block that swaps in
for the ISMC takes these inputs by these names."""

from __future__ import annotations

from ..core.parameters import QuadrotorParameters
from ..fmi.variables import boolean_parameter, input, integer_parameter, output, parameter

_P = QuadrotorParameters()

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

_ROLL = ("phi", "phi_d", "phi_dot", "theta_dot", "psi_dot", "Omega_d")
_PITCH = ("theta", "theta_d", "theta_dot", "phi_dot", "psi_dot", "Omega_d")
_YAW = ("psi", "psi_d", "psi_dot", "psi_d_dot", "psi_d_ddot", "phi_dot", "theta_dot")

#: the nominal inertias a sliding-mode law uses (the plant's own may differ: model mismatch)
NOMINAL_INERTIAS = (
    parameter("Ix", _P.Ix, "kg.m2", "nominal moment of inertia about x used by the law"),
    parameter("Iy", _P.Iy, "kg.m2", "nominal moment of inertia about y used by the law"),
    parameter("Iz", _P.Iz, "kg.m2", "nominal moment of inertia about z used by the law"),
    parameter("Jr", _P.Jr, "kg.m2", "nominal rotor inertia used by the law"),
)
GYRO_PARAMETER = integer_parameter("gyro", 0, "sign of the gyroscopic term in u3: 0 = +a4 phi' Omega_d (corrected), "
                                   "1 = as printed", 0, 1)
OMEGA_D_INPUT = input("Omega_d", 0.0, "rad/s", "gyroscopic rotor-speed sum of the last applied command (from the plant)")

#: the outputs of a sliding-mode attitude law on the surface s = e' + k1 e + k2 int(e)
SLIDING_OUTPUT_NAMES = ("u2", "u3", "u4", "s_phi", "s_theta", "s_psi", "e_phi", "e_theta", "e_psi")
SLIDING_OUTPUTS = (
    output("u2", "N.m", "commanded roll torque", _ROLL, "discrete"),
    output("u3", "N.m", "commanded pitch torque", _PITCH, "discrete"),
    output("u4", "N.m", "commanded yaw torque", _YAW, "discrete"),
    output("s_phi", "rad/s", "roll sliding variable s = e' + k1 e + k2 int(e)", ("phi", "phi_d", "phi_dot"), "discrete"),
    output("s_theta", "rad/s", "pitch sliding variable", ("theta", "theta_d", "theta_dot"), "discrete"),
    output("s_psi", "rad/s", "yaw sliding variable", ("psi", "psi_d", "psi_dot", "psi_d_dot"), "discrete"),
    output("e_phi", "rad", "roll error phi - phi_d", ("phi", "phi_d"), "discrete"),
    output("e_theta", "rad", "pitch error theta - theta_d", ("theta", "theta_d"), "discrete"),
    output("e_psi", "rad", "yaw error psi - psi_d, wrapped to (-pi, pi]", ("psi", "psi_d"), "discrete"),
)
