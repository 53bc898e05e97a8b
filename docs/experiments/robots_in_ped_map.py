"""Session-5 experiment: a trained policy evaluated with the other robots drawn in its pedestrian map.

The policy's own training environment is used unchanged except for ``ped-map: {robots: true}``
(no retraining: the network sees the other robot as a moving disc with a velocity, as it sees a
pedestrian). Prints success and failure rates per scenario, 500 greedy episodes each, scene seed 0
(the seeds `pedsimkit reproduce` uses). Results: docs/training.md, "Table 2 ablation".

    python docs/experiments/robots_in_ped_map.py pedsimkit/data/ppo_psd_mixed.pt
"""

from __future__ import annotations

import argparse
import copy
import dataclasses

from pedsimkit.eval.metrics import summarize
from pedsimkit.eval.runner import EVAL_SCENARIOS, evaluate, resolve_policy

SCENARIOS = ["random-orca", "circular-orca", "random-sfm", "circular-sfm"]


def with_robots_in_ped_map(policy_path: str):
    """The policy, its spec's training environment changed to draw the other robots in the ped map."""
    policy = resolve_policy(policy_path)
    spec = policy.spec()
    trained = copy.deepcopy(dict(spec.trained_env or {}))
    trained.setdefault("sensors", {}).setdefault("ped-map", {})["robots"] = True
    changed = dataclasses.replace(spec, trained_env=trained)
    policy.spec = lambda: changed  # type: ignore[method-assign]  # this experiment's one change
    return policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy")
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    policy = with_robots_in_ped_map(args.policy)
    print("| scenario | success [95 %] | pedestrian | robot | obstacle | timeout |")
    print("|---|---|---|---|---|---|")
    for name in SCENARIOS:
        s = summarize(evaluate(policy, EVAL_SCENARIOS[name], episodes=args.episodes, seed=args.seed))
        success, low, high = s.values["success_rate"]
        rates = [
            s.mean(k)
            for k in ("collision_pedestrian_rate", "collision_robot_rate", "collision_obstacle_rate", "timeout_rate")
        ]
        print(f"| {name} | {success:.3f} [{low:.3f}, {high:.3f}] | " + " | ".join(f"{r:.3f}" for r in rates) + " |")


if __name__ == "__main__":
    main()
