"""The smallest training config that still runs PPO end to end, for tests that train."""

from __future__ import annotations

from pathlib import Path

from pedsimkit.policies.config import TrainConfig, load_train_config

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
