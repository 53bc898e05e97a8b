"""Robot-steps/s of the full environment pipeline, with the cost of each stage.

    python benchmarks/bench_env.py [--steps 200] [--envs 1 16 64 256]

The `random` scenario (2 robots, 4 pedestrians, 4 obstacles per environment); half of the
environments with ORCA pedestrians, half with SFM; the paper's three sensors; random discrete
actions. Stages are timed inside one step: behaviours, the rest of the world step (integration,
collisions), each sensor, and the environment's own work (reward, resets, gathering).
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np

from pedsimkit.envs import CrowdNavVecEnv, EnvConfig


def timed_env(num_envs: int) -> tuple[CrowdNavVecEnv, dict[str, float]]:
    half = max(1, num_envs // 2)
    groups = [{"scenario": "random", "behavior": "orca", "count": half}]
    if num_envs - half:
        groups.append({"scenario": "random", "behavior": "sfm", "count": num_envs - half})
    env = CrowdNavVecEnv(EnvConfig.model_validate({"groups": groups}))
    costs: dict[str, float] = defaultdict(float)

    def wrap(obj, attr, label):
        original = getattr(obj, attr)

        def timed(*args, **kwargs):
            start = time.perf_counter()
            out = original(*args, **kwargs)
            costs[label] += time.perf_counter() - start
            return out

        setattr(obj, attr, timed)

    for name, behavior in env.world.behaviors.items():
        wrap(behavior, "compute_velocities", f"behavior {name}")
    wrap(env.world, "step", "world step (total)")
    for sensor in env.sensors:
        wrap(sensor, "observe", f"sensor {sensor.name}")
    return env, costs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 16, 64, 256])
    args = parser.parse_args()
    rows = []
    for num_envs in args.envs:
        env, costs = timed_env(num_envs)
        rng = np.random.default_rng(0)
        for _ in range(20):  # JIT warm-up and first resets
            env.step(rng.integers(0, 28, env.num_agents))
        costs.clear()
        start = time.perf_counter()
        for _ in range(args.steps):
            env.step(rng.integers(0, 28, env.num_agents))
        total = time.perf_counter() - start
        behaviors = sum(v for k, v in costs.items() if k.startswith("behavior"))
        sensors = sum(v for k, v in costs.items() if k.startswith("sensor"))
        world_rest = costs["world step (total)"] - behaviors
        env_rest = total - costs["world step (total)"] - sensors
        per_step = 1e3 / args.steps
        stages = {k: v * per_step for k, v in sorted(costs.items()) if k != "world step (total)"}
        stages["world: integrate + collisions"] = world_rest * per_step
        stages["env: reward, resets, gather"] = env_rest * per_step
        rows.append((num_envs, env.num_agents, args.steps * env.num_agents / total, total * per_step, stages))
    print(f"{'envs':>5} {'robots':>6} {'robot-steps/s':>14} {'ms/step':>8}  stage costs (ms/step)")
    for num_envs, agents, rate, ms, stages in rows:
        detail = ", ".join(f"{k} {v:.2f}" for k, v in stages.items())
        print(f"{num_envs:>5} {agents:>6} {rate:>14,.0f} {ms:>8.2f}  {detail}")


if __name__ == "__main__":
    main()
