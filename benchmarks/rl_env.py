"""What orchestrator.rl.BlockEnv costs: a reset (a checkpoint restored) against a reload, and an env step against
the same communication steps in one run.

    .venv/bin/python benchmarks/rl_env.py [--system SystemStructure] [--repeats 20] [--json out.json]

Figures, each the median over the repeats, in CPU time of this process (the FMUs run in it; CPU time is less
sensitive to the other load of a shared machine than wall time, which is reported beside it):
* reset: BlockEnv.reset(), the checkpoint of a start time restored into the instances (fmi2Reset, initialization,
  every FMU's state set);
* reset without a checkpoint: fmi2Reset and initialization alone (what a start at the start time could do);
* reload: the system loaded again (its FMUs extracted and read), the instances of all but the agent's component
  made and initialized, then closed (what a reset at the start time costs without FMU states; a start later in
  the flight would also fly there again);
* new environment: a BlockEnv made (the reload, plus the whole system's instances that fly to the start time);
* env step: BlockEnv.step() with the agent's period 1 and 10 communication steps, per communication step, against
  one run of the whole system to the same time (our master's step loop, per step): the difference is the cost of
  stepping a period at a time (run(go_on=True)), setting the actions and building the reward's signals.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from orchestrator import Simulation, load_system
from orchestrator.rl import BlockEnv, tracking_reward

REWARD = tracking_reward(("phi_d", "phi"), ("theta_d", "theta"), ("psi_d", "psi"))
TORQUES = {"u2": (-1.0, 1.0), "u3": (-1.0, 1.0), "u4": (-1.0, 1.0)}


def timed(fn) -> tuple[float, float]:
    """(CPU s, wall s) of one call of fn."""
    cpu, wall = time.process_time(), time.perf_counter()
    fn()
    return time.process_time() - cpu, time.perf_counter() - wall


def median(pairs: list[tuple[float, float]]) -> dict[str, float]:
    return {"cpu_ms": 1e3 * statistics.median(p[0] for p in pairs), "wall_ms": 1e3 * statistics.median(p[1] for p in pairs)}


def env_of(system: str, period_s: float, episode_s: float, start_times: tuple[float, ...] = (0.0, 0.5)) -> BlockEnv:
    return BlockEnv(system, actions=TORQUES, reward=REWARD, episode_s=episode_s, start_times=start_times,
                    parameters={"AttitudeController.Tc": period_s})


def measure(system: str, repeats: int) -> dict:
    figures: dict = {"system": system, "repeats": repeats}
    envs: list[BlockEnv] = []
    try:
        def reload() -> None:
            with load_system(system) as loaded, Simulation(loaded.without("AttitudeController")) as sim:
                sim.run(stop_time=sim.start_time, keep=False)

        figures["reload"] = median([timed(reload) for _ in range(3)])
        figures["new_environment"] = median([timed(lambda: envs.append(env_of(system, 0.001, 0.2, (0.0,))))
                                             for _ in range(3)])
        env = env_of(system, 0.001, 0.2)
        envs.append(env)
        env.reset(seed=0)
        figures["reset"] = median([timed(lambda: env.reset(options={"start_time": 0.5})) for _ in range(repeats)])
        sim = env._sim

        def bare_reset() -> None:
            sim.reset()
            sim.initialize()

        figures["reset_without_checkpoint"] = median([timed(bare_reset) for _ in range(repeats)])
        steps: dict = {}
        for hold in (1, 10):
            with env_of(system, 0.001 * hold, 0.2) as held:
                held.reset(options={"start_time": 0.0})

                def episode(held: BlockEnv = held) -> None:  # hover-in-place: no torque
                    held.reset(options={"start_time": 0.0})
                    done = False
                    while not done:
                        _, _, terminated, truncated, _ = held.step(np.zeros(3))
                        done = terminated or truncated

                runs = [timed(episode) for _ in range(max(3, repeats // 5))]
                steps[f"period {hold} steps"] = {k: v / 200 for k, v in median(runs).items()}  # 0.2 s of 1 ms steps
        with load_system(system) as whole_system, Simulation(whole_system, stop_time=0.2) as whole:
            runs = [timed(lambda: whole.run(keep=False)) for _ in range(max(3, repeats // 5))]
            steps["one run of the whole system"] = {k: v / 200 for k, v in median(runs).items()}
        figures["step_per_communication_step"] = steps
    finally:
        for env in envs:
            env.close()
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--system", default="SystemStructure", help="a shipped system's name or a path")
    parser.add_argument("--repeats", type=int, default=20, help="resets measured (default 20)")
    parser.add_argument("--json", type=Path, help="write the figures to this file too")
    args = parser.parse_args()
    figures = measure(args.system, args.repeats)
    print(f"{args.system}: medians, CPU ms (wall ms)")
    for name in ("reset", "reset_without_checkpoint", "reload", "new_environment"):
        print(f"  {name.replace('_', ' '):28s} {figures[name]['cpu_ms']:9.2f} ({figures[name]['wall_ms']:.2f})")
    print(f"  reload / reset: {figures['reload']['cpu_ms'] / figures['reset']['cpu_ms']:.0f}x")
    for name, cost in figures["step_per_communication_step"].items():
        print(f"  per communication step, {name:28s} {cost['cpu_ms']:7.3f} ({cost['wall_ms']:.3f})")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1) + "\n")


if __name__ == "__main__":
    main()
