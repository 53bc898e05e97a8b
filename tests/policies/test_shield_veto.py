"""``algorithm.shield_veto``: PPO's loss also penalises the probability of the actions the action
shield vetoes, checked on each mini-batch's own maps."""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from testsupport.training import tiny_discrete_actor, tiny_source_checkpoint, tiny_train_config

from pedsimkit.errors import ConfigError
from pedsimkit.policies.config import TrainConfig, training_departures
from pedsimkit.policies.rsl import ShieldVeto
from pedsimkit.policies.shield import SensorMapShield
from pedsimkit.policies.trainer import train
from pedsimkit.sensors.maps import MapGeometry, rasterize_pedestrian_map, rasterize_sensor_map

RADIUS = 0.17


def tiny(**extra: object) -> TrainConfig:
    return tiny_train_config(**{"algorithm.num_learning_epochs": 4, **extra})


def _observations() -> TensorDict:
    """Four states: a wall 0.5 m ahead, nothing, a wall to the left, a pedestrian crossing ahead."""
    geometry = MapGeometry()
    walls = [
        [(0.5, y) for y in np.linspace(-1.0, 1.0, 41)],
        [(0.0, 0.0)],
        [(x, 0.45) for x in np.linspace(-1.0, 1.0, 41)],
        [(0.0, 0.0)],
    ]
    sensor = np.concatenate(
        [rasterize_sensor_map(np.array([w]), np.array([[len(w) > 1] * len(w)]), geometry, RADIUS) for w in walls]
    )
    peds = np.concatenate(
        [
            rasterize_pedestrian_map(np.array([[p]]), np.array([[v]]), np.array([[shown]]), geometry)
            for p, v, shown in [((2.5, 2.5), (0, 0), False)] * 3 + [((0.6, 0.5), (0.0, -0.5), True)]
        ]
    )
    goal = torch.tensor([[3.0, 0.0, 0.0]] * 4)
    return TensorDict(
        {"sensor_map": torch.from_numpy(sensor).float(), "ped_map": torch.from_numpy(peds).float(), "goal": goal}, [4]
    )


def _shield() -> SensorMapShield:
    return SensorMapShield(MapGeometry(), horizon=1.0, radius=RADIUS, margin=0.05, velocity_scale=0.5)


def test_the_term_is_minus_log_of_the_allowed_probability_and_moves_mass_off_vetoed_actions():
    obs = _observations()
    torch.manual_seed(0)
    actor = tiny_discrete_actor(obs)
    veto = ShieldVeto(None, _shield(), coef=1.0, mirror=False)
    vetoed = veto.vetoed(obs)
    assert vetoed.shape == (4, 28)
    assert vetoed[0].any() and not vetoed[1].any() and vetoed[2].any() and vetoed[3].any()
    actor(obs, stochastic_output=True)
    loss = veto.compute_loss(actor, SimpleNamespace(observations=obs), 4)
    with torch.no_grad():
        probs = torch.softmax(actor.mlp(actor.get_latent(obs)), dim=-1)
    expected = -torch.log((probs * ~vetoed).sum(-1)).mean()  # the free state adds log 1 = 0
    assert loss.item() > 0.01 and loss.item() == pytest.approx(expected.item(), rel=1e-5)

    def vetoed_mass() -> torch.Tensor:
        with torch.no_grad():
            return (torch.softmax(actor.mlp(actor.get_latent(obs)), dim=-1) * vetoed).sum(-1)

    before = vetoed_mass()
    optimizer = torch.optim.Adam(actor.parameters(), lr=1e-2)
    for _ in range(30):
        actor(obs, stochastic_output=True)
        optimizer.zero_grad()
        veto.compute_loss(actor, SimpleNamespace(observations=obs), 4).backward()
        optimizer.step()
    after = vetoed_mass()
    assert (after[[0, 2, 3]] < 0.3 * before[[0, 2, 3]]).all(), (before, after)


def _vetoed_mass_after_ppo(tmp_path: Path, name: str, coef: float | None) -> float:
    """Mass the actor puts on vetoed actions over its run's first rollout, after 5 fast updates
    from a source run's actor (every run sees the same first rollout: same seed, same start)."""
    checkpoint = tiny_source_checkpoint(tmp_path)
    kept: dict[str, object] = {}

    def watch(runner, iteration):
        if iteration == 0:
            storage = runner.alg.storage.observations.flatten(0, 1)
            kept["obs"] = storage.clone()
        kept["actor"] = runner.alg.actor

    settings: dict[str, object] = {
        "runner.iterations": 6,
        "runner.init_from": str(checkpoint),
        "pretrain.critic_only_iterations": 1,
        "algorithm.learning_rate": 3e-3,
        "env.groups": [{"scenario": "empty", "behavior": "static", "count": 4, "scenario_params": {"pedestrians": 20}}],
    }
    if coef is not None:
        settings["algorithm.shield_veto"] = {"coef": coef, "horizon": 1.0}
    train(tiny(**settings), tmp_path / name, on_update=watch)
    obs, actor = kept["obs"], kept["actor"]
    shield = ShieldVeto(None, SensorMapShield(MapGeometry(), 1.0, RADIUS, 0.05, velocity_scale=0.5), 1.0, False)
    vetoed = shield.vetoed(obs)  # type: ignore[arg-type]
    assert vetoed.any(dim=1).float().mean() > 0.05  # the rollout has states to learn from
    with torch.no_grad():
        probs = torch.softmax(actor.mlp(actor.get_latent(obs)), dim=-1)  # type: ignore[attr-defined]
    return float((probs * vetoed).sum(-1).mean())


def test_ppo_with_the_veto_puts_less_probability_on_vetoed_actions(tmp_path):
    free, vetoed = _vetoed_mass_after_ppo(tmp_path, "free", None), _vetoed_mass_after_ppo(tmp_path, "veto", 5.0)
    assert vetoed < 0.5 * free, (free, vetoed)


def test_the_veto_needs_a_discrete_actor_no_anchor_and_a_usable_pedestrian_map():
    continuous = {"policy.variant": "psc", "env.action": "continuous"}
    with pytest.raises(ConfigError, match=re.escape("algorithm.shield_veto: the shield vetoes among the 28 discrete")):
        tiny(**continuous, **{"algorithm.shield_veto": {}})
    with pytest.raises(ConfigError, match=re.escape("share rsl-rl's one extra-loss hook")):
        tiny(**{"pretrain.expert": "lookahead-unicycle", "algorithm.clone_kl": 0.1, "algorithm.shield_veto": {}})
    sensor_only = {"policy.variant": "sd"}
    with pytest.raises(ConfigError, match=re.escape("shield_veto.movers: needs the variant to read a ped-map")):
        tiny(**sensor_only, **{"algorithm.shield_veto": {}})
    checked_as_is = tiny(**sensor_only, **{"algorithm.shield_veto": {"movers": False}})
    assert checked_as_is.algorithm.shield_veto is not None
    departures = training_departures(tiny(**{"algorithm.shield_veto": {"coef": 2}}))
    assert "algorithm.shield_veto 2: PPO's loss penalises the probability of the actions a 0.6 s action shield" in (
        " ".join(departures)
    )
