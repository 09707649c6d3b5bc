"""The paper's Fig. 3 as connections (start component, connector, end component, connector), and the wind's."""

from __future__ import annotations

FIG3_CONNECTIONS: tuple[tuple[str, str, str, str], ...] = (
    *(("Reference", f"{a}_d", "PositionController", f"{a}_d") for a in ("x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az")),
    ("Reference", "psi_d", "PositionController", "psi_d"),
    *(("Reference", n, "AttitudeController", n) for n in ("psi_d", "psi_d_dot", "psi_d_ddot")),
    *(("Plant", n, "PositionController", n) for n in ("x", "y", "z", "vx", "vy", "vz")),
    *(("Plant", n, "AttitudeController", n) for n in ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot", "Omega_d")),
    ("PositionController", "phi_d", "AttitudeController", "phi_d"),
    ("PositionController", "theta_d", "AttitudeController", "theta_d"),
    ("PositionController", "u1", "Plant", "u1"),
    *(("AttitudeController", n, "Plant", n) for n in ("u2", "u3", "u4")),
)

#: the Wind component drives the plant's disturbance inputs (force in the earth frame, torque in the body frame)
WIND_CONNECTIONS: tuple[tuple[str, str, str, str], ...] = tuple(
    ("Wind", n, "Plant", n) for n in ("Fx", "Fy", "Fz", "tau_x", "tau_y", "tau_z"))
