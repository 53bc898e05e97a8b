"""Fixtures of the validation tests: tiny trained policies (one training iteration) and synthetic datasets."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _train(folder: Path, variant: str) -> Path:
    from pedsimkit.policies.config import load_train_config
    from pedsimkit.policies.trainer import train

    config = load_train_config(
        REPO / "configs" / "smoke.yaml",
        {
            "runner.iterations": 1,
            "runner.transitions_per_update": 64,
            "algorithm.num_learning_epochs": 1,
            "runner.save_interval": 1,
            "env.groups": [
                {"scenario": "empty", "behavior": "static", "count": 4, "scenario_params": {"pedestrians": 1}}
            ],
            "policy.variant": variant,
            "logging.progress_bar": False,
        },
    )
    train(config, folder)
    return folder / "policy.pt"


@pytest.fixture(scope="session")
def psd_policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A PPO-PSD policy file after one training iteration (reads sensor_map, ped_map, goal)."""
    return _train(tmp_path_factory.mktemp("psd"), "psd")


@pytest.fixture(scope="session")
def sd_policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A PPO-SD policy file after one training iteration (reads sensor_map and goal only)."""
    return _train(tmp_path_factory.mktemp("sd"), "sd")
