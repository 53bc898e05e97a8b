"""What the shield does in the episodes that time out: how often it overrode the network, and how
fast the robot was driving, over each episode's last ``--tail`` steps, by outcome.

    python docs/experiments/shield_timeouts.py [POLICY.pt] [--scenario random-orca] [--episodes 500]
        [--seed 0] [--horizon 0.6] [--tail 50]

Every step records, per robot, whether the shield's action differs from the network's most
probable one and the commanded speed; when the robot's episode ends, its last ``tail`` steps are
summarised under its outcome. Prints one line per outcome: episodes, share of the last steps that
were overridden, and the mean commanded speed (m/s) over them.
"""

from __future__ import annotations

import argparse
from collections import defaultdict, deque

import numpy as np

from pedsimkit.core.plugins import get_registry
from pedsimkit.eval.runner import evaluate, resolve_scenario
from pedsimkit.eval.reproduce import SHIPPED_POLICY


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policy", nargs="?", default=str(SHIPPED_POLICY))
    parser.add_argument("--scenario", default="random-orca")
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--horizon", type=float, default=0.6)
    parser.add_argument("--tail", type=int, default=50)
    args = parser.parse_args()
    if args.horizon <= 0 or args.tail < 1 or args.episodes < 1:
        parser.error("--horizon must be > 0, --tail and --episodes >= 1")
    policy = get_registry().policy("ppo", {"checkpoint": args.policy, "shield_horizon": args.horizon})
    shield = policy.shield
    assert shield is not None
    last_step: dict[str, np.ndarray] = {}

    def act_per_agent(observation):  # the plug-in's own choice, with the network's recorded beside it
        probabilities = policy.loaded.probabilities(observation)
        chosen = shield.choose(probabilities, observation["sensor_map"], observation.get("ped_map"))
        last_step["overridden"] = chosen != probabilities.argmax(axis=1)
        last_step["speed"] = policy.loaded.commands(chosen)[:, 0]
        return policy.loaded.commands(chosen)

    policy.act_per_agent = act_per_agent  # type: ignore[method-assign]
    history: dict[int, deque[tuple[bool, float]]] = defaultdict(lambda: deque(maxlen=args.tail))
    ended: dict[str, list[tuple[float, float]]] = defaultdict(list)

    def on_step(env, observation, commands, info):
        for agent in np.flatnonzero(info.active):
            history[agent].append((bool(last_step["overridden"][agent]), float(last_step["speed"][agent])))
        done = info.active & (info.terminated | (info.truncated & ~info.cut))
        for agent in np.flatnonzero(done):
            if info.arrived[agent]:
                outcome = "success"
            elif info.truncated[agent] and not info.terminated[agent]:
                outcome = "time-out"
            else:
                outcome = "collision"
            steps = np.array(history.pop(agent))
            ended[outcome].append((steps[:, 0].mean(), steps[:, 1].mean()))

    evaluate(policy, resolve_scenario(args.scenario, None), episodes=args.episodes, seed=args.seed, on_step=on_step)
    print(f"{args.scenario}, {args.episodes} episodes, seed {args.seed}, shield {args.horizon} s, last {args.tail} steps")
    print("| outcome | episodes | overridden | speed m/s |")
    print("|---|---|---|---|")
    for outcome, rows in sorted(ended.items()):
        values = np.array(rows)
        print(f"| {outcome} | {len(values)} | {values[:, 0].mean():.2f} | {values[:, 1].mean():.2f} |")


if __name__ == "__main__":
    main()
