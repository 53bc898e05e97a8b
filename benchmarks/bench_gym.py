"""Robot-steps/s of the ways into the simulator: batched env, rsl-rl, Gymnasium vector and single, SB3, PettingZoo.

    python benchmarks/bench_gym.py [--envs 64] [--steps 100] [--rounds 5]

Every way steps the same scenes: ``random`` (4 pedestrians, ORCA and SFM mixed per pedestrian, 4
obstacles), one controlled robot per scene, the paper's three sensors, random discrete actions,
200-step episodes with resets as each interface does them. Gymnasium's ``SyncVectorEnv`` over the
single env and PettingZoo's one two-robot scene per call are the slow paths and get fewer steps.
The ways take turns for ``--rounds`` rounds (a shared machine's load then hits all alike); the
table gives the median over rounds of robot-steps per second of wall time and of this process's
CPU time, and each way's ratio to the batched env. SB3 and PettingZoo rows need the ``rl`` extra.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import torch

import pedsimkit  # noqa: F401  (registers pedsimkit/CrowdNav-v0)
from pedsimkit.envs.batched import CrowdNavVecEnv
from pedsimkit.envs.gym_vector import CrowdNavVectorEnv
from pedsimkit.envs.rsl_vecenv import RslRlNavEnv

SCENE = {"scenario": "random", "behavior": {"orca": 0.5, "sfm": 0.5}}

Stepper = Callable[[np.ndarray], None]


def batched(num_envs: int) -> tuple[Stepper, int]:
    config = CrowdNavVectorEnv(num_envs=num_envs, **SCENE).config
    env = CrowdNavVecEnv(config)  # auto-reset inside step, as rsl-rl trains
    return (lambda actions: env.step(actions)), env.num_agents


def rsl(num_envs: int) -> tuple[Stepper, int]:
    config = CrowdNavVectorEnv(num_envs=num_envs, **SCENE).config
    env = RslRlNavEnv(config)
    return (lambda actions: env.step(torch.from_numpy(actions).float()[:, None])), env.num_envs


def gym_vector(mode: str) -> Callable[[int], tuple[Stepper, int]]:
    def make(num_envs: int) -> tuple[Stepper, int]:
        env = gym.make_vec("pedsimkit/CrowdNav-v0", num_envs=num_envs, autoreset_mode=mode, **SCENE)
        env.reset(seed=0)
        return (lambda actions: env.step(actions)), num_envs

    return make


def gym_sync(num_envs: int) -> tuple[Stepper, int]:
    env = gym.make_vec("pedsimkit/CrowdNav-v0", num_envs=num_envs, vectorization_mode="sync", **SCENE)
    env.reset(seed=0)
    return (lambda actions: env.step(actions)), num_envs


def sb3(num_envs: int) -> tuple[Stepper, int]:
    from pedsimkit.envs.sb3 import make_sb3_vec_env

    env = make_sb3_vec_env(num_envs, **SCENE)
    env.reset()
    return (lambda actions: env.step(actions)), num_envs


def pettingzoo(num_envs: int) -> tuple[Stepper, int]:
    from pedsimkit.envs.pettingzoo_env import CrowdNavParallelEnv

    env = CrowdNavParallelEnv(**SCENE)  # the paper's two-robot scene
    env.reset(seed=0)

    def step(actions: np.ndarray) -> None:
        if not env.agents:
            env.reset()
        env.step({agent: int(actions[i]) for i, agent in enumerate(env.agents)})

    return step, len(env.possible_agents)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--steps", type=int, default=100, help="steps per round of the batched ways")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(1)
    ways: dict[str, tuple[Callable[[int], tuple[Stepper, int]], int, int]] = {
        # name: (factory, environments, steps per round)
        "batched CrowdNavVecEnv": (batched, args.envs, args.steps),
        "rsl-rl RslRlNavEnv": (rsl, args.envs, args.steps),
        "Gymnasium make_vec (NextStep)": (gym_vector("NextStep"), args.envs, args.steps),
        "Gymnasium make_vec (SameStep)": (gym_vector("SameStep"), args.envs, args.steps),
        "SB3 SB3VecEnv": (sb3, args.envs, args.steps),
        "Gymnasium SyncVectorEnv": (gym_sync, args.envs, max(args.steps // 10, 5)),
        "PettingZoo (1 scene)": (pettingzoo, 1, args.steps),
    }
    steppers = {}
    for name, (factory, num_envs, _) in ways.items():
        try:
            steppers[name] = factory(num_envs)
        except ImportError as error:  # SB3 / PettingZoo without the rl extra
            print(f"skipped {name}: {error}")
    rng = np.random.default_rng(0)
    for step, agents in steppers.values():  # warm-up: JIT and first resets
        for _ in range(10):
            step(rng.integers(0, 28, agents))
    wall: dict[str, list[float]] = {name: [] for name in steppers}
    cpu: dict[str, list[float]] = {name: [] for name in steppers}
    for _ in range(args.rounds):
        for name, (step, agents) in steppers.items():
            steps = ways[name][2]
            actions = rng.integers(0, 28, (steps, agents))
            start_wall, start_cpu = time.perf_counter(), time.process_time()
            for t in range(steps):
                step(actions[t])
            wall[name].append(steps * agents / (time.perf_counter() - start_wall))
            cpu[name].append(steps * agents / (time.process_time() - start_cpu))
    reference = statistics.median(cpu["batched CrowdNavVecEnv"])
    print(f"{args.envs} environments (PettingZoo: one scene of 2 robots), median of {args.rounds} rounds")
    print(f"{'way in':<32} {'robots':>6} {'robot-steps/s wall':>19} {'robot-steps/s CPU':>18} {'CPU vs batched':>15}")
    for name, (_, agents) in steppers.items():
        rate_cpu = statistics.median(cpu[name])
        print(
            f"{name:<32} {agents:>6} {statistics.median(wall[name]):>19,.0f} {rate_cpu:>18,.0f} "
            f"{rate_cpu / reference:>14.2f}x"
        )


if __name__ == "__main__":
    main()
