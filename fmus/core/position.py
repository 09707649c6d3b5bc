"""Outer loop: PD position control and the virtual-control inversion, eq. (26)-(32) with FIX 8-11 (model §8).

    v = c_ff p_d'' - kP e_p - kD e_p' - kI sum(Tc e_p)     (desired acceleration, m/s^2)
    u1 = m sqrt(vx^2 + vy^2 + (vz + g)^2)
    phi_d = asin(m (vx sin psi_d - vy cos psi_d) / u1)
    theta_d = atan2(vx cos psi_d + vy sin psi_d, vz + g)
which follow from v + g e3 = (u1/m) R e3 with R = Rz(psi) Ry(theta) Rx(phi).

Guards (model §16, on by default): the lift vz + g is kept >= g/4, so the thrust points up and theta_d stays
finite; when the tilt clamp is active, u1 = m (vz + g) / (cos phi_d cos theta_d), so the vertical thrust still
holds the commanded vertical acceleration; and the integrals of the axes a guard limits are frozen while it
is active (anti-windup: x and y under the tilt clamp, z under the lift guard).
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
    guards: bool = True  # model §16 guards and anti-windup (False: the angles are clamped, nothing else)


def position_parameters(
    x: AxisPdGains = AxisPdGains(), y: AxisPdGains = AxisPdGains(), z: AxisPdGains = AxisPdGains(),
    m: float = 0.650, g: float = GRAVITY_M_S2, c_ff: float = 1.0,
    tilt_max: float = math.radians(35.0), Tc: float = 1e-3, guards: bool = True,
) -> PositionParameters:
    if not m > 0.0:
        raise ValueError(f"the nominal mass must be > 0 (got {m})")
    if not Tc > 0.0:
        raise ValueError(f"the sample period Tc must be > 0 (got {Tc})")
    if not 0.0 < tilt_max < math.pi / 2:
        raise ValueError(f"tilt_max must lie in (0, pi/2) rad (got {tilt_max})")
    return PositionParameters(x, y, z, m, g, c_ff, tilt_max, Tc, bool(guards))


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


class Inversion(NamedTuple):
    u1: float  # N
    phi_d: float  # rad
    theta_d: float  # rad
    tilt_clamped: bool  # |phi_d| or |theta_d| was limited to tilt_max
    lift_guarded: bool  # vz + g was raised to g/4 (guards only)


def guarded_inversion(vx: float, vy: float, vz: float, psi_d: float, m: float, g: float, tilt_max: float,
                      guards: bool = True) -> Inversion:
    """Thrust and desired roll/pitch that realise the acceleration v [m/s^2] at yaw psi_d [rad].

    Without guards: eq. (30)-(32) with FIX 9-11 and the angles clamped to +-tilt_max. With guards (model §16)
    the lift vz + g is at least g/4, and under the tilt clamp u1 gives the lift m (vz + g) vertically.
    """
    lift = vz + g
    lift_guarded = guards and lift < 0.25 * g
    if lift_guarded:
        lift = 0.25 * g
    u1 = m * math.sqrt(vx * vx + vy * vy + lift * lift)  # FIX 9
    s, c = math.sin(psi_d), math.cos(psi_d)
    arg = m * (vx * s - vy * c) / u1 if u1 > 0.0 else 0.0  # FIX 10
    phi_raw = math.asin(min(1.0, max(-1.0, arg)))
    theta_raw = math.atan2(vx * c + vy * s, lift)  # FIX 11
    phi_d = min(tilt_max, max(-tilt_max, phi_raw))
    theta_d = min(tilt_max, max(-tilt_max, theta_raw))
    tilt_clamped = phi_d != phi_raw or theta_d != theta_raw
    if guards and tilt_clamped:
        u1 = m * lift / (math.cos(phi_d) * math.cos(theta_d))
    return Inversion(u1, phi_d, theta_d, tilt_clamped, lift_guarded)


def invert_virtual_control(vx: float, vy: float, vz: float, psi_d: float, m: float, g: float,
                           tilt_max: float) -> tuple[float, float, float]:
    """(u1 [N], phi_d [rad], theta_d [rad]) that realise the acceleration v at yaw psi_d, without guards."""
    return guarded_inversion(vx, vy, vz, psi_d, m, g, tilt_max, guards=False)[:3]


def position_step(x: PositionState, u: PositionInputs, p: PositionParameters) -> tuple[PositionOutputs, PositionState]:
    """Outputs at sample k and the state at k+1."""
    ex, ey, ez = u.x - u.x_d, u.y - u.y_d, u.z - u.z_d
    vx = p.c_ff * u.ax_d - p.x.kP * ex - p.x.kD * (u.vx - u.vx_d) - p.x.kI * x.Ix  # FIX 8
    vy = p.c_ff * u.ay_d - p.y.kP * ey - p.y.kD * (u.vy - u.vy_d) - p.y.kI * x.Iy
    vz = p.c_ff * u.az_d - p.z.kP * ez - p.z.kD * (u.vz - u.vz_d) - p.z.kI * x.Iz
    inv = guarded_inversion(vx, vy, vz, u.psi_d, p.m, p.g, p.tilt_max, p.guards)
    Tc = p.Tc
    if p.guards and (inv.tilt_clamped or inv.lift_guarded):  # anti-windup: freeze the limited axes
        hold_xy, hold_z = inv.tilt_clamped, inv.lift_guarded
        nxt = PositionState(x.Ix if hold_xy else x.Ix + Tc * ex, x.Iy if hold_xy else x.Iy + Tc * ey,
                            x.Iz if hold_z else x.Iz + Tc * ez)
    else:
        nxt = PositionState(x.Ix + Tc * ex, x.Iy + Tc * ey, x.Iz + Tc * ez)
    return PositionOutputs(inv.u1, inv.phi_d, inv.theta_d, vx, vy, vz), nxt
