"""WindDisturbance FMU: the plant's disturbance force and torque as functions of time (fmus/core/wind.py)."""

from __future__ import annotations

from ..core.wind import CHANNELS, ChannelSpec, WindParameters, disturbance, wind_gusts
from ..fmi.slave import Block, DefaultExperiment, StateError, rebuild
from ..fmi.variables import integer_parameter, output, parameter

_UNIT = {"Fx": "N", "Fy": "N", "Fz": "N", "tau_x": "N.m", "tau_y": "N.m", "tau_z": "N.m"}
_WHAT = {"Fx": "force along the earth x axis", "Fy": "force along the earth y axis",
         "Fz": "force along the earth z axis (up)", "tau_x": "torque about the body x axis",
         "tau_y": "torque about the body y axis", "tau_z": "torque about the body z axis"}
#: default: a moderate gusty wind in +x (about 4.5 deg of tilt to hold against it)
_LEVEL = {"Fx": 0.5}
_GUST = {"Fx": 0.25, "Fy": 0.25}


def _channel_parameters():
    for name in CHANNELS:
        yield parameter(f"{name}_level", _LEVEL.get(name, 0.0), _UNIT[name],
                        f"{_WHAT[name]}: the constant value, the step height or the sinusoid's amplitude")
    for name in CHANNELS:
        yield parameter(f"{name}_gust", _GUST.get(name, 0.0), _UNIT[name],
                        f"{_WHAT[name]}: standard deviation of the added Dryden-like gust (0 = none)")


class WindDisturbance(Block):
    """Wind and test disturbances (fmus/core/wind.py): earth-frame force and body torque for the plant.

    Each channel is a deterministic profile (constant, step or sinusoid, shared by all channels) plus
    a seeded first-order Dryden gust: reproducible for a given seed and gust sample period, whatever
    the communication step. Outputs depend only on time: no inputs.
    """

    FEEDTHROUGH = False
    DEFAULT_EXPERIMENT = DefaultExperiment(0.0, 10.0, 1e-2)
    VARIABLES = (
        integer_parameter("profile", 0, "shape of the levels: 0 constant, 1 step at t_step, 2 sinusoid", 0, 2),
        parameter("t_step", 0.0, "s", "time of the step (profile 1)"),
        parameter("frequency", 0.5, "1/s", "frequency of the sinusoid in Hz (profile 2)"),
        parameter("phase", 0.0, "rad", "phase of the sinusoid, level sin(2 pi f t + phase) (profile 2)"),
        *_channel_parameters(),
        parameter("gust_time_constant", 1.0, "s", "correlation time of the gusts, tau = L/V (scale length / airspeed)"),
        parameter("gust_sample_period", 0.05, "s", "period of the gusts' white-noise samples, linear in between "
                  "(the airframe averages out eddies smaller than itself: ~0.05 s at a few m/s)"),
        integer_parameter("seed", 1, "seed of the gusts' white noise (each channel has its own stream)", 0, 2**31 - 1),
        *(output(name, _UNIT[name], f"disturbance {_WHAT[name]}") for name in CHANNELS),
    )

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._t = 0.0

    def configure(self):
        p = WindParameters(
            self.profile, self.t_step, self.frequency, self.phase,
            tuple(ChannelSpec(getattr(self, f"{n}_level"), getattr(self, f"{n}_gust")) for n in CHANNELS),
            self.gust_time_constant, self.gust_sample_period, self.seed)
        return p, wind_gusts(p, self.start_time)

    def setup_experiment(self, start_time: float, stop_time: float | None = None, tolerance: float | None = None) -> None:
        super().setup_experiment(start_time, stop_time, tolerance)
        self._t = start_time
        self._config = None  # the gusts start at the start time

    def state_values(self) -> dict:
        gusts = self._config[1] if self._config is not None else ()
        return {"t": self._t, "gusts": [None if g is None else g.state() for g in gusts]}

    def restore_values(self, values: dict) -> None:
        self._t = rebuild(0.0, values["t"], "t")
        gusts, saved = (self._config[1] if self._config is not None else ()), values["gusts"]
        if not isinstance(saved, list) or len(saved) != len(gusts) or any(
                (g is None) != (s is None) for g, s in zip(gusts, saved)):
            raise StateError("the saved gusts are not those of these parameters (a channel with a gust and "
                             "one without)")
        for gust, state in zip(gusts, saved):
            if gust is not None:
                gust.restore(state)

    def compute_outputs(self) -> None:
        p, gusts = self._config
        self.write(CHANNELS, disturbance(self._t, p, gusts))

    def advance(self, current_time: float, step_size: float) -> None:
        self._t = current_time + step_size
