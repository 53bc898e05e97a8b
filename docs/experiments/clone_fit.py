"""How closely a discrete policy follows the ``lookahead-unicycle`` expert, state by state.

Accuracy (the same action as the expert) undersells a student when several of the 28 actions cost
about the same, so this also reports the *regret*: the expert's cost of the student's action minus
the cost of the expert's own, in seconds (``LookaheadUnicycle.action_costs``), and how often the
student's action is within 0.5 s / 2 s of the best. The scenes are those of the policy's own
training config on a seed training never uses, driven either by the expert (the states cloning
learns from) or by the student itself (the states it meets: DAgger's view). Compared with the
training accuracy in the run's ``pretrain.csv``, the numbers tell underfitting (both low) from a
failure to generalise (training high, these low).

    python docs/experiments/clone_fit.py runs/RUN/pretrained.pt --transitions 20000 --driver student
"""

from __future__ import annotations

import argparse

import numpy as np

from pedsimkit.envs.batched import CrowdNavVecEnv
from pedsimkit.policies.lookahead import LookaheadUnicycle
from pedsimkit.policies.ppo_policy import load_policy
from pedsimkit.policies.pretrain import static_gap
from pedsimkit.policies.trainer import env_config_for


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy", help="a discrete policy file or checkpoint (pretrained.pt, policy.pt)")
    parser.add_argument("--transitions", type=int, default=20_000, help="robot steps to score")
    parser.add_argument("--driver", choices=["expert", "student"], default="expert")
    parser.add_argument("--seed", type=int, default=777, help="scene seed (training uses 0 and 1,000,003 on)")
    parser.add_argument(
        "--scene-max-steps", type=int, default=None, help="re-sample scenes after this many steps (default: config's)"
    )
    args = parser.parse_args()

    policy = load_policy(args.policy)
    if not policy.discrete:
        raise SystemExit(f"error: {args.policy} is a continuous policy; this measures discrete ones")
    env_config = env_config_for(policy.config)
    env_config.seed = args.seed
    if args.scene_max_steps is not None:  # two clones trained on different settings score the same states
        env_config.scene_max_steps = args.scene_max_steps
    env = CrowdNavVecEnv(env_config)
    own = policy.config.pretrain.expert == "lookahead-unicycle"
    expert = LookaheadUnicycle(dict(policy.config.pretrain.expert_params) if own else None)
    labels = env.group_labels()
    regrets: list[list[float]] = [[] for _ in labels]
    agree: list[list[bool]] = [[] for _ in labels]
    by_state: list[tuple[float, float, bool, float]] = []  # (goal distance m, regret s, agrees, obstacle gap m)
    observation = env.observe()
    steps = -(-args.transitions // env.num_agents)
    for _ in range(steps):
        costs = expert.action_costs(env.world.state)[env.agent_env, env.agent_robot]  # (A, 28) s
        present = env.world.state.robots.present[env.agent_env, env.agent_robot]
        best = costs.argmin(axis=-1)
        chosen = policy.actions(observation).astype(np.int64)
        regret = costs[np.arange(len(chosen)), chosen] - costs[np.arange(len(chosen)), best]
        distance = np.linalg.norm(observation["goal"][:, :2], axis=-1)
        # Gap from each robot's disc to the nearest obstacle or wall now (the static part of the expert's check).
        obstacle_gap = static_gap(env.world.state)[env.agent_env, env.agent_robot]  # (A,) m
        for agent in np.flatnonzero(present):
            group, agrees = int(env.agent_group[agent]), bool(chosen[agent] == best[agent])
            regrets[group].append(float(regret[agent]))
            agree[group].append(agrees)
            by_state.append((float(distance[agent]), float(regret[agent]), agrees, float(obstacle_gap[agent])))
        observation, *_ = env.step(best if args.driver == "expert" else chosen)

    print(f"{args.policy}: {args.driver} drives, scene seed {args.seed}, scene_max_steps {env_config.scene_max_steps}")
    print("| group | states | accuracy | mean regret (s) | median regret (s) | within 0.5 s | within 2 s |")
    print("|---|---|---|---|---|---|---|")
    rows = [(label, np.array(r), np.array(a)) for label, r, a in zip(labels, regrets, agree, strict=True)]
    rows.append(("all", np.concatenate([r for _, r, _ in rows]), np.concatenate([a for _, _, a in rows])))
    states = np.array(by_state)
    # The maps reach 3 m to each side: beyond that the goal (and the way to it) is out of sight.
    for low, high in ((0.0, 1.5), (1.5, 3.0), (3.0, np.inf)):
        near = (states[:, 0] >= low) & (states[:, 0] < high)
        rows.append((f"goal {low:g}-{high:g} m", states[near, 1], states[near, 2].astype(bool)))
    for low, high in ((-np.inf, 0.3), (0.3, 1.0), (1.0, np.inf)):
        near = (states[:, 3] >= low) & (states[:, 3] < high)
        rows.append((f"obstacle gap {low:g}-{high:g} m", states[near, 1], states[near, 2].astype(bool)))
    for label, r, a in rows:
        if len(r) == 0:
            continue
        print(
            f"| {label} | {len(r)} | {a.mean():.3f} | {r.mean():.2f} | {np.median(r):.2f} | "
            f"{(r <= 0.5).mean():.3f} | {(r <= 2.0).mean():.3f} |"
        )


if __name__ == "__main__":
    main()
