"""Score the `lookahead-unicycle` expert with other cost parameters, one setting per line.

    python docs/experiments/expert_params.py '{}' '{"horizon": 4.0}' '{"collision_cost": 50}' \
        [--scenario random-orca] [--episodes 100] [--seed 12345]

Each argument is a JSON object of ``LookaheadParams`` fields (``{}``: the defaults). Every
setting drives the same greedy evaluation scenes (``pedsimkit.eval.runner.evaluate``), so the
lines differ only by the expert's parameters. The expert is the teacher that pretraining clones,
and on random-orca the fine-tuned student stays below it (docs/training.md, "Where the 0.9 target
stands"), so this shows how far the teacher itself can be raised by its cost weights.
"""

from __future__ import annotations

import argparse
import json
import time

from pedsimkit.core.plugins import get_registry
from pedsimkit.errors import ConfigError
from pedsimkit.eval.metrics import summarize
from pedsimkit.eval.runner import evaluate, resolve_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("settings", nargs="+", help="JSON objects of lookahead-unicycle parameters")
    parser.add_argument("--scenario", default="random-orca")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=12345)
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes: must be >= 1, got {args.episodes}")
    # Every setting is checked before the first (minutes-long) evaluation starts.
    try:
        scenario = resolve_scenario(args.scenario, None)
        experts = []
        for text in args.settings:
            params = json.loads(text)
            if not isinstance(params, dict):
                parser.error(f"{text}: not a JSON object of lookahead-unicycle parameters")
            experts.append((text, get_registry().policy("lookahead-unicycle", params)))
    except (json.JSONDecodeError, ConfigError) as exc:
        parser.error(f"{exc}")
    print(f"lookahead-unicycle on {args.scenario}: {args.episodes} episodes, seed {args.seed}")
    print("| parameters | success [95 %] | pedestrian | robot | obstacle | time-out | wall s |")
    print("|---|---|---|---|---|---|---|")
    for text, expert in experts:
        started = time.perf_counter()
        summary = summarize(evaluate(expert, scenario, episodes=args.episodes, seed=args.seed, batch=50))
        success, low, high = summary.values["success_rate"]  # Wilson interval, as in the report
        print(
            f"| {text} | {success:.3f} [{low:.3f}, {high:.3f}] | "
            f"{summary.mean('collision_pedestrian_rate'):.3f} | {summary.mean('collision_robot_rate'):.3f} | "
            f"{summary.mean('collision_obstacle_rate'):.3f} | {summary.mean('timeout_rate'):.3f} | "
            f"{time.perf_counter() - started:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
