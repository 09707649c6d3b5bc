"""Reinforcement learning on our systems: a Gymnasium environment whose agent takes one component's place.

    from orchestrator.rl import BlockEnv, tracking_reward
    env = BlockEnv("SystemStructure", agent="AttitudeController",
                   actions={"u2": (-1, 1), "u3": (-1, 1), "u4": (-1, 1)},
                   reward=tracking_reward(("phi_d", "phi"), ("theta_d", "theta"), ("psi_d", "psi")), episode_s=2.0)
    observation, info = env.reset(seed=0)
    observation, reward, terminated, truncated, info = env.step(env.action_space.sample())

How it works. The agent's component is taken out of the system (`System.without`) and our master co-simulates
the rest (orchestrator.Simulation), one sample period of the replaced block at a time (`run(go_on=True)`): an
action is set on the inputs the block drove (through the connections' unit conversions) and held over its
period (its `Tc`, else the communication step); the observations are the outputs the block read. Episodes begin
at FMU-state checkpoints (`Simulation.checkpoint`) taken once, on a flight of the whole system with the replaced
block in place: `reset()` restores one of them (`Simulation.restore`) and reloads nothing.

Needs the `rl` extra: pip install "quadcosim[rl]". Tutorial and measured speeds: docs/rl.md.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as error:  # pragma: no cover - the message is the point
    raise ImportError("orchestrator.rl needs gymnasium: pip install \"quadcosim[rl]\"") from error

from .api import RunOptions, Simulation, load_system
from .engine.overrides import parameter_value
from .engine.state import SavedState
from .engine.system import Conversion, System
from .errors import InputError, did_you_mean

#: reward(signals, action): `signals` maps every observation name, every output 'Component.variable' of the
#: system and 'time' [s] to its value at the end of the step; `action` is the action applied (clipped to the space)
Reward = Callable[[Mapping[str, float], np.ndarray], float]

#: RunOptions that the environment decides itself (the stop time from the episodes, no recording)
_OWN_OPTIONS = ("stop_time", "record", "output_interval", "output", "start_from", "save_state", "progress")


def tracking_reward(*pairs: tuple[str, str], action_weight: float = 0.0) -> Reward:
    """A reward of squared tracking errors: -sum (signals[wanted] - signals[measured])^2 - action_weight |action|^2.

    Parameters: `pairs` (wanted, measured) signal names, e.g. ("phi_d", "phi"); `action_weight` the action's cost.
    Returns: the reward function, for BlockEnv(reward=...).
    """
    if not pairs:
        raise InputError("tracking_reward: give at least one (wanted, measured) pair of signal names")

    def reward(signals: Mapping[str, float], action: np.ndarray) -> float:
        error = sum((signals[wanted] - signals[measured]) ** 2 for wanted, measured in pairs)
        return -float(error) - action_weight * float(np.dot(action, action))

    return reward


@dataclasses.dataclass(frozen=True)
class _Target:
    """One input that an action drives: the component's instance and variable, and the connection's conversion."""

    component: str
    variable: Any  # FmuVariable
    conversion: Conversion


class BlockEnv(gymnasium.Env):
    """A Gymnasium environment in which an agent takes the place of one component of any of our systems.

    Parameters:
        system: a loaded System (kept open), an .ssd/.ssp path or a shipped system's name ('Realistic'; loaded
            here and closed by close()), or None for the default system.
        agent: the component the agent replaces.
        observations: what the agent sees: input connectors of the replaced block ('phi': the output connected
            to AttitudeController.phi) or outputs 'Component.variable'; None: every connected input of the block,
            in its order (what the block itself would have read).
        actions: outputs of the replaced block that the agent sets, as names (unbounded) or a mapping name ->
            (low, high) in the output's unit; None: every connected output, unbounded. An output left out feeds
            its consumers the value it had at the episode's start.
        reward: reward(signals, action) -> float (see `Reward`; `tracking_reward` makes a common one).
        episode_s: simulated time of an episode [s] (a whole number of sample periods): then `truncated`.
        start_times: times [s] an episode may start at, drawn by reset()'s seeded `np_random`; the flight up to
            there is flown by the replaced block itself. None: the system's start time.
        diverged_reward: the reward of a step at which the flight diverged (left the limits; `terminated`);
            None: the reward function's.
        options: a RunOptions (step, start_time, parameters, algorithm, limits); parameters of the replaced
            block apply to the flight up to the start times and give its sample period (`Tc`).
        **changes: RunOptions fields as keywords, on top of `options`.
    Raises: InputError/SspError for a bad name or option (naming it); SimulationError when the flight to a
        start time fails.

    Attributes: observation_names, action_names, period_s (the hold of an action), start_times.
    """

    metadata: dict[str, Any] = {"render_modes": []}
    action_space: spaces.Box  # bounded by the agent's actions (set in _setup)
    observation_space: spaces.Box

    def __init__(self, system: System | str | Path | None = None, agent: str = "AttitudeController", *,
                 observations: Sequence[str] | None = None,
                 actions: Sequence[str] | Mapping[str, tuple[float, float]] | None = None,
                 reward: Reward, episode_s: float = 5.0, start_times: Sequence[float] | None = None,
                 diverged_reward: float | None = None, options: RunOptions | None = None, **changes: Any) -> None:
        options = RunOptions.of(options, **changes)
        given = [name for name in _OWN_OPTIONS if getattr(options, name) != getattr(RunOptions(), name)]
        if given:
            raise InputError(f"BlockEnv: the run option {given[0]!r} is the environment's own (episode_s, start_times "
                             "decide the runs; nothing is recorded)")
        if options.engine != "quadcosim":
            raise InputError(f"BlockEnv runs on our master (engine 'quadcosim'), not {options.engine!r}: it steps "
                             "a few communication points at a time and restores FMU states")
        if not callable(reward):
            raise InputError(f"BlockEnv: reward must be a function reward(signals, action) (got {reward!r})")
        self._owned: System | None = None
        self._sims: list[Simulation] = []
        if not isinstance(system, System):
            system = self._owned = load_system(system)
        try:
            self._setup(system, agent, observations, actions, reward, episode_s, start_times, diverged_reward,
                        options)
        except BaseException:
            self.close()
            raise

    # ---- construction ------------------------------------------------------------------------
    def _setup(self, full: System, agent: str, observations, actions, reward: Reward, episode_s: float,
               start_times, diverged_reward, options: RunOptions) -> None:
        if agent not in full.components:
            raise InputError(f"BlockEnv: the agent's component {agent!r} is not in {full.origin}"
                             f"{did_you_mean(agent, full.components)}")
        self.agent = agent
        self.system = full
        self._reward, self._diverged_reward = reward, diverged_reward
        parameters = dict(options.parameters or {})  # an Enumeration by its item name: the engine types it
        own = {name: value for name, value in parameters.items() if name.partition(".")[0] == agent}
        rest = {name: value for name, value in parameters.items() if name not in own}
        t0 = options.start_time if options.start_time is not None else full.structure.start_time
        starts = sorted({float(t0)} if start_times is None else {float(t) for t in start_times})
        if not starts or not all(math.isfinite(t) and t >= t0 for t in starts):
            raise InputError(f"BlockEnv: start_times must be times [s] at or after the start time {t0:g} s "
                             f"(got {list(start_times or [])!r})")
        if not (isinstance(episode_s, (int, float)) and math.isfinite(episode_s) and episode_s > 0):
            raise InputError(f"BlockEnv: episode_s must be a positive number of seconds (got {episode_s!r})")
        stop = starts[-1] + float(episode_s)
        # the whole system, with the block in place: flies to the start times and is closed again
        whole = Simulation(full, options, stop_time=stop, keep=False, parameters=parameters)
        self._sims.append(whole)
        h = whole.step
        period_name = whole.sample_period_parameter_of(agent)
        period = h
        if period_name is not None:
            period = float(parameter_value(full, own, agent, period_name))  # type: ignore[arg-type]
        self.period_s = period
        self._hold = int(round(period / h))  # whole: the master checked that the step divides Tc
        steps = episode_s / period
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps) or round(steps) < 1:
            raise InputError(f"BlockEnv: episode_s = {episode_s:g} s is not a whole number of {agent}'s sample "
                             f"periods ({period:g} s)")
        self._episode_steps = int(round(steps))
        for t in starts:  # on the block's own sample grid, so that the agent acts where the block would have
            k = (t - whole.start_time) / period
            if abs(k - round(k)) > 1e-6 * max(1.0, k):
                raise InputError(f"BlockEnv: the start time {t:g} s is not a whole number of {agent}'s sample "
                                 f"periods ({period:g} s) after {whole.start_time:g} s")
        self.start_times = starts

        reduced = full.without(agent)
        sim = Simulation(reduced, options, stop_time=stop, keep=False, parameters=rest)
        self._sims.append(sim)
        self._sim = sim
        inputs = [c for c in full.structure.connections if c.end_element == agent]
        outputs = [c for c in full.structure.connections if c.start_element == agent]
        self.observation_names, self._observed = self._observations(sim, observations, inputs)
        self.action_names, self._targets, low, high = self._actions(full, actions, outputs)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(len(self._observed),), dtype=np.float64)
        self.action_space = spaces.Box(low, high, dtype=np.float64)
        # in the ordered algorithm, what the actions feed through to is read again at the point they are set
        self._feed_through = sim.settings.algorithm == "ordered" and any(
            target.variable.name in depends_on for targets in self._targets for target in targets
            for depends_on in reduced.models[target.component].output_dependencies.values())

        # the checkpoints: the whole system flown to each start time, the block's own state then left out
        self._starts: list[SavedState] = []
        for i, t in enumerate(starts):
            whole.run(stop_time=t, go_on=i > 0, keep=False)
            self._starts.append(_without(whole.checkpoint(), agent))
        whole.close()
        self._sims.remove(whole)
        sim.instantiate()
        self._k: int | None = None  # the step index where the instances stand; None before reset()
        self._k_end = 0

    def _observations(self, sim: Simulation, names: Sequence[str] | None, inputs) -> tuple[list[str], np.ndarray]:
        read = {c.end_connector: c.start for c in inputs}
        if names is None:
            names = [n for n in self.system.components[self.agent].connectors if n in read]
            if not names:
                raise InputError(f"BlockEnv: {self.agent} reads nothing in {self.system.origin} (no connection ends "
                                 "at it): name the observations")
        slots = []
        for name in names:
            source = read.get(name, name)
            if source not in sim.layout:
                known = list(read) + sim.layout
                if source in sim.int_layout:
                    raise InputError(f"BlockEnv: observation {name!r} is {sim.system.variable(*source.split('.', 1)).type}: "
                                     "observations are Real outputs")
                raise InputError(f"BlockEnv: observation {name!r} is neither an input of {self.agent} that a connection "
                                 f"feeds nor an output 'Component.variable'{did_you_mean(name, known)}")
            slots.append(sim.layout.index(source))
        return list(names), np.array(slots, dtype=np.intp)

    def _actions(self, full: System, actions, outputs) -> tuple[list[str], list[list[_Target]], np.ndarray, np.ndarray]:
        drives: dict[str, list] = {}
        for c in outputs:
            drives.setdefault(c.start_connector, []).append(c)
        bounds = dict(actions) if isinstance(actions, Mapping) else {}
        if actions is None:
            names = [n for n in full.components[self.agent].connectors if n in drives]
            if not names:
                raise InputError(f"BlockEnv: {self.agent} drives nothing in {full.origin} (no connection starts at it)")
        else:
            names = list(actions)
        targets, low, high = [], [], []
        model = full.models[self.agent]
        for name in names:
            if name not in drives:
                raise InputError(f"BlockEnv: action {name!r} is not an output of {self.agent} that a connection "
                                 f"carries{did_you_mean(name, drives)}")
            if model.variables[name].type != "Real":
                raise InputError(f"BlockEnv: action {name!r} is {model.variables[name].type}: actions are Real outputs")
            lo, hi = bounds.get(name, (-np.inf, np.inf))
            if not (float(lo) < float(hi)):
                raise InputError(f"BlockEnv: action {name!r} has bounds ({lo!r}, {hi!r}): low must be below high")
            low.append(float(lo))
            high.append(float(hi))
            targets.append([_Target(c.end_element, full.variable(c.end_element, c.end_connector), full.conversions[c])
                            for c in drives[name]])
        return names, targets, np.array(low), np.array(high)

    # ---- the Gymnasium API -------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Restore the checkpoint of a start time: drawn by the seeded `np_random` among `start_times`, or
        options['start_time'], one of them.

        Returns: (observation, info) with info {'time': the start time [s]}.
        Raises: InputError for an option other than start_time, or a start time not in `start_times`.
        """
        super().reset(seed=seed)
        options = dict(options or {})
        chosen = options.pop("start_time", None)
        if options:
            raise InputError(f"BlockEnv.reset(): unknown option {next(iter(options))!r} (it takes 'start_time')")
        if chosen is not None:
            times = [state.time for state in self._starts]
            if chosen not in times:
                raise InputError(f"BlockEnv.reset(): start_time {chosen!r} s is not one of the start_times "
                                 f"{', '.join(f'{t:g}' for t in times)} s")
            start = self._starts[times.index(chosen)]
        elif len(self._starts) > 1:
            start = self._starts[int(self.np_random.integers(len(self._starts)))]
        else:
            start = self._starts[0]
        self._sim.restore(start)
        self._sim.run(stop_time=start.time, keep=False)  # the instances restored, standing at the start
        self._k, self._k_end = start.step_index, start.step_index + self._episode_steps * self._hold
        return self._observation(), {"time": start.time}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Hold `action` (clipped to the action space) on the inputs it drives over one sample period.

        Returns: (observation, reward, terminated: the flight diverged or an FMU ended it, truncated: the episode
            is over, info {'time': [s], 'error': the divergence's message when terminated}).
        Raises: gymnasium.error.ResetNeeded before reset() and after an episode ended; SimulationError when an FMU
            fails (reset() starts again from new instances).
        """
        if self._k is None:
            raise gymnasium.error.ResetNeeded("BlockEnv.step(): call reset() first (the episode ended or never began)")
        sim = self._sim
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(self.action_space.shape),
                    self.action_space.low, self.action_space.high)
        t = sim.start_time + self._k * sim.step
        for value, targets in zip(a.tolist(), self._targets):
            for target in targets:
                sim.instances[target.component].set_value(target.variable, target.conversion.factor * value
                                                          + target.conversion.offset, t)
        if self._feed_through:
            sim.propagate(t)
        k = min(self._k + self._hold, self._k_end)
        result = sim.run(stop_time=sim.start_time + k * sim.step, go_on=True, keep=False, check=False)
        if result.status == "failed":
            self._k = None
            raise result.error  # type: ignore[misc]
        ended = result.status == "diverged" or result.settings.get("terminated_by") is not None
        self._k = None if ended or k >= self._k_end else k
        info: dict[str, Any] = {"time": result.final_time}
        if result.error is not None:
            info["error"] = result.error.describe()
        signals = dict(zip(sim.layout, sim.plan.reals_np[:len(sim.layout)].tolist()))
        observation = self._observation()
        signals.update(zip(self.observation_names, observation.tolist()))
        signals["time"] = result.final_time
        reward = float(self._reward(signals, a))
        if ended and self._diverged_reward is not None:
            reward = float(self._diverged_reward)
        return observation, reward, ended, not ended and k >= self._k_end, info

    def _observation(self) -> np.ndarray:
        return self._sim.plan.reals_np.take(self._observed)  # the Real slots, in sim.layout order

    def close(self) -> None:
        """Free every FMU instance and, when the environment loaded the system, its work folder."""
        for sim in self._sims:
            sim.close()
        self._sims.clear()
        if self._owned is not None:
            self._owned.close()
            self._owned = None


def _without(state: SavedState, component: str) -> SavedState:
    """A saved state of the whole system as one of the system without `component` (System.without)."""
    return dataclasses.replace(state, components={n: c for n, c in state.components.items() if n != component},
                               outputs={n: v for n, v in state.outputs.items() if n.partition(".")[0] != component})
