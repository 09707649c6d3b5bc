"""What a run does beyond the system file: times, algorithm, values, what to record, what stops it."""

from __future__ import annotations

from dataclasses import dataclass, field

ALGORITHMS = ("ordered", "jacobi")
DEFAULT_STOP_TIME = 10.0  # s, when neither the settings nor the .ssd say
DEFAULT_STEP = 1e-3  # s


@dataclass
class RunSettings:
    """Settings of a run; None means 'from the .ssd's DefaultExperiment' (else the defaults above)."""

    start_time: float | None = None
    stop_time: float | None = None
    step: float | None = None
    algorithm: str = "ordered"
    #: 'Component.variable' -> value (a start value or parameter, applied after the .ssv values)
    overrides: dict[str, object] = field(default_factory=dict)
    #: patterns of the outputs to record ('Plant.*', 'AttitudeController.u2'); None = every output
    record: list[str] | None = None
    #: 'pattern' -> (min, max) of outputs that end the run when left; None or {} = no limits
    limits: dict[str, tuple[float, float]] | None = None
    #: record every communication point that is a whole multiple of this interval [s] from the start (None: every
    #: one); the interval must be a whole number of steps
    output_interval: float | None = None
    #: the name of a Real parameter in seconds that is a component's sample period (the communication step
    #: must divide it); None: no such convention
    sample_period_parameter: str | None = None
    #: run FMUs each in a process of its own, so that a crash or a hang stops the run with a message instead of
    #: ending the process (engine/isolation.py): True every component's, names those components' (on top of
    #: those the system file marks with its isolation annotation), False only those the file marks
    isolate: bool | tuple[str, ...] = False
    #: the longest a call into an isolated FMU may take [s] before the run stops and its process is killed;
    #: None: the file's stepTimeout, else 60 s; 0: no limit
    step_timeout: float | None = None
    #: 'Component' -> the name of its Real parameter in seconds that is its sample period, for components whose
    #: parameter is not named by the convention above (an FMU of another tool: 'Ts', 'sample_time', ...)
    sample_periods: dict[str, str] = field(default_factory=dict)

    def describe(self) -> dict[str, object]:
        """The settings as plain data (for results and reports)."""
        return {"start_time": self.start_time, "stop_time": self.stop_time, "step": self.step,
                "algorithm": self.algorithm, "overrides": dict(self.overrides), "record": self.record,
                "limits": None if self.limits is None else dict(self.limits), "output_interval": self.output_interval,
                "isolate": self.isolate if isinstance(self.isolate, bool) else list(self.isolate),
                "step_timeout": self.step_timeout, "sample_periods": dict(self.sample_periods)}
