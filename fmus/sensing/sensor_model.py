"""SensorModel FMU: sampled, delayed, biased, noisy measurements of the plant's states (SPEC §15)."""

from __future__ import annotations

from ..core.plant import euler_rates_from_body
from ..core.parameters import QuadrotorParameters
from ..core.sensors import (GROUPS, REALISTIC_SENSORS, ROTOR_GROUPS, ROTOR_SENSORS_OFF, ROTOR_SIGNALS, SIGNALS,
                            SensorParameters, SensorState, SensorStreams, initial_sensor_state, sensor_parameters,
                            sensor_tick)
from ..fmi.slave import DefaultExperiment, SampledBlock
from ..fmi.variables import input, integer_parameter, output, parameter

_UNIT = {"position": "m", "velocity": "m/s", "attitude": "rad", "gyro": "rad/s", "rotor": "rad/s"}
_WHAT = {"x": "position x (earth frame)", "y": "position y (earth frame)", "z": "position z (earth frame, up)",
         "vx": "velocity x (earth frame)", "vy": "velocity y (earth frame)", "vz": "velocity z (earth frame)",
         "phi": "roll angle", "theta": "pitch angle", "psi": "yaw angle",
         "p": "body roll rate (gyro)", "q": "body pitch rate (gyro)", "r": "body yaw rate (gyro)"}
_GROUP_OF = {s: g for g, signals in GROUPS.items() for s in signals}
_RATES = ("phi_dot", "theta_dot", "psi_dot")
_RATE_DEPS = ("phi_true", "theta_true", "p_true", "q_true", "r_true")


_HOVER = QuadrotorParameters().hover_rotor_speed_rad_s
_LAYOUT = {**GROUPS, **ROTOR_GROUPS}


def _group_parameters(groups: dict[str, tuple[float, float, float, float]]):
    for group, (sigma, walk, delay, period) in groups.items():
        unit = _UNIT[group]
        yield parameter(f"sigma_{group}", sigma, unit, f"{group}: standard deviation of the white noise per sample")
        yield parameter(f"bias_walk_{group}", walk, unit,
                        f"{group}: bias random walk sigma_b, the bias's standard deviation after 1 s (SPEC's "
                        f"unit/sqrt(s) times sqrt(1 s)): beta[k+1] = beta[k] + sigma_b sqrt(Ts / 1 s) N(0, 1)")
        yield parameter(f"delay_{group}", delay, "s", f"{group}: transport delay D, a whole multiple of Tc")
        yield parameter(f"sample_period_{group}", period, "s",
                        f"{group}: sample period Ts, a whole multiple of Tc (held between samples)")


class SensorModel(SampledBlock):
    """Sensors (SPEC §15): y[k] = x(t_k - D) + bias[k] + noise[k], sampled every Ts and held, per signal.

    Position, velocity, attitude and gyro (body rates) each have a noise sigma, a bias random walk, a delay
    D (a FIFO of clock ticks) and a sample period, both whole multiples of the clock Tc. Every signal has
    its own seeded noise and bias streams indexed by sample: the same seed gives the same measurements
    whatever the communication step. The Euler-angle rates for the controllers are computed from the
    measured body rates and attitude (eq. 7). Defaults: SPEC §15's realistic set; all zero (and every
    sample period = Tc) passes the true values through. Alone it shows the noise on a vehicle at rest.
    The rotor speeds (ESC telemetry, read by INDI: model §22) are a fifth group, off by default.
    """

    DEFAULT_EXPERIMENT = DefaultExperiment(0.0, 1.0, 1e-3)
    OUTPUT_NAMES = SIGNALS + _RATES + ROTOR_SIGNALS
    VARIABLES = (
        *_group_parameters(REALISTIC_SENSORS),
        integer_parameter("seed", 1, "seed of the noise and bias streams (each signal has its own)", 0, 2**31 - 1),
        parameter("Tc", 1e-3, "s", "sensor clock (the control period); the communication step must divide it"),
        *(input(f"{s}_true", 0.0, _UNIT[_GROUP_OF[s]], f"true {_WHAT[s]} (from the plant)") for s in SIGNALS),
        *(output(s, _UNIT[_GROUP_OF[s]], f"measured {_WHAT[s]}", (f"{s}_true",), "discrete") for s in SIGNALS),
        output("phi_dot", "rad/s", "roll Euler-angle rate from the measured body rates and attitude (eq. 7)",
               _RATE_DEPS, "discrete"),
        output("theta_dot", "rad/s", "pitch Euler-angle rate from the measured body rates and attitude",
               _RATE_DEPS, "discrete"),
        output("psi_dot", "rad/s", "yaw Euler-angle rate from the measured body rates and attitude", _RATE_DEPS,
               "discrete"),
        # the rotor speeds (model §22), declared last so that the other value references stay as they were
        *_group_parameters(ROTOR_SENSORS_OFF),
        *(input(f"{s}_true", _HOVER, "rad/s", f"true speed of rotor {s[-1]}, held over the last step (from the "
                "plant; start: hover)") for s in ROTOR_SIGNALS),
        *(output(s, "rad/s", f"measured speed of rotor {s[-1]} (ESC telemetry; off by default: the true value)",
                 (f"{s}_true",), "discrete") for s in ROTOR_SIGNALS),
    )
    _TRUE_NAMES = tuple(f"{s}_true" for s in SIGNALS + ROTOR_SIGNALS)

    def initial_state(self) -> SensorState:
        return initial_sensor_state(len(self._TRUE_NAMES))

    def configure(self) -> tuple[SensorParameters, SensorStreams]:
        groups = {g: tuple(getattr(self, f"{kind}_{g}") for kind in ("sigma", "bias_walk", "delay", "sample_period"))
                  for g in _LAYOUT}
        p = sensor_parameters(groups, self.Tc, self.seed, _LAYOUT)
        return p, SensorStreams(p.seed, SIGNALS + ROTOR_SIGNALS)

    def sample(self, state: SensorState):
        p, streams = self._config
        d = self.__dict__
        held, nxt = sensor_tick(state, tuple(d[n] for n in self._TRUE_NAMES), p, streams)
        phi, theta = held[6], held[7]
        return held[:12] + euler_rates_from_body(phi, theta, held[9], held[10], held[11]) + held[12:], nxt
