"""Did the expert see a student's collisions coming? The expert's regret of the student's actions before each one.

    python docs/experiments/collision_regret.py POLICY [--scenario circular-orca] [--kind robot] \
        [--episodes 200] [--seed 0] [--lead 1.0]

A greedy evaluation (``pedsimkit.eval.runner.evaluate``, the report's scene lists) of POLICY, with
``lookahead-unicycle`` (the expert pretraining clones) scoring the 28 actions in every state the
policy acts in. The *regret* of an action is the expert's cost of it minus the cost of its best
action (s); a predicted collision costs 20-40 s more than the best action, so a regret above
20 s says the expert's rollout of that action collides. For every collision of ``--kind``
(robot, pedestrian or obstacle) the script prints the regret of the colliding robot's action
``--lead`` seconds before it and whether it was above 20 s, its speed when it collided, and, as
a baseline, the regret of the policy's actions in the states where the two robots of a scene are
within 1 m of each other.

If most collisions were foreseen (regret above 20 s a second before), the expert knew better and
the student did not learn it: a cloning problem. If the regret was near 0, the expert would have
done the same and its constant-velocity predictions missed the collision: the teacher's limit.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.plugins import get_registry
from pedsimkit.core.policy import Policy
from pedsimkit.core.state import WorldState
from pedsimkit.envs.actions import DISCRETE_ACTIONS
from pedsimkit.errors import ConfigError
from pedsimkit.eval.runner import evaluate, resolve_policy, resolve_scenario
from pedsimkit.policies.lookahead import LookaheadUnicycle

FORESEEN = 20.0
"""s of regret above which the expert's rollout of the action collides (its collision_cost)."""


class ScoredPolicy:
    """The policy under test, unchanged, with the expert's costs of its action in every state it acts in."""

    def __init__(self, policy: Any) -> None:
        self._policy = policy
        self._expert = cast(LookaheadUnicycle, get_registry().policy("lookahead-unicycle"))
        self.regret: list[NDArray[np.float64]] = []  # per step, (E, R) s
        self.robot_gap: list[NDArray[np.float64]] = []  # per step, (E,) m between the first two robots
        self.speed: list[NDArray[np.float64]] = []  # per step, (E, R) m/s

    def __getattr__(self, name: str) -> Any:
        return getattr(self._policy, name)

    def act(self, observation: Mapping[str, NDArray[np.float32]], world: WorldState) -> NDArray[np.float64]:
        commands = np.asarray(self._policy.act(observation, world), dtype=np.float64)
        costs = self._expert.action_costs(world)  # (E, R, 28) s
        chosen = np.abs(commands[..., None, :] - DISCRETE_ACTIONS).sum(axis=-1).argmin(axis=-1)  # (E, R)
        self.regret.append(np.take_along_axis(costs, chosen[..., None], axis=-1)[..., 0] - costs.min(axis=-1))
        r = world.robots
        if r.position.shape[1] >= 2:
            both = r.present[:, 0] & r.present[:, 1]
            gap = np.linalg.norm(r.position[:, 0] - r.position[:, 1], axis=-1) - r.radius[:, 0] - r.radius[:, 1]
            self.robot_gap.append(np.where(both, gap, np.inf))
        self.speed.append(np.linalg.norm(r.velocity, axis=-1))
        return commands


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policy")
    parser.add_argument("--scenario", default="circular-orca")
    parser.add_argument("--kind", choices=("robot", "pedestrian", "obstacle"), default="robot")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--lead", type=float, default=1.0, help="s before the collision at which to score the action")
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes: must be >= 1, got {args.episodes}")
    if args.lead < 0:
        parser.error(f"--lead: must be >= 0, got {args.lead}")
    try:
        policy = ScoredPolicy(resolve_policy(args.policy))
        scenario = resolve_scenario(args.scenario, None)
    except ConfigError as exc:
        parser.error(f"{exc}")

    collisions: list[tuple[int, int, int]] = []  # (step, env, robot slot)
    step_seconds: list[float] = []

    def on_step(env: Any, observation: Any, commands: Any, info: Any) -> None:
        for agent in np.flatnonzero(getattr(info, f"collision_{args.kind}")):
            collisions.append((len(policy.regret) - 1, int(env.agent_env[agent]), int(env.agent_robot[agent])))
        if not step_seconds:
            step_seconds.append(float(env.world.state.dt))

    # ScoredPolicy forwards everything but act() to the policy it wraps, so it drives as that policy does.
    records = evaluate(cast(Policy, policy), scenario, episodes=args.episodes, seed=args.seed, on_step=on_step)
    lead = round(args.lead / step_seconds[0])
    regret, speed = np.stack(policy.regret), np.stack(policy.speed)  # (T, E, R)
    print(f"{args.policy} on {args.scenario}: {len(records)} episodes, {len(collisions)} {args.kind} collisions")
    if policy.robot_gap:
        near = np.stack(policy.robot_gap) < 1.0  # (T, E)
        near_regret = regret[near]  # both robots of each near state
        print(
            f"states with the two robots within 1 m: {near.sum()}; regret of the policy's actions there: "
            f"mean {near_regret.mean():.2f} s, median {np.median(near_regret):.2f} s"
        )
    if not collisions:
        return
    before = np.array([regret[max(0, t - lead), e, r] for t, e, r in collisions])
    at_speed = np.array([speed[t, e, r] for t, e, r in collisions])
    foreseen = int((before > FORESEEN).sum())
    print(
        f"regret of the colliding robot's action {args.lead:g} s before: mean {before.mean():.1f} s; "
        f"above {FORESEEN:g} s (a collision the expert foresaw): {foreseen} of {len(collisions)}"
    )
    print(f"speed when it collided: mean {at_speed.mean():.2f} m/s, at full speed {int((at_speed > 0.55).sum())}")
    print("| collision | step | regret before (s) | speed (m/s) |")
    print("|---|---|---|---|")
    for i, ((t, e, r), value, v) in enumerate(zip(collisions, before, at_speed, strict=True)):
        print(f"| {i} (env {e}, robot {r}) | {t} | {value:.1f} | {v:.2f} |")


if __name__ == "__main__":
    main()
