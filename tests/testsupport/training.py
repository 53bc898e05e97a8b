"""The smallest training config that still runs PPO end to end, for tests that train."""

from __future__ import annotations

from pathlib import Path

from tensordict import TensorDict

from pedsimkit.policies.config import TrainConfig, load_train_config
from pedsimkit.policies.rsl import MapNavModel

SMOKE_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "smoke.yaml"
"""The shipped smoke config every tiny run starts from."""


def tiny_train_config(**overrides: object) -> TrainConfig:
    """``configs/smoke.yaml`` shrunk to 4 environments of an empty scene with one static pedestrian,
    128 transitions per update in one mini-batch, a checkpoint every 2 updates and no progress bar;
    ``overrides`` (dotted keys, as ``load_train_config`` takes them) go on top."""
    settings: dict[str, object] = {
        "runner.transitions_per_update": 128,
        "runner.save_interval": 2,
        "algorithm.num_mini_batches": 1,
        "env.groups": [{"scenario": "empty", "behavior": "static", "count": 4, "scenario_params": {"pedestrians": 1}}],
        "logging.progress_bar": False,
        **overrides,
    }
    return load_train_config(SMOKE_CONFIG, settings)


def tiny_discrete_actor(obs: TensorDict) -> MapNavModel:
    """A small categorical (28 actions) map actor over every key of ``obs`` (for loss-term tests)."""
    return MapNavModel(
        obs,
        {"actor": list(obs.keys())},
        "actor",
        1,
        network={"channels": [4, 4, 4], "feature_dim": 16, "hidden_dims": [16]},
        distribution_cfg={"class_name": "pedsimkit.policies.rsl:CategoricalDistribution"},
    )


def tiny_source_checkpoint(tmp_path: Path) -> Path:
    """The checkpoint of a one-update tiny run (4 learning epochs) in ``tmp_path / "source"``,
    trained on the first call: the networks that fine-tuning tests start from."""
    from pedsimkit.policies.trainer import train  # the trainer imports torch and rsl-rl

    source = tmp_path / "source"
    if not source.exists():
        train(tiny_train_config(**{"runner.iterations": 1, "algorithm.num_learning_epochs": 4}), source)
    return source / "checkpoints" / "model_0.pt"
