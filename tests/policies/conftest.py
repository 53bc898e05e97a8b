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


CLONE_ONLY = {
    "runner.iterations": 1,
    "runner.transitions_per_update": 64,
    "algorithm.num_learning_epochs": 1,
    "logging.progress_bar": False,
}
"""Overrides of configs/smoke.yaml that make a run little more than its pretraining."""


@pytest.fixture
def clone_rows(tmp_path: Path) -> Callable[[dict[str, object]], list[dict[str, str]]]:
    """``clone_rows(overrides)``: train configs/smoke.yaml with :data:`CLONE_ONLY` and ``overrides``
    (a ``pretrain`` section) in a fresh run directory and return its ``pretrain.csv`` rows."""
    import csv

    from pedsimkit.policies.config import load_train_config
    from pedsimkit.policies.trainer import train

    smoke = Path(__file__).resolve().parents[2] / "configs" / "smoke.yaml"

    def run(overrides: dict[str, object]) -> list[dict[str, str]]:
        run_dir = tmp_path / f"run{len(list(tmp_path.iterdir()))}"
        train(load_train_config(smoke, {**CLONE_ONLY, **overrides}), run_dir)
        with open(run_dir / "pretrain.csv") as handle:
            return list(csv.DictReader(handle))

    return run
