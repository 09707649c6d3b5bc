"""Quadrotor dynamics: eq. (8) with FIX 1 and FIX 2 ('paper' model) and the rigid-body option (model §3-§4).

State X = (x, y, z, vx, vy, vz, phi, theta, psi, w1, w2, w3) in SI units, z up.
For model 'paper' (w1, w2, w3) are the Euler-angle rates; for model 'rigid' they are the
body rates (p, q, r) and the Euler angles follow eq. (7).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .parameters import QuadrotorParameters

State = tuple[float, float, float, float, float, float, float, float, float, float, float, float]

PAPER_MODEL = 0
RIGID_MODEL = 1
MODEL_NAMES = {PAPER_MODEL: "paper", RIGID_MODEL: "rigid"}

#: Sign of the gyroscopic term in the pitch equation: -1 is model FIX 2, +1 is the sign the paper prints.
GYRO_CORRECTED = 0
GYRO_PAPER = 1


class PlantModel(NamedTuple):
    """Constants of the dynamics, derived once from the physical parameters."""

    m: float
    Ix: float
    Iy: float
    Iz: float
    Jr: float
    g: float
    a1: float  # (Iy - Iz) / Ix
    a2: float  # Jr / Ix
    a3: float  # (Iz - Ix) / Iy
    a4: float  # Jr / Iy, with the sign of the pitch gyroscopic term folded in
    a5: float  # (Ix - Iy) / Iz
    dynamics: int  # PAPER_MODEL or RIGID_MODEL


def plant_model(p: QuadrotorParameters, dynamics: int = PAPER_MODEL, gyro: int = GYRO_CORRECTED) -> PlantModel:
    if dynamics not in MODEL_NAMES:
        raise ValueError(f"unknown plant dynamics {dynamics!r}: use 0 (paper, eq. 8) or 1 (rigid body)")
    gyro_sign = 1.0 if gyro == GYRO_CORRECTED else -1.0  # a4 enters as -a4 * phi_dot * Omega_d
    return PlantModel(
        m=p.m, Ix=p.Ix, Iy=p.Iy, Iz=p.Iz, Jr=p.Jr, g=p.g,
        a1=(p.Iy - p.Iz) / p.Ix,
        a2=p.Jr / p.Ix,
        a3=(p.Iz - p.Ix) / p.Iy,
        a4=gyro_sign * p.Jr / p.Iy,
        a5=(p.Ix - p.Iy) / p.Iz,
        dynamics=dynamics,
    )


class Forcing(NamedTuple):
    """Everything that is held constant over one integration interval."""

    u1: float  # N, realised thrust
    u2: float  # N m, realised torques
    u3: float
    u4: float
    Omega_d: float  # rad/s, realised gyroscopic rotor-speed sum
    Fx: float = 0.0  # N, world-frame disturbance force
    Fy: float = 0.0
    Fz: float = 0.0
    tau_x: float = 0.0  # N m, body-frame disturbance torque
    tau_y: float = 0.0
    tau_z: float = 0.0


def derivatives(x: State, f: Forcing, c: PlantModel) -> State:
    """Right-hand side dX/dt of eq. (8) (model 'paper') or of the rigid-body equations."""
    vx, vy, vz, phi, theta, psi, w1, w2, w3 = x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11]
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    spsi, cpsi = math.sin(psi), math.cos(psi)
    thrust_per_mass = f.u1 / c.m
    ax = (cphi * sth * cpsi + sphi * spsi) * thrust_per_mass + f.Fx / c.m
    ay = (cphi * sth * spsi - sphi * cpsi) * thrust_per_mass + f.Fy / c.m  # FIX 1
    az = -c.g + cphi * cth * thrust_per_mass + f.Fz / c.m
    Od = f.Omega_d
    if c.dynamics == PAPER_MODEL:
        # w = Euler rates (phi', theta', psi')
        return (
            vx, vy, vz, ax, ay, az, w1, w2, w3,
            c.a1 * w2 * w3 + c.a2 * w2 * Od + (f.u2 + f.tau_x) / c.Ix,
            c.a3 * w1 * w3 - c.a4 * w1 * Od + (f.u3 + f.tau_y) / c.Iy,  # FIX 2
            c.a5 * w1 * w2 + (f.u4 + f.tau_z) / c.Iz,
        )
    # rigid body: w = body rates (p, q, r); Euler's equations with the rotor momentum -Jr Od e3
    p, q, r = w1, w2, w3
    k = q * sphi + r * cphi
    return (
        vx, vy, vz, ax, ay, az,
        p + k * sth / cth,
        q * cphi - r * sphi,
        k / cth,
        c.a1 * q * r + c.a2 * q * Od + (f.u2 + f.tau_x) / c.Ix,
        c.a3 * p * r - c.a4 * p * Od + (f.u3 + f.tau_y) / c.Iy,
        c.a5 * p * q + (f.u4 + f.tau_z) / c.Iz,
    )


def rk4_step(x: State, h: float, f: Forcing, c: PlantModel) -> State:
    """One classical Runge-Kutta step of size h with the forcing held constant."""
    h2 = 0.5 * h
    k1 = derivatives(x, f, c)
    k2 = derivatives(tuple([a + h2 * b for a, b in zip(x, k1)]), f, c)
    k3 = derivatives(tuple([a + h2 * b for a, b in zip(x, k2)]), f, c)
    k4 = derivatives(tuple([a + h * b for a, b in zip(x, k3)]), f, c)
    h6 = h / 6.0
    return tuple([a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)])


def substeps(h: float, h_max: float) -> int:
    """Number of equal RK4 sub-steps needed so that none exceeds h_max (tolerant to rounding)."""
    return max(1, math.ceil(h / h_max - 1e-9))


def advance(x: State, h: float, f: Forcing, c: PlantModel, h_max: float) -> State:
    """Integrate over a communication step h with equal RK4 sub-steps no longer than h_max."""
    n = substeps(h, h_max)
    hs = h / n
    if c.dynamics == PAPER_MODEL:
        return _advance_paper(x, n, hs, f, c)
    for _ in range(n):
        x = rk4_step(x, hs, f, c)
    return x


def _advance_paper(x: State, n: int, h: float, f: Forcing, c: PlantModel) -> State:
    """n steps of `rk4_step` for eq. (8), unrolled into scalar locals: the hot path of every run.

    Same operations in the same order as `rk4_step(derivatives)`, so the result is bit-identical
    (tested); it skips the tuples and attribute lookups, and the positions, which no derivative reads.
    """
    px, py, pz, vx, vy, vz, phi, th, psi, p, q, r = x
    m, g, Od = c.m, c.g, f.Omega_d
    T = f.u1 / m
    fx, fy, fz = f.Fx / m, f.Fy / m, f.Fz / m
    a1, a2, a3, a4, a5 = c.a1, c.a2, c.a3, c.a4, c.a5
    bx, by, bz = (f.u2 + f.tau_x) / c.Ix, (f.u3 + f.tau_y) / c.Iy, (f.u4 + f.tau_z) / c.Iz
    h2, h6 = 0.5 * h, h / 6.0
    for _ in range(n):
        # k1 at the current state
        sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
        ss, cs = math.sin(psi), math.cos(psi)
        ax1 = (cf * st * cs + sf * ss) * T + fx
        ay1 = (cf * st * ss - sf * cs) * T + fy
        az1 = -g + cf * ct * T + fz
        dp1 = a1 * q * r + a2 * q * Od + bx
        dq1 = a3 * p * r - a4 * p * Od + by
        dr1 = a5 * p * q + bz
        # k2 at x + h/2 k1
        vx2, vy2, vz2 = vx + h2 * ax1, vy + h2 * ay1, vz + h2 * az1
        phi2, th2, psi2 = phi + h2 * p, th + h2 * q, psi + h2 * r
        p2, q2, r2 = p + h2 * dp1, q + h2 * dq1, r + h2 * dr1
        sf, cf, st, ct = math.sin(phi2), math.cos(phi2), math.sin(th2), math.cos(th2)
        ss, cs = math.sin(psi2), math.cos(psi2)
        ax2 = (cf * st * cs + sf * ss) * T + fx
        ay2 = (cf * st * ss - sf * cs) * T + fy
        az2 = -g + cf * ct * T + fz
        dp2 = a1 * q2 * r2 + a2 * q2 * Od + bx
        dq2 = a3 * p2 * r2 - a4 * p2 * Od + by
        dr2 = a5 * p2 * q2 + bz
        # k3 at x + h/2 k2
        vx3, vy3, vz3 = vx + h2 * ax2, vy + h2 * ay2, vz + h2 * az2
        phi3, th3, psi3 = phi + h2 * p2, th + h2 * q2, psi + h2 * r2
        p3, q3, r3 = p + h2 * dp2, q + h2 * dq2, r + h2 * dr2
        sf, cf, st, ct = math.sin(phi3), math.cos(phi3), math.sin(th3), math.cos(th3)
        ss, cs = math.sin(psi3), math.cos(psi3)
        ax3 = (cf * st * cs + sf * ss) * T + fx
        ay3 = (cf * st * ss - sf * cs) * T + fy
        az3 = -g + cf * ct * T + fz
        dp3 = a1 * q3 * r3 + a2 * q3 * Od + bx
        dq3 = a3 * p3 * r3 - a4 * p3 * Od + by
        dr3 = a5 * p3 * q3 + bz
        # k4 at x + h k3
        vx4, vy4, vz4 = vx + h * ax3, vy + h * ay3, vz + h * az3
        phi4, th4, psi4 = phi + h * p3, th + h * q3, psi + h * r3
        p4, q4, r4 = p + h * dp3, q + h * dq3, r + h * dr3
        sf, cf, st, ct = math.sin(phi4), math.cos(phi4), math.sin(th4), math.cos(th4)
        ss, cs = math.sin(psi4), math.cos(psi4)
        ax4 = (cf * st * cs + sf * ss) * T + fx
        ay4 = (cf * st * ss - sf * cs) * T + fy
        az4 = -g + cf * ct * T + fz
        dp4 = a1 * q4 * r4 + a2 * q4 * Od + bx
        dq4 = a3 * p4 * r4 - a4 * p4 * Od + by
        dr4 = a5 * p4 * q4 + bz
        # x + h/6 (k1 + 2 k2 + 2 k3 + k4)
        px = px + h6 * (vx + 2.0 * vx2 + 2.0 * vx3 + vx4)
        py = py + h6 * (vy + 2.0 * vy2 + 2.0 * vy3 + vy4)
        pz = pz + h6 * (vz + 2.0 * vz2 + 2.0 * vz3 + vz4)
        vx = vx + h6 * (ax1 + 2.0 * ax2 + 2.0 * ax3 + ax4)
        vy = vy + h6 * (ay1 + 2.0 * ay2 + 2.0 * ay3 + ay4)
        vz = vz + h6 * (az1 + 2.0 * az2 + 2.0 * az3 + az4)
        phi = phi + h6 * (p + 2.0 * p2 + 2.0 * p3 + p4)
        th = th + h6 * (q + 2.0 * q2 + 2.0 * q3 + q4)
        psi = psi + h6 * (r + 2.0 * r2 + 2.0 * r3 + r4)
        p = p + h6 * (dp1 + 2.0 * dp2 + 2.0 * dp3 + dp4)
        q = q + h6 * (dq1 + 2.0 * dq2 + 2.0 * dq3 + dq4)
        r = r + h6 * (dr1 + 2.0 * dr2 + 2.0 * dr3 + dr4)
    return (px, py, pz, vx, vy, vz, phi, th, psi, p, q, r)


def body_to_earth(phi: float, theta: float, psi: float) -> tuple[tuple[float, float, float], ...]:
    """The rotation matrix R = Rz(psi) Ry(theta) Rx(phi) from the body frame to the earth frame (rows); its
    third column is the thrust direction of eq. (8), R e3."""
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    spsi, cpsi = math.sin(psi), math.cos(psi)
    return ((cth * cpsi, sphi * sth * cpsi - cphi * spsi, cphi * sth * cpsi + sphi * spsi),
            (cth * spsi, sphi * sth * spsi + cphi * cpsi, cphi * sth * spsi - sphi * cpsi),
            (-sth, sphi * cth, cphi * cth))


def euler_rates_from_body(phi: float, theta: float, p: float, q: float, r: float) -> tuple[float, float, float]:
    """Eq. (7): (phi', theta', psi') [rad/s] from the roll, pitch [rad] and the body rates (p, q, r) [rad/s]."""
    sphi, cphi, cth = math.sin(phi), math.cos(phi), math.cos(theta)
    k = q * sphi + r * cphi
    return p + k * math.tan(theta), q * cphi - r * sphi, k / cth


def euler_rates(x: State, c: PlantModel) -> tuple[float, float, float]:
    """(phi', theta', psi') of a state, whichever model it belongs to."""
    if c.dynamics == PAPER_MODEL:
        return x[9], x[10], x[11]
    return euler_rates_from_body(x[6], x[7], x[9], x[10], x[11])


def body_rates(x: State, c: PlantModel) -> tuple[float, float, float]:
    """(p, q, r) of a state: for the 'paper' model the exact inverse of eq. (7) applied to the Euler rates."""
    if c.dynamics == RIGID_MODEL:
        return x[9], x[10], x[11]
    phi, theta = x[6], x[7]
    dphi, dth, dpsi = x[9], x[10], x[11]
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    return dphi - dpsi * sth, dth * cphi + dpsi * sphi * cth, -dth * sphi + dpsi * cphi * cth


def initial_state(
    x: float = 0.0, y: float = 0.0, z: float = 0.0,
    vx: float = 0.0, vy: float = 0.0, vz: float = 0.0,
    phi: float = 0.0, theta: float = 0.0, psi: float = 0.0,
    phi_dot: float = 0.0, theta_dot: float = 0.0, psi_dot: float = 0.0,
    dynamics: int = PAPER_MODEL,
) -> State:
    """Plant state from initial position, velocity, attitude and Euler-angle rates (either model)."""
    if dynamics == PAPER_MODEL:
        return (x, y, z, vx, vy, vz, phi, theta, psi, phi_dot, theta_dot, psi_dot)
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    p = phi_dot - psi_dot * sth
    q = theta_dot * cphi + psi_dot * sphi * cth
    r = -theta_dot * sphi + psi_dot * cphi * cth
    return (x, y, z, vx, vy, vz, phi, theta, psi, p, q, r)
