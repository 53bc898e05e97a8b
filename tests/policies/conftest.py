"""Helpers of the training tests."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from pedsimkit.policies.config import TrainConfig


def _evaluate_on_training_scene(config: TrainConfig, checkpoint: Path, episodes: int = 64) -> tuple[float, float]:
    """(success rate, mean return) of a checkpoint on ``episodes`` fixed episodes (seed 1) of the
    config's first environment group, with its time-out."""
    from pedsimkit.eval import evaluate, summarize
    from pedsimkit.eval.runner import EvalScenario
    from pedsimkit.policies.ppo_plugin import PPOPolicy

    group = config.env.groups[0]
    records = evaluate(
        PPOPolicy({"checkpoint": str(checkpoint)}),
        EvalScenario("smoke", group.scenario, group.behavior, "the training scene"),
        episodes=episodes,
        seed=1,
        max_steps=config.env.max_episode_steps,
        scenario_params=group.scenario_params,
    )
    summary = summarize(records)
    return summary.mean("success_rate"), summary.mean("episode_return")


@pytest.fixture
def evaluate_on_training_scene() -> Callable[..., tuple[float, float]]:
    """:func:`_evaluate_on_training_scene`, as a fixture."""
    return _evaluate_on_training_scene
