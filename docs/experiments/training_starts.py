"""How a policy fares in the training environment's episodes that start with their scene (all the
scene's robots together, as every evaluation episode starts) against those of respawned robots.

    python docs/experiments/training_starts.py POLICY [--scenario circular] [--behavior orca]
        [--scene-max-steps 1000] [--steps 1500] [--seed 4242]

The policy drives greedily in its own config's environment (``robot_reset: respawn``), restricted
to one group (16 environments); episodes cut short by a scene re-sample are left out. Prints, per
kind of start, the finished episodes and their success, robot-robot and pedestrian collision rates.
"""

from __future__ import annotations

import argparse

import numpy as np

from pedsimkit.envs.batched import CrowdNavVecEnv
from pedsimkit.policies.ppo_policy import load_policy
from pedsimkit.policies.trainer import env_config_for


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policy")
    parser.add_argument("--scenario", default="circular")
    parser.add_argument("--behavior", default="orca")
    parser.add_argument("--scene-max-steps", type=int, default=None, help="default: the policy's config")
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--seed", type=int, default=4242, help="scene seed (training uses 0 and 1,000,003 on)")
    args = parser.parse_args()

    policy = load_policy(args.policy)
    config = env_config_for(policy.config)
    config.groups = [
        g.model_copy(update={"count": 16})
        for g in config.groups
        if g.scenario == args.scenario and g.behavior == args.behavior
    ]
    if not config.groups:
        raise SystemExit(f"error: {args.policy} was not trained on {args.scenario} with {args.behavior}")
    config.seed = args.seed
    if args.scene_max_steps is not None:
        config.scene_max_steps = args.scene_max_steps
    env = CrowdNavVecEnv(config)
    observation = env.observe()
    with_scene = np.ones(env.num_agents, bool)  # the agent's running episode started with its scene
    counts = {start: np.zeros(4, np.int64) for start in (True, False)}  # episodes, arrived, robot, pedestrian
    for _ in range(args.steps):
        observation, _, terminated, truncated, info = env.step(policy.actions(observation).astype(np.int64))
        for agent in np.flatnonzero(terminated | truncated):
            cut = truncated[agent] and info.episode_length[agent] < config.max_episode_steps
            if not cut:
                counts[bool(with_scene[agent])] += [
                    1,
                    info.arrived[agent],
                    info.collision_robot[agent],
                    info.collision_pedestrian[agent],
                ]
            with_scene[agent] = False
        with_scene[np.isin(env.agent_env, np.flatnonzero(env.scene_steps == 0))] = True  # re-sampled scenes
    print(f"{args.policy}: {args.scenario}-{args.behavior}, scene_max_steps {config.scene_max_steps}, seed {args.seed}")
    print("| episodes | count | success | robot-robot collision | pedestrian collision |")
    print("|---|---|---|---|---|")
    for start, (episodes, arrived, robot, pedestrian) in counts.items():
        n = max(int(episodes), 1)
        label = "start with their scene" if start else "respawned"
        print(f"| {label} | {episodes} | {arrived / n:.3f} | {robot / n:.3f} | {pedestrian / n:.3f} |")


if __name__ == "__main__":
    main()
