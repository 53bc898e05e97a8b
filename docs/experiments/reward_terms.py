"""Each reward term summed per episode, for a policy on an evaluation scenario (docs/training.md,
"The proximity penalty").

    python docs/experiments/reward_terms.py POLICY SCENARIO [--episodes 100] [--seed 777]

POLICY is a plug-in name (``orca-unicycle``, ``lookahead-unicycle``) or a policy file. The episodes
are the evaluation's (``pedsimkit.eval.runner.evaluate``, greedy, scene seeds from ``--seed``).
Printed per episode: the paper's four terms with d_min on surface gaps (the environment's
default), the safety term again with d_min between centres (``reward.distance: center``, the
environment's own centre distance), the two returns, and the fraction of robot steps with
a pedestrian closer than 1 m (gap).
"""

from __future__ import annotations

import argparse

import numpy as np

from pedsimkit.envs.reward import RewardConfig, compute_reward
from pedsimkit.eval.runner import evaluate, resolve_policy, resolve_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policy")
    parser.add_argument("scenario")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=777)
    args = parser.parse_args()
    reward = RewardConfig()
    sums = dict.fromkeys(("goal", "safe", "step", "shaping", "safe_center"), 0.0)
    steps = {"near": 0, "all": 0}

    def on_step(env, observation, commands, info) -> None:  # type: ignore[no-untyped-def]
        active = info.active
        for key, values in info.reward_terms.items():
            sums[key] += float(values[active].sum())
        gap = info.nearest_pedestrian_distance[active]
        # The safety term as `reward.distance: center` computes it: the environment's own centre
        # distance (after the step, like the reward's) through the reward function itself.
        centre = env._nearest_centre_distance()[active]
        collided = (info.collision_pedestrian | info.collision_robot | info.collision_obstacle)[active]
        unused = np.zeros(centre.shape)
        _, terms = compute_reward(reward, unused, unused, np.zeros(centre.shape, bool), collided, centre)
        sums["safe_center"] += float(terms["safe"].sum())
        steps["near"] += int((gap < reward.safety_distance).sum())
        steps["all"] += int(active.sum())

    records = evaluate(
        resolve_policy(args.policy), resolve_scenario(args.scenario, None), args.episodes, args.seed, on_step=on_step
    )
    n = len(records)
    success = np.mean([r.outcome == "success" for r in records])
    per = {k: v / n for k, v in sums.items()}
    surface = per["goal"] + per["safe"] + per["step"] + per["shaping"]
    centre = surface - per["safe"] + per["safe_center"]
    print(
        f"{args.policy} on {args.scenario}: {n} episodes, success {success:.3f}; per episode: goal {per['goal']:.0f}, "
        f"safe {per['safe']:.0f} (centres: {per['safe_center']:.0f}), step {per['step']:.0f}, "
        f"shaping {per['shaping']:.0f}; return {surface:.0f} (centres: {centre:.0f}); "
        f"steps with a pedestrian within 1 m: {steps['near'] / steps['all']:.2f}"
    )


if __name__ == "__main__":
    main()
