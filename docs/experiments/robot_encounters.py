"""Where two robots of a circular scene collide with each other: by the angle at which their paths cross.

    python docs/experiments/robot_encounters.py POLICY [--scenario circular-orca] [--episodes 500] [--seed 0]

In the circular scenes every agent starts at a random point of one circle and walks to the
opposite point, so all paths cross at the centre, which the two robots reach at about the same
time. The angle between the two robots' start-to-goal directions says how they meet there: near 0
degrees they start side by side and their paths merge at a shallow angle, near 180 they come
head-on. A greedy evaluation (``pedsimkit.eval.runner.evaluate``, the report's scene lists) is
split by that angle, and each band's share of scenes whose robots collided with each other is
printed, with a Wilson 95 % interval.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from pedsimkit.errors import ConfigError
from pedsimkit.eval.metrics import wilson_interval
from pedsimkit.eval.runner import evaluate, resolve_policy, resolve_scenario

BANDS = ((0, 45), (45, 90), (90, 135), (135, 180))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policy")
    parser.add_argument("--scenario", default="circular-orca")
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    # A scene is known by its environment slot and its robots' goals (a new scene in a slot has new ones).
    angle_of: dict[tuple[Any, ...], float] = {}
    collided: set[tuple[Any, ...]] = set()

    def scene_key(robots: Any, e: int) -> tuple[Any, ...]:
        return (e, *np.round(robots.goal[e].ravel(), 3))

    def on_step(env: Any, observation: Any, commands: Any, info: Any) -> None:
        robots = env.world.state.robots
        if robots.goal.shape[1] != 2:
            raise SystemExit(f"{args.scenario}: needs exactly 2 robots per scene")
        for e in range(robots.goal.shape[0]):
            key = scene_key(robots, e)
            if key not in angle_of:
                # each robot's direction to its goal, one step after the scene starts
                d0 = robots.goal[e, 0] - robots.position[e, 0]
                d1 = robots.goal[e, 1] - robots.position[e, 1]
                cosine = d0 @ d1 / max(1e-9, np.linalg.norm(d0) * np.linalg.norm(d1))
                angle_of[key] = float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))
        for e in np.unique(env.agent_env[info.collision_robot]):
            collided.add(scene_key(robots, int(e)))

    if args.episodes < 1:
        parser.error(f"--episodes: must be >= 1, got {args.episodes}")
    try:
        policy = resolve_policy(args.policy)
        scenario = resolve_scenario(args.scenario, None)
    except ConfigError as exc:
        parser.error(f"{exc}")
    records = evaluate(policy, scenario, episodes=args.episodes, seed=args.seed, on_step=on_step)
    robot_collisions = sum(r.outcome == "collision_robot" for r in records)
    print(f"{args.policy} on {args.scenario}: {len(records)} episodes, {robot_collisions} robot-robot collisions")
    print("| crossing angle | scenes | robots collided | share [95 %] |")
    print("|---|---|---|---|")
    for low, high in BANDS:
        scenes = [k for k, a in angle_of.items() if low <= a < high or (high == 180 and a == 180)]
        hits = sum(k in collided for k in scenes)
        lo, hi = wilson_interval(hits, len(scenes)) if scenes else (float("nan"), float("nan"))
        share = hits / len(scenes) if scenes else float("nan")
        print(f"| {low}-{high} deg | {len(scenes)} | {hits} | {share:.3f} [{lo:.3f}, {hi:.3f}] |")


if __name__ == "__main__":
    main()
