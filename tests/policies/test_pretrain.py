"""Demonstration pretraining (behaviour cloning before PPO) and the unicycle ORCA expert."""

import csv
import re
from pathlib import Path

import numpy as np
import pytest
import torch

from pedsimkit.envs.actions import DISCRETE_ACTIONS, nearest_discrete_action
from pedsimkit.errors import ConfigError
from pedsimkit.eval import evaluate, summarize
from pedsimkit.eval.runner import EVAL_SCENARIOS
from pedsimkit.policies.config import load_train_config
from pedsimkit.policies.trainer import latest_checkpoint, train

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "configs" / "smoke.yaml"


def test_nearest_discrete_action():
    np.testing.assert_array_equal(nearest_discrete_action(DISCRETE_ACTIONS), np.arange(28))
    picked = nearest_discrete_action(np.array([[0.55, 0.1], [0.05, -2.0], [0.31, 0.44]]))
    np.testing.assert_allclose(DISCRETE_ACTIONS[picked], [[0.6, 0.0], [0.0, -0.9], [0.4, 0.3]])


def test_orca_unicycle_reaches_goals_among_pedestrians():
    from pedsimkit.core.plugins import get_registry

    expert = get_registry().policy("orca-unicycle")
    assert expert.kinematics == "unicycle"
    summary = summarize(evaluate(expert, EVAL_SCENARIOS["circular-sfm"], episodes=40, seed=3))
    # Measured over 200 episodes: 1.00 on circular-sfm (0.85-0.93 on the other three scenarios).
    assert summary.mean("success_rate") >= 0.8


def test_cloning_the_straight_expert_with_dagger_beats_the_untrained_policy(tmp_path, evaluate_on_training_scene):
    overrides = {
        "runner.iterations": 1,
        "logging.progress_bar": False,
        "pretrain.expert": "straight",
        "pretrain.transitions": 4000,
        "pretrain.epochs": 20,
        "pretrain.batch_size": 128,
        "pretrain.learning_rate": 3e-3,
        "pretrain.critic_only_iterations": 1,
        "pretrain.dagger_rounds": 1,
        "pretrain.dagger_transitions": 1000,
        "pretrain.dagger_epochs": 4,
    }
    config = load_train_config(SMOKE, overrides)
    run = tmp_path / "run"
    train(config, run)
    with open(run / "pretrain.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 20 + 4 and {r["round"] for r in rows} == {"0", "1"}
    first, last = rows[0], rows[19]
    assert float(last["actor_loss"]) < float(first["actor_loss"])
    assert float(last["accuracy"]) > float(first["accuracy"]) + 0.1
    # Untrained: about 0.03 on these episodes (test_training); cloned from 4,000 expert steps: more.
    assert evaluate_on_training_scene(config, run / "pretrained.pt")[0] >= 0.25
    # The critic-only first iteration leaves the cloned actor's weights as they were (its goal
    # normaliser keeps counting) and moves the critic.
    cloned = torch.load(run / "pretrained.pt", weights_only=True)
    after = torch.load(run / "checkpoints" / "model_0.pt", weights_only=True)
    weights = [k for k in cloned["actor_state_dict"] if "normalizer" not in k]
    assert weights and all(torch.equal(cloned["actor_state_dict"][k], after["actor_state_dict"][k]) for k in weights)
    assert not all(torch.equal(v, after["critic_state_dict"][k]) for k, v in cloned["critic_state_dict"].items())


def test_a_holonomic_expert_is_refused(tmp_path):
    config = load_train_config(
        SMOKE, {"runner.iterations": 1, "logging.progress_bar": False, "pretrain.expert": "orca"}
    )
    with pytest.raises(ConfigError, match=r"pretrain\.expert .orca. is holonomic; it must be a unicycle policy"):
        train(config, tmp_path / "run")


@pytest.mark.parametrize(
    ("pretrain", "message"),
    [
        ({"expert": "nosuch"}, "pretrain.expert: unknown policy 'nosuch'"),
        ({"expert": "straight", "expert_params": {"bogus": 1}}, "pretrain.expert: policy 'straight'"),
    ],
)
def test_a_bad_expert_fails_before_the_run_directory_exists(tmp_path, pretrain, message):
    overrides = {"runner.iterations": 1, "logging.progress_bar": False}
    overrides.update({f"pretrain.{k}": v for k, v in pretrain.items()})
    config = load_train_config(SMOKE, overrides)
    with pytest.raises(ConfigError, match=re.escape(message)):
        train(config, tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_continuous_variant_clones_the_expert_commands(tmp_path):
    overrides = {
        "runner.iterations": 1,
        "runner.transitions_per_update": 128,
        "algorithm.num_learning_epochs": 1,
        "logging.progress_bar": False,
        "policy.variant": "psc",
        "env.action": "continuous",
        "pretrain.expert": "straight",
        "pretrain.transitions": 600,
        "pretrain.epochs": 3,
        "pretrain.dagger_rounds": 1,
        "pretrain.dagger_transitions": 200,
        "pretrain.dagger_epochs": 1,
    }
    run = tmp_path / "run"
    train(load_train_config(SMOKE, overrides), run)
    with open(run / "pretrain.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["round"] for r in rows] == ["0", "0", "0", "1"]
    losses = [float(r["actor_loss"]) for r in rows]
    assert all(np.isfinite(losses)) and losses[2] < losses[0]  # squared error of the mean command falls
    assert all(r["accuracy"] == "nan" for r in rows)  # no accuracy for a continuous head, not 0
    assert (run / "pretrained.pt").is_file() and (run / "policy.pt").is_file()


RESUMABLE = {
    "runner.iterations": 2,
    "runner.save_interval": 1,
    "runner.transitions_per_update": 128,
    "algorithm.num_learning_epochs": 1,
    "logging.progress_bar": False,
    "logging.tensorboard": False,
    "pretrain.expert": "straight",
    "pretrain.transitions": 600,
    "pretrain.epochs": 2,
    "pretrain.batch_size": 128,
    "pretrain.dagger_rounds": 2,
    "pretrain.dagger_transitions": 300,
    "pretrain.dagger_epochs": 2,
    "pretrain.critic_only_iterations": 1,
}


def _networks(path: Path) -> dict[str, torch.Tensor]:
    saved = torch.load(path, weights_only=True)
    return {f"{net}.{k}": v for net in ("actor_state_dict", "critic_state_dict") for k, v in saved[net].items()}


def _assert_same_networks(first: Path, second: Path) -> None:
    a, b = _networks(first), _networks(second)
    assert a.keys() == b.keys()
    different = [k for k in a if not torch.equal(a[k], b[k])]
    assert not different, f"{first.name} differs from the uninterrupted run in {different[:3]}"


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("uninterrupted") / "run"
    train(load_train_config(SMOKE, RESUMABLE), run)
    return run


@pytest.mark.parametrize("interrupted_call", [2, 3])  # in DAgger round 1, in round 2 (the last)
def test_an_interrupted_pretraining_resumes_to_the_same_networks(
    tmp_path, monkeypatch, uninterrupted, interrupted_call
):
    import pedsimkit.policies.trainer as trainer

    calls = []
    real_pretrain = trainer.pretrain

    def interrupted(*args, **kwargs):
        calls.append(1)
        if len(calls) == interrupted_call:
            raise KeyboardInterrupt  # Ctrl-C in the middle of this phase's cloning
        return real_pretrain(*args, **kwargs)

    config = load_train_config(SMOKE, RESUMABLE)
    run = tmp_path / "run"
    monkeypatch.setattr(trainer, "pretrain", interrupted)
    with pytest.raises(KeyboardInterrupt):
        train(config, run)
    monkeypatch.setattr(trainer, "pretrain", real_pretrain)
    saved = torch.load(run / trainer.PRETRAIN_STATE, weights_only=True)
    assert len(saved["phase_actors"]) == interrupted_call - 1  # the phases finished before the interrupt
    assert not (run / "pretrained.pt").exists() and latest_checkpoint(run / "checkpoints") is None
    with pytest.raises(ConfigError, match=re.escape("holds a pretraining (pretrain_state.pt); pass --resume")):
        train(config, run)
    train(config, run, resume=True)
    assert not (run / trainer.PRETRAIN_STATE).exists()
    assert (run / "pretrain.csv").read_text() == (uninterrupted / "pretrain.csv").read_text()
    _assert_same_networks(run / "pretrained.pt", uninterrupted / "pretrained.pt")
    _assert_same_networks(run / "checkpoints" / "model_1.pt", uninterrupted / "checkpoints" / "model_1.pt")


def test_a_run_interrupted_after_its_pretraining_resumes_from_pretrained_pt(tmp_path, monkeypatch, uninterrupted):
    from pedsimkit.policies.rsl import NavRunner

    def interrupted(self, *args, **kwargs):
        raise KeyboardInterrupt  # before the first PPO update

    config = load_train_config(SMOKE, RESUMABLE)
    run = tmp_path / "run"
    with monkeypatch.context() as patch:
        patch.setattr(NavRunner, "learn_with_progress", interrupted)
        with pytest.raises(KeyboardInterrupt):
            train(config, run)
    assert (run / "pretrained.pt").is_file() and latest_checkpoint(run / "checkpoints") is None
    train(config, run, resume=True)
    _assert_same_networks(run / "checkpoints" / "model_1.pt", uninterrupted / "checkpoints" / "model_1.pt")
