"""Soft labels (``pretrain.soft_label_temperature``): demonstrations keep the expert's cost of every
discrete action, the clone learns softmax(-cost / T), and held-out scoring reports the regret."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from pedsimkit.envs.batched import CrowdNavVecEnv
from pedsimkit.errors import ConfigError
from pedsimkit.policies.config import load_train_config
from pedsimkit.policies.lookahead import LookaheadUnicycle
from pedsimkit.policies.mirror import mirror_costs
from pedsimkit.policies.pretrain import collect_demonstrations
from pedsimkit.policies.trainer import env_config_for, train

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "configs" / "smoke.yaml"
CROWD = {
    "env.groups": [{"scenario": "random", "behavior": "orca", "count": 2, "scenario_params": {"pedestrians": 4}}],
    "env.max_episode_steps": 60,
}


class ActsOnly:
    """The look-ahead expert seen only through ``act``, as an expert that does not score actions."""

    def __init__(self, expert: LookaheadUnicycle) -> None:
        self._expert = expert
        self.name, self.kinematics, self.uses_world_state = expert.name, expert.kinematics, expert.uses_world_state

    def act(self, observation: Any, world: Any) -> Any:
        return self._expert.act(observation, world)


def _demos(expert: Any, seed: int = 5) -> Any:
    config = load_train_config(SMOKE, CROWD)
    env_config = env_config_for(config)
    env_config.seed = seed
    return collect_demonstrations(CrowdNavVecEnv(env_config), expert, config.training_groups, 200, True, 0.99, 0.01)


def test_scored_demonstrations_keep_the_costs_and_label_what_act_would():
    scored, acted = _demos(LookaheadUnicycle()), _demos(ActsOnly(LookaheadUnicycle()))
    assert acted.action_costs is None
    assert scored.action_costs is not None and scored.action_costs.shape == (len(scored.actions), 28)
    assert np.all(np.isfinite(scored.action_costs))
    # The recorded label is the cheapest action, and the same as the expert's own act() gives.
    np.testing.assert_array_equal(scored.actions, scored.action_costs.argmin(axis=-1))
    np.testing.assert_array_equal(scored.actions, acted.actions)
    np.testing.assert_array_equal(scored.returns, acted.returns)


def test_mirrored_costs_move_to_the_opposite_turn():
    costs = torch.arange(2 * 28, dtype=torch.float32).reshape(2, 28)
    mirrored = mirror_costs(costs, torch.tensor([True, False]))
    assert torch.equal(mirrored[1], costs[1])
    # (v index 1, w index 0 = -0.9 rad/s) takes the cost of (1, 6 = +0.9 rad/s).
    assert mirrored[0, 7].item() == costs[0, 13].item() and mirrored[0, 10].item() == costs[0, 10].item()
    assert torch.equal(mirror_costs(mirrored, torch.tensor([True, False])), costs)


def test_a_clone_learns_soft_labels_and_reports_its_held_out_regret(clone_rows):
    rows = clone_rows(
        {
            **CROWD,
            "pretrain.expert": "lookahead-unicycle",
            "pretrain.transitions": 600,
            "pretrain.epochs": 4,
            "pretrain.batch_size": 64,
            "pretrain.learning_rate": 3e-3,
            "pretrain.soft_label_temperature": 0.5,
            "pretrain.mirror": True,
            "pretrain.validation_transitions": 200,
        }
    )
    losses = [float(r["actor_loss"]) for r in rows]
    regrets = [float(r["val_regret"]) for r in rows]
    assert len(rows) == 4 and losses[-1] < losses[0]
    assert all(np.isfinite(regrets)) and min(regrets) >= 0.0


def test_soft_labels_from_an_expert_that_does_not_score_actions_are_refused(tmp_path):
    overrides = {"runner.iterations": 1, "logging.progress_bar": False, "pretrain.expert": "straight"}
    config = load_train_config(SMOKE, {**overrides, "pretrain.soft_label_temperature": 0.5, "pretrain.transitions": 64})
    with pytest.raises(ConfigError, match="soft_label_temperature needs an expert that scores the 28 actions"):
        train(config, tmp_path / "run")
    assert not (tmp_path / "run").exists()  # refused before anything is written
    continuous = {**overrides, "policy.variant": "psc", "env.action": "continuous"}
    config = load_train_config(SMOKE, {**continuous, "pretrain.soft_label_temperature": 0.5})
    with pytest.raises(ConfigError, match="soft labels are for the discrete variants"):
        train(config, tmp_path / "run")
