"""Data-parallel training under torchrun on the CPU (gloo): two ranks, two updates, then a resume."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml

from pedsimkit.errors import ConfigError
from pedsimkit.policies.distributed import Ranks, process_ranks, rank_device, share_of

ROOT = Path(__file__).resolve().parents[2]
CHECK_SCRIPT = Path(__file__).with_name("ddp_check.py")

TINY = {
    "name": "ddp",
    "seed": 3,
    "env": {
        "groups": [
            {"scenario": "random", "behavior": "orca", "count": 2},
            {"scenario": "circular", "behavior": "sfm", "count": 1},
        ],
        "sensors": {"sensor-map": {"laser": {"beams": 120}}, "ped-map": {}, "goal": {}},
        "max_episode_steps": 40,
    },
    "policy": {
        "variant": "psd",
        "critic": "privileged",
        "network": {"channels": [4, 8, 8], "strides": [2, 1, 1], "feature_dim": 32, "hidden_dims": [32, 32]},
        "critic_hidden_dims": [32],
    },
    "algorithm": {"learning_rate": 1e-3, "num_learning_epochs": 2, "num_mini_batches": 2},
    "runner": {"transitions_per_update": 96, "save_interval": 1, "learn_threads": 1},
    "pretrain": {
        "expert": "orca-unicycle",
        "transitions": 120,
        "epochs": 1,
        "batch_size": 32,
        "critic_only_iterations": 1,
        "validation_transitions": 60,
    },
    "logging": {"tensorboard": False, "progress_bar": False},
}


def _torchrun(config: Path, run_dir: Path, iterations: int, resume: bool) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("WORLD_SIZE", "RANK", "LOCAL_RANK")}
    env["OMP_NUM_THREADS"] = "1"
    command = [
        sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
        str(CHECK_SCRIPT), str(config), str(run_dir), str(iterations), "1" if resume else "0",
    ]  # fmt: skip
    return subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)


@pytest.mark.skipif(not torch.distributed.is_available(), reason="torch built without distributed support")
def test_two_ranks_keep_identical_parameters_and_resume(tmp_path: Path) -> None:
    config = tmp_path / "ddp.yaml"
    config.write_text(yaml.safe_dump(TINY))
    run_dir = tmp_path / "run"
    first = _torchrun(config, run_dir, 2, resume=False)
    assert first.returncode == 0, first.stderr[-3000:]
    report = json.loads((run_dir / "ddp_check.json").read_text())
    # Gradients are averaged, so both ranks take the same step: the parameters agree bit for bit.
    assert report["max_difference_per_update"] == [0.0, 0.0]
    # split: the three environments (two robots each) are dealt out as 2 + 1.
    assert sorted(report["robots_per_rank"]) == [2, 4]
    with open(run_dir / "metrics.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["iteration"] for r in rows] == ["0", "1"]  # rank 0 alone wrote the metrics
    assert (run_dir / "pretrain.csv").is_file() and (run_dir / "policy.pt").is_file()
    with open(run_dir / "pretrain.csv") as handle:  # held out: both ranks' shares, summed over the group
        assert 0.0 <= float(next(csv.DictReader(handle))["val_accuracy"]) <= 1.0

    resumed = _torchrun(config, run_dir, 3, resume=True)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    again = json.loads((run_dir / "ddp_check_resumed.json").read_text())
    assert again["max_difference_per_update"] == [0.0]  # only iteration 2 was left to run
    with open(run_dir / "metrics.csv") as handle:
        assert [r["iteration"] for r in csv.DictReader(handle)] == ["0", "1", "2"]


def test_ranks_come_from_torchrun_variables(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("WORLD_SIZE", "RANK", "LOCAL_RANK", "LOCAL_WORLD_SIZE", "MASTER_ADDR", "MASTER_PORT"):
        monkeypatch.delenv(name, raising=False)
    assert process_ranks() == Ranks(1, 0, 0, 1)
    monkeypatch.setenv("RANK", "abc")
    with pytest.raises(ConfigError, match="RANK='abc' is not an integer"):
        process_ranks()
    monkeypatch.setenv("RANK", "0")
    monkeypatch.setenv("WORLD_SIZE", "2")
    with pytest.raises(ConfigError, match="MASTER_ADDR/MASTER_PORT are not set"):
        process_ranks()
    monkeypatch.setenv("MASTER_ADDR", "127.0.0.1")
    monkeypatch.setenv("MASTER_PORT", "29500")
    monkeypatch.setenv("RANK", "2")
    with pytest.raises(ConfigError, match="RANK=2 must be in"):
        process_ranks()


def test_split_deals_environments_out_and_devices_follow_local_rank() -> None:
    two = [Ranks(2, r, r, 2) for r in range(2)]
    assert [share_of(5, r) for r in two] == [3, 2]
    assert [share_of(1, r) for r in two] == [1, 0]
    assert rank_device("cuda", two[1]) == "cuda:1"
    assert rank_device("cpu", two[1]) == "cpu"
    assert rank_device("cuda:0", Ranks(1, 0, 0, 1)) == "cuda:0"
