"""Outer loop: PD position control and the virtual-control inversion, eq. (26)-(32) with FIX 8-11 (SPEC §8).

    v = c_ff p_d'' - kP e_p - kD e_p' - kI sum(Tc e_p)     (desired acceleration, m/s^2)
    u1 = m sqrt(vx^2 + vy^2 + (vz + g)^2)
    phi_d = asin(m (vx sin psi_d - vy cos psi_d) / u1)
    theta_d = atan2(vx cos psi_d + vy sin psi_d, vz + g)
which follow from v + g e3 = (u1/m) R e3 with R = Rz(psi) Ry(theta) Rx(phi).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .parameters import GRAVITY_M_S2, AxisPdGains


class PositionParameters(NamedTuple):
    x: AxisPdGains
    y: AxisPdGains
    z: AxisPdGains
    m: float  # kg, nominal mass
    g: float  # m/s^2
    c_ff: float  # weight of the acceleration feed-forward (1 = ours, 0 = paper)
    tilt_max: float  # rad, limit on |phi_d| and |theta_d|
    Tc: float  # s, sample period (for the optional integral)


def position_parameters(
    x: AxisPdGains = AxisPdGains(), y: AxisPdGains = AxisPdGains(), z: AxisPdGains = AxisPdGains(),
    m: float = 0.650, g: float = GRAVITY_M_S2, c_ff: float = 1.0,
    tilt_max: float = math.radians(35.0), Tc: float = 1e-3,
) -> PositionParameters:
    if not m > 0.0:
        raise ValueError(f"the nominal mass must be > 0 (got {m})")
    if not Tc > 0.0:
        raise ValueError(f"the sample period Tc must be > 0 (got {Tc})")
    if not 0.0 < tilt_max < math.pi / 2:
        raise ValueError(f"tilt_max must lie in (0, pi/2) rad (got {tilt_max})")
    return PositionParameters(x, y, z, m, g, c_ff, tilt_max, Tc)


class PositionInputs(NamedTuple):
    x: float  # m, measured position
    y: float
    z: float
    vx: float  # m/s, measured velocity
    vy: float
    vz: float
    x_d: float  # m, desired position
    y_d: float
    z_d: float
    vx_d: float  # m/s, desired velocity
    vy_d: float
    vz_d: float
    ax_d: float  # m/s^2, desired acceleration
    ay_d: float
    az_d: float
    psi_d: float  # rad, desired yaw


class PositionState(NamedTuple):
    Ix: float = 0.0  # m s, integrals of the position errors
    Iy: float = 0.0
    Iz: float = 0.0


class PositionOutputs(NamedTuple):
    u1: float  # N, total thrust
    phi_d: float  # rad, desired roll
    theta_d: float  # rad, desired pitch
    v_x: float  # m/s^2, virtual control (desired acceleration)
    v_y: float
    v_z: float


def invert_virtual_control(vx: float, vy: float, vz: float, psi_d: float, m: float, g: float,
                           tilt_max: float) -> tuple[float, float, float]:
    """(u1 [N], phi_d [rad], theta_d [rad]) that realise the acceleration v at yaw psi_d."""
    u1 = m * math.sqrt(vx * vx + vy * vy + (vz + g) * (vz + g))  # FIX 9
    s, c = math.sin(psi_d), math.cos(psi_d)
    arg = m * (vx * s - vy * c) / u1 if u1 > 0.0 else 0.0  # FIX 10
    phi_d = math.asin(min(1.0, max(-1.0, arg)))
    theta_d = math.atan2(vx * c + vy * s, vz + g)  # FIX 11
    return u1, min(tilt_max, max(-tilt_max, phi_d)), min(tilt_max, max(-tilt_max, theta_d))


def position_step(x: PositionState, u: PositionInputs, p: PositionParameters) -> tuple[PositionOutputs, PositionState]:
    """Outputs at sample k and the state at k+1."""
    ex, ey, ez = u.x - u.x_d, u.y - u.y_d, u.z - u.z_d
    vx = p.c_ff * u.ax_d - p.x.kP * ex - p.x.kD * (u.vx - u.vx_d) - p.x.kI * x.Ix  # FIX 8
    vy = p.c_ff * u.ay_d - p.y.kP * ey - p.y.kD * (u.vy - u.vy_d) - p.y.kI * x.Iy
    vz = p.c_ff * u.az_d - p.z.kP * ez - p.z.kD * (u.vz - u.vz_d) - p.z.kI * x.Iz
    u1, phi_d, theta_d = invert_virtual_control(vx, vy, vz, u.psi_d, p.m, p.g, p.tilt_max)
    Tc = p.Tc
    return PositionOutputs(u1, phi_d, theta_d, vx, vy, vz), PositionState(x.Ix + Tc * ex, x.Iy + Tc * ey, x.Iz + Tc * ez)
