"""orchestrator.rl.BlockEnv: an agent in a component's place flies the system's own flight when it replays the
block's outputs (bit for bit, from the start and from a checkpoint mid-flight, with a consumer that feeds
through); Gymnasium's env checker and SyncVectorEnv accept it; reset() restores checkpoints and reloads nothing;
a divergence ends the episode; bad names are refused by name; docs/rl.md and its CEM example run and learn."""

from __future__ import annotations

import importlib.util
import re
import sys
import tempfile
import warnings

import numpy as np
import pytest

import orchestrator
from orchestrator import InputError, simulate

from .conftest import REPO

gymnasium = pytest.importorskip("gymnasium", reason="the `rl` extra (gymnasium) is not installed")
from orchestrator.rl import BlockEnv, tracking_reward  # noqa: E402  (needs gymnasium)

DEFAULT = REPO / "ssp" / "SystemStructure.ssd"
REALISTIC = REPO / "ssp" / "Realistic.ssd"
TORQUES = ("u2", "u3", "u4")
ATTITUDE = tracking_reward(("phi_d", "phi"), ("theta_d", "theta"), ("psi_d", "psi"))


def bounded(low: float = -1.0, high: float = 1.0) -> dict[str, tuple[float, float]]:
    return {name: (low, high) for name in TORQUES}


def pd_policy(names: list[str], kp: float = 0.5, kd: float = 0.1) -> np.ndarray:
    """W of torques = W @ observation: kp (wanted angle - angle) - kd rate on each axis."""
    W = np.zeros((3, len(names)))
    for row, (wanted, angle, rate) in enumerate((("phi_d", "phi", "phi_dot"), ("theta_d", "theta", "theta_dot"),
                                                 ("psi_d", "psi", "psi_dot"))):
        W[row, names.index(wanted)], W[row, names.index(angle)], W[row, names.index(rate)] = kp, -kp, -kd
    return W


def fly(env: BlockEnv, actions, start_time: float | None = None) -> tuple[list[np.ndarray], list[float], bool]:
    """(observations, rewards, terminated) of one episode whose actions come from `actions(step, observation)`."""
    observation, _ = env.reset(options=None if start_time is None else {"start_time": start_time})
    observations, rewards, i = [observation], [], 0
    while True:
        observation, reward, terminated, truncated, _ = env.step(actions(i, observation))
        observations.append(observation)
        rewards.append(reward)
        i += 1
        if terminated or truncated:
            return observations, rewards, terminated


@pytest.mark.parametrize("path, period_s, start_s", [(DEFAULT, 0.001, 0.0), (REALISTIC, 0.005, 0.1)],
                         ids=["default system, from the start", "realistic loop, Tc 5 ms, from 0.1 s"])
def test_an_agent_replaying_the_blocks_outputs_flies_the_systems_own_flight(built, path, period_s, start_s):
    """The independent run: the whole system with the ISMC in place. The agent replays the ISMC's torques at its
    sample instants; what it observes after each held period is what the ISMC read there, bit for bit. In the
    realistic loop the torques feed through the allocator to the motors at the same instant; the episode starts
    from the checkpoint of a flight of the whole system to 0.1 s."""
    episode_s = 0.1
    parameters = {"AttitudeController.Tc": period_s}
    whole = simulate(path, stop_time=start_s + episode_s, parameters=parameters)
    with orchestrator.load_system(path) as system:
        reads = {c.end_connector: c.start for c in system.structure.connections if c.end_element == "AttitudeController"}
        env = BlockEnv(system, reward=ATTITUDE, episode_s=episode_s, start_times=[start_s], parameters=parameters)
        with env:
            assert env.period_s == period_s and env.action_names == list(TORQUES)
            assert env.observation_names == [n for n in system.components["AttitudeController"].connectors if n in reads]
            hold = round(period_s / 0.001)
            first = round(start_s / 0.001)
            torques = np.column_stack([whole[f"AttitudeController.{u}"] for u in TORQUES])
            observations, rewards, terminated = fly(env, lambda i, _: torques[first + i * hold])
    assert not terminated and len(rewards) == round(episode_s / period_s)
    rows = first + hold * np.arange(len(observations))
    expected = np.column_stack([whole[reads[name]][rows] for name in env.observation_names])
    assert np.array_equal(np.array(observations), expected)
    errors = [sum((whole[reads[d]][k] - whole[reads[m]][k]) ** 2 for d, m in (("phi_d", "phi"), ("theta_d", "theta"),
                                                                              ("psi_d", "psi"))) for k in rows[1:]]
    assert np.allclose(rewards, -np.array(errors), rtol=0, atol=1e-15)


def test_gymnasiums_env_checker_accepts_it(built):
    """check_env: spaces, seeded and unseeded resets, step determinism, no shared returned data. Its only
    remarks are the unbounded observations (angles, rates: a Box of infinite bounds)."""
    from gymnasium.utils.env_checker import check_env

    with BlockEnv(DEFAULT, actions=bounded(), reward=ATTITUDE, episode_s=0.05, start_times=[0.0, 0.02]) as env:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env, skip_render_check=True)
    remarks = {str(w.message) for w in caught}
    assert remarks <= {"\x1b[33mWARN: A Box observation space minimum value is -infinity. This is probably too low.\x1b[0m",
                       "\x1b[33mWARN: A Box observation space maximum value is infinity. This is probably too high.\x1b[0m"}, \
        remarks


def test_it_runs_in_a_sync_vector_env_as_it_runs_alone(built, tmp_path, monkeypatch):
    """Two environments side by side (each its own system and FMU instances), reset by seed and reset again by
    the vector env when their episodes end: their observations are those of one environment run alone. Closing
    them leaves TMPDIR as it was."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))

    def make() -> BlockEnv:
        return BlockEnv(DEFAULT, actions=bounded(), reward=ATTITUDE, episode_s=0.01, start_times=[0.0, 0.05])

    vector = gymnasium.vector.SyncVectorEnv([make, make])
    policy = pd_policy(vector.envs[0].observation_names)
    try:
        observations, _ = vector.reset(seed=[3, 4])
        seen = [observations]
        for _ in range(14):  # past the end of the first episodes (10 steps): the vector env resets them
            observations, rewards, terminated, truncated, _ = vector.step(observations @ policy.T)
            seen.append(observations)
            assert not terminated.any()
    finally:
        vector.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    with make() as alone:
        for index, seed in enumerate((3, 4)):
            observation, _ = alone.reset(seed=seed)
            expected = [observation]
            for _ in range(14):
                observation, _, _, truncated, _ = alone.step(observation @ policy.T)
                expected.append(observation)
                if truncated:  # the vector env's next-step autoreset: one step that only resets
                    observation, _ = alone.reset()
                    expected.append(observation)
            assert np.array_equal(np.array(seen)[:, index], np.array(expected)[:15]), index


def test_reset_restores_a_checkpoint_and_a_divergence_ends_the_episode(built):
    """A seeded reset draws a start time and restores its checkpoint: the same FMU instances, the same
    observations as the whole system's there. A torque that pushes the roll away ends the episode at the flight
    limits (terminated, with the diverged reward); the next reset starts again as if nothing had happened."""
    with BlockEnv(DEFAULT, actions=bounded(), reward=ATTITUDE, episode_s=0.5, start_times=[0.0, 0.1, 0.2],
                  diverged_reward=-100.0) as env:
        instances = dict(env._sim.instances)
        starts = {seed: env.reset(seed=seed)[1]["time"] for seed in range(12)}
        assert set(starts.values()) == {0.0, 0.1, 0.2}
        assert all(env.reset(seed=seed)[1]["time"] == t for seed, t in starts.items())  # the same seed, the same start
        assert env._sim.instances == instances  # restored, not reloaded
        whole = simulate(DEFAULT, stop_time=0.2)
        observation, _ = env.reset(options={"start_time": 0.2})
        assert observation[env.observation_names.index("phi")] == whole["Plant.phi"][-1]
        assert observation[env.observation_names.index("phi_d")] == whole["PositionController.phi_d"][-1]

        hold = lambda i, o: np.zeros(3)  # noqa: E731
        first, first_rewards, _ = fly(env, hold, 0.1)
        _, rewards, terminated = fly(env, lambda i, o: np.array([1.0, 0.0, 0.0]), 0.1)  # full roll torque
        assert terminated and rewards[-1] == -100.0 and len(rewards) < 500
        with pytest.raises(gymnasium.error.ResetNeeded):
            env.step(np.zeros(3))
        again, again_rewards, _ = fly(env, hold, 0.1)
    assert np.array_equal(np.array(again), np.array(first)) and again_rewards == first_rewards


def test_the_divergence_is_reported_in_info(built):
    """A roll torque of 1 N.m from hover: the roll reaches its 90 deg limit no sooner than a free body of inertia
    Ix would, t = sqrt(2 (pi/2) Ix / 1 N.m) = 0.153 s (the rotors' clamp and the coupling only slow it)."""
    with BlockEnv(DEFAULT, actions=bounded(), reward=ATTITUDE, episode_s=1.0) as env:
        env.reset(seed=0)
        for _ in range(1000):
            _, _, terminated, truncated, info = env.step(np.array([1.0, 0.0, 0.0]))
            if terminated or truncated:
                break
    assert terminated and not truncated
    assert re.search(r"Plant\.phi: left its limits \[-1.5708, 1.5708\] rad", info["error"]), info["error"]
    assert np.sqrt(2 * (np.pi / 2) * 0.0075 / 1.0) <= info["time"] < 0.2


def test_bad_names_and_options_are_refused_by_name(built):
    with orchestrator.load_system(DEFAULT) as system:
        with pytest.raises(InputError, match="the agent's component 'AttitudeControler' is not in .*SystemStructure.ssd "
                                             "\\(did you mean \"AttitudeController\""):
            BlockEnv(system, "AttitudeControler", reward=ATTITUDE)
        with pytest.raises(InputError, match="observation 'ph' is neither an input of AttitudeController.*did you mean"):
            BlockEnv(system, observations=["phi", "ph"], reward=ATTITUDE)
        with pytest.raises(InputError, match="action 's_phi' is not an output of AttitudeController that a "
                                             "connection carries"):
            BlockEnv(system, actions=["u2", "s_phi"], reward=ATTITUDE)
        with pytest.raises(InputError, match="action 'u2' has bounds"):
            BlockEnv(system, actions={"u2": (1.0, -1.0)}, reward=ATTITUDE)
        with pytest.raises(InputError, match=r"episode_s = 0.0105 s is not a whole number of AttitudeController's "
                                             r"sample periods \(0.001 s\)"):
            BlockEnv(system, reward=ATTITUDE, episode_s=0.0105)
        with pytest.raises(InputError, match="the run option 'stop_time' is the environment's own"):
            BlockEnv(system, reward=ATTITUDE, stop_time=3.0)
        with pytest.raises(InputError, match="does not fit AttitudeController.Tc = 0.0015 s"):
            BlockEnv(system, reward=ATTITUDE, parameters={"AttitudeController.Tc": 0.0015})
        with BlockEnv(system, reward=ATTITUDE, episode_s=0.01) as env:
            with pytest.raises(gymnasium.error.ResetNeeded, match="call reset"):
                env.step(np.zeros(3))
            with pytest.raises(InputError, match="start_time 0.5 s is not one of the start_times 0 s"):
                env.reset(options={"start_time": 0.5})


def test_system_without_a_component_leaves_the_inputs_it_fed_unconnected(built):
    with orchestrator.load_system(DEFAULT) as system:
        reduced = system.without("AttitudeController")
        assert list(reduced.components) == ["Reference", "PositionController", "Plant"]
        assert not [c for c in reduced.structure.connections if "AttitudeController" in (c.start_element, c.end_element)]
        assert len(reduced.structure.connections) == len(system.structure.connections) - 15  # 12 inputs, 3 outputs
        assert reduced.models["Plant"] is system.models["Plant"] and "AttitudeController" in system.components
        reduced.close()  # the work folder stays the system's
        assert system.work_dir.exists()


def load_example(monkeypatch):
    """docs/rl_attitude_cem.py as a module (registered while the test runs: its dataclass needs that)."""
    spec = importlib.util.spec_from_file_location("rl_attitude_cem", REPO / "docs" / "rl_attitude_cem.py")
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)
    spec.loader.exec_module(module)
    return module


def test_the_cross_entropy_example_learns_a_policy_that_beats_hover_in_place(built, monkeypatch):
    """docs/rl_attitude_cem.py --quick, as the tutorial runs it: from all gains zero (hover-in-place), a few CEM
    iterations find positive PD gains whose attitude tracking error over the fixed episodes is several times
    smaller than hover-in-place's."""
    example = load_example(monkeypatch)
    setup = example.QUICK
    with example.make_env(setup) as env:
        hover = example.evaluate(env, example.policy_matrix(np.zeros(4)), setup)
        gains, history = example.cross_entropy(env, setup, log=lambda line: None)
        learned = example.evaluate(env, example.policy_matrix(gains), setup)
        rms = example.rms_error_rad(hover, setup, env), example.rms_error_rad(learned, setup, env)
    assert learned > hover and rms[1] < rms[0] / 2, (hover, learned, rms)
    assert gains[0] > 0 and gains[2] > 0  # stiffness on roll, pitch and yaw: a stabilising policy
    assert history[-1] > history[0]


def python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_the_rl_tutorials_code_runs(built, monkeypatch):
    monkeypatch.chdir(REPO)
    blocks = python_blocks((REPO / "docs" / "rl.md").read_text(encoding="utf-8"))
    assert blocks
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "docs/rl.md", "exec"), namespace)  # noqa: S102 - the documented example itself
    assert namespace["total"] < 0 and namespace["info"]["time"] > 0


def test_the_readmes_reinforcement_learning_section_runs(built, monkeypatch):
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    section = re.search(r"^## Reinforcement learning\n(.*?)(?=^## |\Z)", readme, flags=re.S | re.M)
    if section is None:
        pytest.skip("the README has no 'Reinforcement learning' section yet (the lead adds it from docs/rl.md)")
    blocks = python_blocks(section.group(1))
    assert blocks, "the section shows no Python"
    monkeypatch.chdir(REPO)
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - the documented example itself
    assert namespace["total"] < 0
