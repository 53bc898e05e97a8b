"""``algorithm.clone_kl``: a KL term that keeps PPO near the actor it started from, carried by
checkpoints so that a resumed run keeps the same anchor."""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch
from tensordict import TensorDict
from testsupport.training import tiny_discrete_actor, tiny_source_checkpoint, tiny_train_config

from pedsimkit.errors import ConfigError
from pedsimkit.policies.config import TrainConfig, training_departures
from pedsimkit.policies.rsl import CloneAnchor
from pedsimkit.policies.trainer import train


def tiny(**extra: object) -> TrainConfig:
    return tiny_train_config(**{"algorithm.num_learning_epochs": 4, **extra})


def _observations(rows: int = 6) -> TensorDict:
    """Random observations shaped like the smoke config's: a 48 x 48 sensor map, a 3-channel
    pedestrian map and the goal vector."""
    generator = torch.Generator().manual_seed(0)
    return TensorDict(
        {
            "sensor_map": torch.rand(rows, 1, 48, 48, generator=generator),
            "ped_map": torch.rand(rows, 3, 48, 48, generator=generator),
            "goal": torch.rand(rows, 3, generator=generator),
        },
        [rows],
    )


def test_the_anchor_is_the_kl_from_the_start_and_trains_only_the_actor():
    obs = _observations()
    torch.manual_seed(0)
    actor = tiny_discrete_actor(obs)
    anchor = CloneAnchor(None, actor, coef=1.0, mirror=False)
    batch = SimpleNamespace(observations=obs)
    actor(obs, stochastic_output=True)
    assert anchor.compute_loss(actor, batch, len(obs)).item() == pytest.approx(0.0, abs=1e-7)
    start = CloneAnchor(None, actor, coef=1.0, mirror=False).reference  # a frozen copy
    with torch.no_grad():
        for parameter in actor.mlp.parameters():
            parameter.add_(0.5 * torch.randn_like(parameter))
    actor(obs, stochastic_output=True)
    loss = anchor.compute_loss(actor, batch, len(obs))
    now = torch.log_softmax(actor.mlp(actor.get_latent(obs)), dim=-1)
    then = torch.log_softmax(start.mlp(start.get_latent(obs)), dim=-1)
    expected = (now.exp() * (now - then)).sum(-1).mean()
    assert loss.item() > 0.01 and loss.item() == pytest.approx(expected.item(), rel=1e-5)
    loss.backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in actor.parameters())
    assert all(p.grad is None for p in anchor.reference.parameters())  # the anchor stays frozen


def _drift(tmp_path: Path, name: str, clone_kl: float) -> float:
    """KL (nats) of the actor after 4 fast PPO updates from a source run's actor, against that actor."""
    checkpoint = tiny_source_checkpoint(tmp_path)
    kept: dict[str, object] = {}

    def watch(runner, iteration):
        # Iteration 0 is critic-only: the actor is still the one the run started from.
        if iteration == 0:
            kept["start"] = CloneAnchor(None, runner.alg.actor, coef=1.0, mirror=False).reference
            kept["obs"] = runner.env.get_observations()
        kept["now"] = runner.alg.actor

    config = tiny(
        **{
            "runner.iterations": 5,
            "runner.init_from": str(checkpoint),
            "pretrain.critic_only_iterations": 1,
            "algorithm.learning_rate": 3e-3,
            "algorithm.clone_kl": clone_kl,
        }
    )
    train(config, tmp_path / name, on_update=watch)
    start, now, obs = kept["start"], kept["now"], kept["obs"]
    with torch.no_grad():
        log_now = torch.log_softmax(now.mlp(now.get_latent(obs)), dim=-1)  # type: ignore[attr-defined]
        log_start = torch.log_softmax(start.mlp(start.get_latent(obs)), dim=-1)  # type: ignore[attr-defined]
    return float((log_now.exp() * (log_now - log_start)).sum(-1).mean())


def test_ppo_with_the_anchor_stays_nearer_its_start(tmp_path):
    free, anchored = _drift(tmp_path, "free", 0.0), _drift(tmp_path, "anchored", 5.0)
    assert anchored < 0.5 * free


def test_a_resumed_run_keeps_its_anchor(tmp_path):
    checkpoint = tiny_source_checkpoint(tmp_path)
    settings = {
        "runner.init_from": str(checkpoint),
        "pretrain.critic_only_iterations": 0,
        "algorithm.clone_kl": 1.0,
    }
    run = tmp_path / "run"
    train(tiny(**settings, **{"runner.iterations": 3}), run)
    first = torch.load(run / "checkpoints" / "model_2.pt", weights_only=True)
    started = torch.load(checkpoint, weights_only=True)["actor_state_dict"]
    anchor = first["clone_anchor_state_dict"]
    # The anchor is the actor the run started from (its weights; the normaliser's statistics are
    # copied once the start is loaded), not the actor PPO has moved since.
    weights = [k for k in started if "normalizer" not in k]
    assert all(torch.equal(anchor[k], started[k]) for k in weights)
    assert any(not torch.equal(first["actor_state_dict"][k], started[k]) for k in weights)
    train(tiny(**settings, **{"runner.iterations": 5}), run, resume=True)
    last = torch.load(run / "checkpoints" / "model_4.pt", weights_only=True)
    assert all(torch.equal(last["clone_anchor_state_dict"][k], anchor[k]) for k in anchor)


def test_the_anchor_needs_a_start_and_a_discrete_actor_and_is_a_departure():
    with pytest.raises(ConfigError, match=re.escape("algorithm.clone_kl keeps PPO near the actor it starts from")):
        tiny(**{"algorithm.clone_kl": 0.1})
    continuous = {"policy.variant": "psc", "env.action": "continuous", "pretrain.expert": "orca-unicycle"}
    with pytest.raises(ConfigError, match=re.escape("algorithm.clone_kl is for the discrete variants")):
        tiny(**continuous, **{"algorithm.clone_kl": 0.1})
    anchored = tiny(**{"pretrain.expert": "lookahead-unicycle", "algorithm.clone_kl": 0.1})
    assert "algorithm.clone_kl 0.1: PPO's loss holds KL to the actor it started from" in training_departures(anchored)
