"""Learn a linear attitude policy for the quadrotor with a small cross-entropy method (numpy only), in the place
of the ISMC attitude controller of the default system, until it beats hover-in-place (docs/rl.md).

    .venv/bin/python docs/rl_attitude_cem.py            # the full version (about 70 s of CPU time)
    .venv/bin/python docs/rl_attitude_cem.py --quick    # what tests/test_rl.py runs (about 5 s of CPU time)

The policy, per axis (roll, pitch, yaw): torque = kp * (wanted angle - angle) + kd * (wanted rate - rate), linear
in the observations (the wanted rate is the reference's for yaw, 0 for roll and pitch, whose wanted rates the block
does not read). Four gains are learnt, in N.m/rad and N.m.s/rad: (kp, kd) of roll and pitch (one pair: the body is
symmetric, Ix = Iy) and (kp, kd) of yaw. All gains zero is hover-in-place: no torque at all.
"Beats" means a higher mean return over the same fixed episodes, i.e. a smaller attitude tracking error.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys

import numpy as np

from orchestrator.rl import BlockEnv, tracking_reward

#: (wanted angle, angle, rate) per axis, then the wanted yaw rate: the observations, in this order
AXES = (("phi_d", "phi", "phi_dot"), ("theta_d", "theta", "theta_dot"), ("psi_d", "psi", "psi_dot"))
OBSERVATIONS = [name for axis in AXES for name in axis] + ["psi_d_dot"]
#: a 100 Hz loop: the agent's and the position controller's sample period, the communication step, and a plant
#: integrated in 2 ms RK4 sub-steps, so that an episode costs a fraction of a second
PARAMETERS = {"AttitudeController.Tc": 0.01, "PositionController.Tc": 0.01, "Plant.internal_step": 0.002}
DIVERGED_REWARD = -100.0  # a flight that leaves the limits (|phi|, |theta| < 90 deg) scores this at once


@dataclasses.dataclass(frozen=True)
class Setup:
    """One version of the example: its episodes, the CEM's population and the seed of everything random."""

    episode_s: float
    start_times: tuple[float, ...]  # every candidate is flown from each of them: the fixed evaluation
    population: int
    elites: int
    iterations: int
    seed: int = 0


QUICK = Setup(episode_s=1.5, start_times=(0.0, 2.0), population=10, elites=3, iterations=3)
FULL = Setup(episode_s=2.0, start_times=(0.0, 1.0, 2.0, 3.0, 4.0), population=16, elites=4, iterations=10)


def make_env(setup: Setup) -> BlockEnv:
    """The agent in the place of the default system's AttitudeController, torques bounded to +-1 N.m."""
    return BlockEnv("SystemStructure", agent="AttitudeController",
                    observations=OBSERVATIONS,
                    actions={"u2": (-1.0, 1.0), "u3": (-1.0, 1.0), "u4": (-1.0, 1.0)},
                    reward=tracking_reward(*[(wanted, measured) for wanted, measured, _ in AXES]),
                    diverged_reward=DIVERGED_REWARD, episode_s=setup.episode_s, start_times=setup.start_times,
                    step=0.01, parameters=PARAMETERS)


def policy_matrix(gains: np.ndarray) -> np.ndarray:
    """The 3 x 10 matrix W of action = W @ observation (OBSERVATIONS' order) from the gains (kp, kd) of roll and
    pitch and (kp, kd) of yaw."""
    kp_tilt, kd_tilt, kp_yaw, kd_yaw = np.asarray(gains, dtype=float)
    W = np.zeros((3, len(OBSERVATIONS)))
    for axis, (kp, kd) in enumerate(((kp_tilt, kd_tilt), (kp_tilt, kd_tilt), (kp_yaw, kd_yaw))):
        W[axis, 3 * axis:3 * axis + 3] = (kp, -kp, -kd)
    W[2, OBSERVATIONS.index("psi_d_dot")] = kd_yaw
    return W


def episode_return(env: BlockEnv, W: np.ndarray, start_time: float) -> float:
    """The return of one episode from `start_time` with the policy action = W @ observation."""
    observation, _ = env.reset(options={"start_time": start_time})
    total, done = 0.0, False
    while not done:
        observation, reward, terminated, truncated, _ = env.step(W @ observation)
        total += reward
        done = terminated or truncated
    return total


def evaluate(env: BlockEnv, W: np.ndarray, setup: Setup) -> float:
    """The mean return over the fixed episodes (one from each start time)."""
    return float(np.mean([episode_return(env, W, t) for t in setup.start_times]))


def cross_entropy(env: BlockEnv, setup: Setup, log=print) -> tuple[np.ndarray, list[float]]:
    """The CEM: sample gains from a Gaussian, keep the elites, refit; from hover-in-place (all gains 0).

    Returns: the final mean gains and the mean return of the elites at each iteration.
    """
    rng = np.random.default_rng(setup.seed)
    scale = np.tile([1.0, 0.2], 2)  # N.m/rad and N.m.s/rad: torques of the order of the rotors' 1 N.m
    mean, std = np.zeros(4), scale
    history = []
    for iteration in range(setup.iterations):
        candidates = mean + std * rng.standard_normal((setup.population, 4))
        scores = np.array([evaluate(env, policy_matrix(c), setup) for c in candidates])
        elite = candidates[np.argsort(scores)[-setup.elites:]]
        mean, std = elite.mean(axis=0), elite.std(axis=0) + 0.02 * scale
        history.append(float(np.sort(scores)[-setup.elites:].mean()))
        log(f"iteration {iteration + 1}: elite return {history[-1]:.4f}, gains {np.round(mean, 3).tolist()}")
    return mean, history


def rms_error_rad(ret: float, setup: Setup, env: BlockEnv) -> float:
    """The RMS attitude tracking error [rad] that a mean return stands for (the reward is minus the squared
    errors summed over the steps, the episode's steps are episode_s / period_s)."""
    return math.sqrt(max(-ret, 0.0) / (setup.episode_s / env.period_s))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the short version the tests run")
    args = parser.parse_args(argv)
    setup = QUICK if args.quick else FULL
    with make_env(setup) as env:
        hover = evaluate(env, policy_matrix(np.zeros(4)), setup)
        print(f"hover-in-place: return {hover:.4f}, RMS attitude error {rms_error_rad(hover, setup, env):.4f} rad")
        gains, _ = cross_entropy(env, setup)
        learned = evaluate(env, policy_matrix(gains), setup)
        print(f"learned policy: return {learned:.4f}, RMS attitude error {rms_error_rad(learned, setup, env):.4f} rad")
    print("the learned policy beats hover-in-place" if learned > hover else "hover-in-place was not beaten")
    return 0 if learned > hover else 1


if __name__ == "__main__":
    sys.exit(main())
