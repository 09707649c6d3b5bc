"""Default values of the paper's Tables 1-3 and of the reference helix (model §2, §10).

Plain frozen dataclasses: the single source of the numbers used by the FMUs, the
direct (FMI-free) reference loop and the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class QuadrotorParameters:
    """Physical parameters of the quadrotor (Table 1, model §2)."""

    m: float = 0.650  # kg
    Ix: float = 7.5e-3  # kg m^2
    Iy: float = 7.5e-3  # kg m^2
    Iz: float = 1.3e-2  # kg m^2
    b: float = 3.13e-5  # N s^2 (thrust coefficient)
    d: float = 7.5e-7  # N m s^2 (drag coefficient)
    Jr: float = 6e-5  # kg m^2 (rotor inertia)
    l: float = 0.23  # m (arm length)
    g: float = GRAVITY_M_S2  # m/s^2
    Omega_max: float = 400.0  # rad/s (rotor speed limit; thrust/weight ~ 3.1)

    @property
    def hover_thrust_N(self) -> float:
        return self.m * self.g

    @property
    def hover_rotor_speed_rad_s(self) -> float:
        return math.sqrt(self.m * self.g / (4.0 * self.b))


@dataclass(frozen=True)
class AxisIsmcGains:
    """ISMC gains of one attitude axis (Table 2): s = e' + k1 e + k2 int(e); s' = -lambda1 sw(s) - lambda2 s."""

    k1: float = 5.0  # 1/s
    k2: float = 2.0  # 1/s^2
    lambda1: float = 1.0  # rad/s^2
    lambda2: float = 5.0  # 1/s


@dataclass(frozen=True)
class AxisPdGains:
    """Outer-loop gains of one position axis (Table 3; kI = 0 is the paper)."""

    kP: float = 2.0  # 1/s^2
    kD: float = 1.0  # 1/s
    kI: float = 0.0  # 1/s^3


@dataclass(frozen=True)
class HelixParameters:
    """The reference helix of model §10 (our choice; the paper gives none)."""

    R: float = 2.0  # m, radius
    omega: float = 0.5  # rad/s, angular rate after the ramp
    Tr: float = 5.0  # s, phase ramp duration
    H: float = 1.0  # m, initial climb
    Tz: float = 4.0  # s, climb duration
    vc: float = 0.1  # m/s, climb rate along the helix
    Psi: float = math.pi / 4.0  # rad, yaw amplitude (peak-to-peak)
    omega_psi: float = 2.0 * math.pi / 15.0  # rad/s, yaw oscillation rate
    smoothness: int = 2  # 2: model §10; 4: model §17 (continuous up to the snap)
