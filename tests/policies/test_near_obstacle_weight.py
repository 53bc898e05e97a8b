"""Cloning with states near obstacles weighted up (``pretrain.near_obstacle_weight``): the gap each
demonstration records, the weights it gives, and what they do to the clone; and the states where a
shielded teacher vetoed an action weighted up (``pretrain.vetoed_state_weight``)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from pedsimkit.core.scene import RobotSpec, Scene
from pedsimkit.core.world import World
from pedsimkit.envs.batched import CrowdNavVecEnv
from pedsimkit.errors import ConfigError
from pedsimkit.policies.config import load_train_config, training_departures
from pedsimkit.policies.lookahead import LookaheadUnicycle
from pedsimkit.policies.pretrain import (
    Demonstrations,
    PretrainConfig,
    collect_demonstrations,
    merge_demonstrations,
    near_obstacle_weights,
    pretrain,
    static_gap,
)
from pedsimkit.policies.rsl import MapNavModel
from pedsimkit.policies.trainer import env_config_for

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "configs" / "smoke.yaml"


def test_the_gap_is_measured_from_the_robots_disc_to_the_nearest_circle():
    scene = Scene(
        robots=[RobotSpec((1.0, 1.0), (5.0, 1.0)), RobotSpec((4.0, 4.0), (1.0, 4.0))],
        circles=[(2.5, 1.0, 0.5)],
    )
    world = World([scene])
    radius = world.state.robots.radius[0]
    expected = [1.5 - 0.5 - radius[0], np.hypot(1.5, 3.0) - 0.5 - radius[1]]
    np.testing.assert_allclose(static_gap(world.state)[0], expected, atol=1e-12)
    assert np.isinf(static_gap(World([Scene(robots=[RobotSpec((0.0, 0.0), (3.0, 0.0))])]).state)).all()


def test_weights_fall_linearly_from_contact_to_the_gap():
    config = PretrainConfig(near_obstacle_weight=5.0, near_obstacle_gap=0.8)
    gap = torch.tensor([-0.1, 0.0, 0.2, 0.4, 0.8, 3.0, float("inf")])
    np.testing.assert_allclose(near_obstacle_weights(gap, config).numpy(), [5.0, 5.0, 4.0, 3.0, 1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="near_obstacle_weight"):
        PretrainConfig(near_obstacle_weight=0.5)


def test_demonstrations_record_the_gap_of_every_kept_state():
    config = load_train_config(
        SMOKE, {"env.groups": [{"scenario": "random", "behavior": "orca", "count": 2}], "env.max_episode_steps": 60}
    )
    demos = collect_demonstrations(
        CrowdNavVecEnv(env_config_for(config)), LookaheadUnicycle(), config.training_groups, 300, True, 0.99, 0.01
    )
    assert demos.obstacle_gap is not None and demos.obstacle_gap.shape == demos.returns.shape
    # The random scenes have obstacles and walls: every gap is finite, and the expert stays clear of them.
    assert np.isfinite(demos.obstacle_gap).all()
    assert (demos.obstacle_gap > -0.05).mean() > 0.99
    merged = merge_demonstrations(demos, demos)
    assert merged.obstacle_gap is not None and len(merged.obstacle_gap) == 2 * len(demos.returns)


def _conflicting_demos(near_share: float) -> Demonstrations:
    """One observation repeated, labelled action 3 where the robot is 0.1 m from an obstacle (a
    ``near_share`` of the samples) and action 7 where it is in the open: the clone can satisfy only
    one side, and the weighting decides which."""
    config = load_train_config(SMOKE)
    env = CrowdNavVecEnv(env_config_for(config))
    demos = collect_demonstrations(env, LookaheadUnicycle(), config.training_groups, 40, True, 0.99, 0.01)
    count = len(demos.returns)
    first = {k: np.repeat(v[:1], count, axis=0) for k, v in demos.observations.items()}
    near = np.arange(count) < round(near_share * count)
    return replace(
        demos,
        observations=first,
        actions=np.where(near, 3, 7).astype(np.int64),
        action_costs=None,
        obstacle_gap=np.where(near, 0.1, 5.0).astype(np.float32),
    )


def _small_actor(demos: Demonstrations) -> MapNavModel:
    """A real (small) actor network over the demonstrations' observation groups."""
    obs = _batch(demos, 2)
    return MapNavModel(
        obs,
        {"actor": list(obs.keys())},
        "actor",
        28,
        network={"channels": [4, 4, 4], "feature_dim": 32, "hidden_dims": [32]},
    )


def _clone(demos: Demonstrations, settings: PretrainConfig) -> int:
    """The action a small actor, cloned from ``demos`` with ``settings``, picks in their one state."""
    torch.manual_seed(0)
    actor = _small_actor(demos)
    pretrain(actor, None, demos, settings, True, torch.device("cpu"), torch.Generator().manual_seed(0))
    actor.eval()
    with torch.no_grad():
        logits = actor.mlp(actor.get_latent(_batch(demos, 1)))[0]
    return int(logits.argmax())


def _batch(demos: Demonstrations, rows: int) -> TensorDict:
    return TensorDict({k: torch.from_numpy(v[:rows].astype(np.float32)) for k, v in demos.observations.items()}, [rows])


@pytest.mark.parametrize(("weight", "learned"), [(1.0, 7), (20.0, 3)])
def test_weighting_decides_which_label_a_conflicting_state_learns(weight, learned):
    demos = _conflicting_demos(near_share=0.25)
    settings = PretrainConfig(expert="lookahead-unicycle", epochs=20, batch_size=16, near_obstacle_weight=weight)
    assert _clone(demos, settings) == learned


def test_weighting_without_recorded_gaps_is_refused_and_named_as_a_departure():
    demos = _conflicting_demos(near_share=0.25)
    settings = PretrainConfig(expert="lookahead-unicycle", near_obstacle_weight=4.0)
    with pytest.raises(ConfigError, match=r"pretrain\.near_obstacle_weight"):
        pretrain(
            _small_actor(demos),
            None,
            replace(demos, obstacle_gap=None),
            settings,
            True,
            torch.device("cpu"),
            torch.Generator().manual_seed(0),
        )
    weighted = load_train_config(SMOKE, {"pretrain.expert": "lookahead-unicycle", "pretrain.near_obstacle_weight": 4.0})
    assert any("states near obstacles weighted up to 4x within 1 m" in d for d in training_departures(weighted))


@pytest.mark.parametrize(("weight", "learned"), [(1.0, 7), (20.0, 3)])
def test_vetoed_state_weighting_decides_which_label_a_conflicting_state_learns(weight, learned):
    """The same conflict, with the minority marked by a vetoed action in its costs (as a shielded
    ppo teacher scores them) instead of by its gap."""
    from pedsimkit.policies.shield import VETOED_COST

    demos = _conflicting_demos(near_share=0.25)
    near = demos.actions == 3
    costs = np.ones((len(demos.actions), 28), np.float32)
    costs[near, 20] = VETOED_COST  # a veto in the minority's states only
    demos = replace(demos, action_costs=costs, obstacle_gap=np.full(len(demos.actions), 5.0, np.float32))
    settings = PretrainConfig(expert="ppo", epochs=20, batch_size=16, vetoed_state_weight=weight)
    assert _clone(demos, settings) == learned
    if weight == 1.0:
        return
    with pytest.raises(ConfigError, match=r"pretrain\.vetoed_state_weight needs an expert that scores"):
        _clone(replace(demos, action_costs=None), settings)
    weighted = load_train_config(SMOKE, {"pretrain.expert": "lookahead-unicycle", "pretrain.vetoed_state_weight": 4.0})
    assert any("pretrain.vetoed_state_weight 4: states where" in d for d in training_departures(weighted))
