"""The realistic loop of model §20 as a plain discrete-time loop over the same functions, without FMI.

The independent reference for ssp/Realistic.ssd (as `closed_loop` is for Fig. 3) and the FMI-free baseline of
the benchmark. At every sample t_k = k Tc, in the order the master's feedthrough schedule gives: the plant's
state and its rotor speeds held over the last period; the sensors' tick; the reference; the PD loop on the
measured position; the ISMC on the measured attitude and the plant's Omega_d; the allocation with the nominal
coefficients; the motors' ESC period (its RMS speeds); then the plant integrates [t_k, t_k+1) on those speeds
with its true coefficients. Every block samples at Tc (the sensors' clock, the ESC period and both controllers).
`RealisticConfig.attitude` puts the LQG (model §21) or INDI (model §22, which reads the rotor speeds held over the
last period through their own sensors) in the ISMC's place.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterator, NamedTuple

from .derivative_filter import REALISTIC_OMEGA_F
from .allocation import Allocation, allocate
from .indi import IndiInputs, IndiParameters, IndiState, indi_step
from .ismc import IsmcInputs, IsmcParameters, IsmcState, ismc_parameters, ismc_step
from .lqg import LqgParameters, LqgState, lqg_step
from .mixer import RotorCommand, from_speeds
from .motor import MotorParameters, latched_command, motor_interval, motor_parameters
from .parameters import HelixParameters, QuadrotorParameters
from .plant import Forcing, advance, body_rates, euler_rates_from_body, plant_model
from .position import PositionInputs, PositionParameters, PositionState, position_parameters, position_step
from .reference import ReferenceSample, helix
from .sensors import (REALISTIC_SENSORS, ROTOR_GROUPS, ROTOR_SENSORS_OFF, ROTOR_SIGNALS, SensorParameters,
                      SensorStreams, initial_sensor_state, sensor_parameters, sensor_tick)




def realistic_ismc_parameters(**options) -> IsmcParameters:
    """The ISMC of the realistic world: Table 2 and model §8 with omega_f = REALISTIC_OMEGA_F (`options` as for
    ismc_parameters)."""
    return ismc_parameters(**{"omega_f": REALISTIC_OMEGA_F, **options})


@dataclass(frozen=True)
class RealisticConfig:
    """Everything that defines one run of the realistic loop; the defaults are model §20's."""

    plant: QuadrotorParameters = QuadrotorParameters()
    nominal: QuadrotorParameters = QuadrotorParameters()  # the allocator's b, d, l and Omega_max
    ismc: IsmcParameters = field(default_factory=realistic_ismc_parameters)
    position: PositionParameters = field(default_factory=position_parameters)
    helix: HelixParameters = HelixParameters(smoothness=4)
    motors: MotorParameters = field(default_factory=motor_parameters)
    sensors: SensorParameters = field(default_factory=lambda: sensor_parameters(REALISTIC_SENSORS))
    cg: tuple[float, float] = (0.0, 0.0)  # m, the plant's cg_x, cg_y
    internal_step: float = 1e-4  # s
    #: another attitude law in place of the ISMC: the LQG (model §21) or INDI (model §22); None: `ismc`
    attitude: LqgParameters | IndiParameters | None = None
    #: the rotor-speed measurements INDI reads (the sensor block's fifth group, with the sensors' seed)
    rotor_sensors: SensorParameters = field(
        default_factory=lambda: sensor_parameters(ROTOR_SENSORS_OFF, layout=ROTOR_GROUPS))


class RealisticSample(NamedTuple):
    """Everything known at one sample t_k (the rotor speeds are held over [t_k, t_k+1))."""

    t: float
    state: tuple
    measured: tuple  # the sensors' outputs: x..vz, phi..psi, p, q, r, phi', theta', psi'
    reference: ReferenceSample
    outer: object  # PositionOutputs
    inner: object  # IsmcOutputs (LqgOutputs, IndiOutputs)
    allocation: Allocation
    rotor_speeds: tuple  # the motors' RMS speeds over the coming period
    rotor: RotorCommand  # what the plant delivers over the coming period


def actuate(omega: tuple, u1: float, u2: float, u3: float, u4: float, nominal: QuadrotorParameters,
            motors: MotorParameters) -> tuple[Allocation, tuple, tuple]:
    """The allocator (nominal b, d, l, Omega_max) and the four motors over one motor period, from the motors'
    speeds `omega` at its start: (the allocation, the speeds at its end, the RMS speeds over it, which the
    plant is handed)."""
    a = allocate(u1, u2, u3, u4, nominal.b, nominal.d, nominal.l, nominal.Omega_max)
    ends, speeds = [], []
    for w, command in zip(omega, a[:4]):
        end, rms = motor_interval(w, latched_command(command, motors), motors.period, motors)
        ends.append(end)
        speeds.append(rms)
    return a, tuple(ends), tuple(speeds)


def run(config: RealisticConfig, stop_time: float, Tc: float = 1e-3) -> Iterator[RealisticSample]:
    """Yield one RealisticSample per period from t = 0 up to and including stop_time.

    Raises ValueError if a block's period differs from Tc.
    """
    law = config.attitude
    for what, period in (("position", config.position.Tc), ("attitude", (law or config.ismc).Tc),
                         ("motors", config.motors.period), ("sensors", config.sensors.Tc),
                         ("rotor sensors", config.rotor_sensors.Tc)):
        if abs(period - Tc) > 1e-12:
            raise ValueError(f"the {what} period {period} s must equal the loop period Tc = {Tc} s")
    p, n = config.plant, config.nominal
    c = plant_model(p)
    x = (0.0,) * 12
    hover = p.hover_rotor_speed_rad_s
    omega = (hover,) * 4  # the motors' state
    held = from_speeds(hover, hover, hover, hover, p.b, p.d, p.l, p.Omega_max)  # before the first step
    sensors, streams = initial_sensor_state(), SensorStreams(config.sensors.seed)
    rotor_sensors, rotor_streams = initial_sensor_state(len(ROTOR_SIGNALS)), SensorStreams(config.sensors.seed,
                                                                                           ROTOR_SIGNALS)
    outer_state = PositionState()
    inner_state = LqgState() if isinstance(law, LqgParameters) else IndiState() if law is not None else IsmcState()
    cg_x, cg_y = config.cg
    m = config.motors
    n_steps = int(math.floor(stop_time / Tc + 1e-9))
    for k in range(n_steps + 1):
        t = k * Tc
        true_values = x[:9] + body_rates(x, c)
        measured, sensors_next = sensor_tick(sensors, true_values, config.sensors, streams)
        measured = measured + euler_rates_from_body(measured[6], measured[7], measured[9], measured[10], measured[11])
        ref = helix(t, config.helix)
        outer, outer_next = position_step(
            outer_state, PositionInputs(*measured[:6], ref.x, ref.y, ref.z, ref.vx, ref.vy, ref.vz,
                                        ref.ax, ref.ay, ref.az, ref.psi), config.position)
        attitude_inputs = IsmcInputs(*measured[6:9], *measured[12:15], outer.phi_d, outer.theta_d,
                                     ref.psi, ref.psi_dot, ref.psi_ddot, held.Omega_d)
        if law is None:
            inner, inner_next = ismc_step(inner_state, attitude_inputs, config.ismc)  # type: ignore[arg-type]
        elif isinstance(law, LqgParameters):
            inner, inner_next = lqg_step(inner_state, attitude_inputs, law)  # type: ignore[arg-type]
        else:  # INDI reads the rotor speeds the plant held over the last step, through their sensors
            speeds_measured, rotor_next = sensor_tick(rotor_sensors, held[4:8], config.rotor_sensors, rotor_streams)
            inner, inner_next = indi_step(inner_state, IndiInputs(*attitude_inputs[:11], *speeds_measured),  # type: ignore[arg-type]
                                          law)
            rotor_sensors = rotor_next
        a, ends, speeds = actuate(omega, outer.u1, inner.u2, inner.u3, inner.u4, n, m)
        rotor = from_speeds(*speeds, p.b, p.d, p.l, p.Omega_max)
        yield RealisticSample(t, x, measured, ref, outer, inner, a, speeds, rotor)
        if k == n_steps:
            break
        tau_x, tau_y = 0.0, 0.0
        if cg_x or cg_y:
            tau_x, tau_y = tau_x - cg_y * rotor.u1, tau_y + cg_x * rotor.u1
        forcing = Forcing(rotor.u1, rotor.u2, rotor.u3, rotor.u4, rotor.Omega_d, 0.0, 0.0, 0.0, tau_x, tau_y, 0.0)
        x = advance(x, Tc, forcing, c, config.internal_step)
        omega, held = ends, rotor
        sensors, outer_state, inner_state = sensors_next, outer_next, inner_next
