"""The closed loop of Fig. 3 as a plain discrete-time loop over the same functions, without FMI (model §9).

This is the independent reference against which the co-simulation is checked: same functions,
same order, no master algorithm. At every sample t_k = k Tc it (1) samples the plant and the
reference, (2) runs the outer loop, (3-5) the ISMC with the previous Omega_d, (6) realises the rotor
command, which is then held while the plant is integrated over [t_k, t_k+1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterator, NamedTuple

from .ismc import IsmcInputs, IsmcParameters, IsmcState, ismc_parameters, ismc_step
from .mixer import RotorCommand, realise
from .parameters import HelixParameters, QuadrotorParameters
from .plant import PAPER_MODEL, Forcing, PlantModel, State, advance, euler_rates, initial_state, plant_model
from .position import PositionInputs, PositionParameters, PositionState, position_parameters, position_step
from .reference import ReferenceSample, helix


@dataclass(frozen=True)
class Disturbance:
    """Constant world-frame force [N] and body torque [N m] acting on the plant."""

    Fx: float = 0.0
    Fy: float = 0.0
    Fz: float = 0.0
    tau_x: float = 0.0
    tau_y: float = 0.0
    tau_z: float = 0.0


@dataclass(frozen=True)
class LoopConfig:
    """Everything that defines one closed-loop run; the defaults are the model's defaults (ISMC with sat)."""

    plant: QuadrotorParameters = QuadrotorParameters()
    dynamics: int = PAPER_MODEL
    plant_gyro: int = 0
    ismc: IsmcParameters = field(default_factory=ismc_parameters)
    position: PositionParameters = field(default_factory=position_parameters)
    helix: HelixParameters = HelixParameters()
    disturbance: Disturbance = Disturbance()
    internal_step: float = 1e-4  # s, RK4 step of the plant
    x0: State = (0.0,) * 12


class LoopSample(NamedTuple):
    """Everything known at one sample t_k (inputs held over [t_k, t_k+1))."""

    t: float
    state: State
    reference: ReferenceSample
    outer: object  # PositionOutputs
    inner: object  # IsmcOutputs
    rotor: RotorCommand


def hover_rotor(p: QuadrotorParameters) -> RotorCommand:
    """The rotors at hover: what the plant reports before its first step."""
    return realise(p.m * p.g, 0.0, 0.0, 0.0, p.b, p.d, p.l, p.Omega_max)


def run(config: LoopConfig, stop_time: float, Tc: float | None = None) -> Iterator[LoopSample]:
    """Yield one LoopSample per control period from t = 0 up to and including stop_time."""
    Tc = config.ismc.Tc if Tc is None else Tc
    if abs(config.position.Tc - Tc) > 1e-12 or abs(config.ismc.Tc - Tc) > 1e-12:
        raise ValueError("the controllers' sample periods must equal the loop period Tc")
    p = config.plant
    c: PlantModel = plant_model(p, config.dynamics, config.plant_gyro)
    dist = config.disturbance
    x = config.x0 if config.dynamics == PAPER_MODEL else initial_state(*config.x0[:9], *config.x0[9:], dynamics=config.dynamics)
    outer_state, inner_state = PositionState(), IsmcState()
    last_rotor = hover_rotor(p)
    n_steps = int(math.floor(stop_time / Tc + 1e-9))
    for k in range(n_steps + 1):
        t = k * Tc
        ref = helix(t, config.helix)
        rates = euler_rates(x, c)
        outer, outer_next = position_step(
            outer_state,
            PositionInputs(x[0], x[1], x[2], x[3], x[4], x[5], ref.x, ref.y, ref.z, ref.vx, ref.vy, ref.vz,
                           ref.ax, ref.ay, ref.az, ref.psi),
            config.position)
        inner, inner_next = ismc_step(
            inner_state,
            IsmcInputs(x[6], x[7], x[8], rates[0], rates[1], rates[2], outer.phi_d, outer.theta_d,
                       ref.psi, ref.psi_dot, ref.psi_ddot, last_rotor.Omega_d),
            config.ismc)
        rotor = realise(outer.u1, inner.u2, inner.u3, inner.u4, p.b, p.d, p.l, p.Omega_max)
        yield LoopSample(t, x, ref, outer, inner, rotor)
        if k == n_steps:
            break
        forcing = Forcing(rotor.u1, rotor.u2, rotor.u3, rotor.u4, rotor.Omega_d,
                          dist.Fx, dist.Fy, dist.Fz, dist.tau_x, dist.tau_y, dist.tau_z)
        x = advance(x, Tc, forcing, c, config.internal_step)
        outer_state, inner_state, last_rotor = outer_next, inner_next, rotor
