"""Soft labels (``pretrain.soft_label_temperature``): demonstrations keep the expert's cost of every
discrete action, the clone learns softmax(-cost / T), and held-out scoring reports the regret."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from pedsimkit.envs.batched import CrowdNavVecEnv
from pedsimkit.errors import ConfigError
from pedsimkit.policies.config import load_train_config, training_departures
from pedsimkit.policies.lookahead import LookaheadUnicycle
from pedsimkit.policies.mirror import mirror_costs
from pedsimkit.policies.pretrain import PretrainConfig, collect_demonstrations, pretrain
from pedsimkit.policies.rsl import MapNavModel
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
    with pytest.raises(ConfigError, match=r"soft_label_temperature: .* action costs are for the discrete variants"):
        train(config, tmp_path / "run")


def _ordinary_and_dangerous_states(danger_share: float) -> Any:
    """One observation repeated with two kinds of expert costs: in the ordinary states action 7 is
    best and action 3 a second best 1 s behind; in a ``danger_share`` of them action 3 is best and
    action 7 a predicted collision (40 s). Cloning must pick one action for all of them."""
    demos = _demos(LookaheadUnicycle())
    count = len(demos.returns)
    dangerous = np.arange(count) < round(danger_share * count)
    costs = np.full((count, 28), 5.0, dtype=np.float32)
    costs[:, 7] = np.where(dangerous, 40.0, 0.0)
    costs[:, 3] = np.where(dangerous, 0.0, 1.0)
    first = {k: np.repeat(v[:1], count, axis=0) for k, v in demos.observations.items()}
    return replace(demos, observations=first, actions=costs.argmin(axis=-1), action_costs=costs)


@pytest.mark.parametrize(("regret_weight", "learned"), [(0.0, 7), (0.3, 3)])
def test_the_expected_regret_keeps_the_clone_off_an_action_that_collides(regret_weight, learned):
    # Soft labels alone average the targets: action 7 gets 0.66 of them and wins, though a quarter
    # of the states call it a collision. The expected regret prices that quarter at 40 s.
    demos = _ordinary_and_dangerous_states(danger_share=0.25)
    torch.manual_seed(0)
    batch = {k: torch.from_numpy(v[:2].astype(np.float32)) for k, v in demos.observations.items()}
    actor = MapNavModel(
        TensorDict(batch, [2]),
        {"actor": list(batch)},
        "actor",
        28,
        network={"channels": [4, 4, 4], "feature_dim": 32, "hidden_dims": [32]},
    )
    settings = PretrainConfig(
        expert="lookahead-unicycle", epochs=30, batch_size=16, soft_label_temperature=0.5, regret_weight=regret_weight
    )
    pretrain(actor, None, demos, settings, True, torch.device("cpu"), torch.Generator().manual_seed(0))
    actor.eval()
    with torch.no_grad():
        logits = actor.mlp(actor.get_latent(TensorDict({k: v[:1] for k, v in batch.items()}, [1])))[0]
    assert int(logits.argmax()) == learned


def test_the_expected_regret_needs_scored_demonstrations_and_is_named_as_a_departure(tmp_path):
    overrides = {"runner.iterations": 1, "logging.progress_bar": False, "pretrain.expert": "straight"}
    config = load_train_config(SMOKE, {**overrides, "pretrain.regret_weight": 0.1, "pretrain.transitions": 64})
    with pytest.raises(ConfigError, match="regret_weight needs an expert that scores the 28 actions"):
        train(config, tmp_path / "run")
    assert not (tmp_path / "run").exists()
    scored = load_train_config(SMOKE, {"pretrain.expert": "lookahead-unicycle", "pretrain.regret_weight": 0.1})
    assert any("expected regret in the loss at 0.1/s" in d for d in training_departures(scored))
