"""Training killed with SIGKILL at a random moment resumes from its last complete checkpoint."""

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import yaml

from pedsimkit.policies.trainer import CHECKPOINT_PATTERN, latest_checkpoint

REPO = Path(__file__).resolve().parents[2]


def write_config(tmp_path: Path, iterations: int) -> Path:
    config = yaml.safe_load((REPO / "configs" / "smoke.yaml").read_text())
    config["runner"].update({"iterations": iterations, "save_interval": 2, "transitions_per_update": 128})
    config["algorithm"].update({"num_learning_epochs": 1, "num_mini_batches": 1})
    config["env"]["groups"][0]["count"] = 4
    config["logging"] = {"progress_bar": False, "tensorboard": False}
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def train_cmd(config: Path, run: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "pedsimkit.cli.main", "train", str(config), "--run-dir", str(run), "--quiet", *extra]


def completed_iterations(run: Path) -> int:
    metrics = run / "metrics.csv"
    return max(0, len(metrics.read_text().splitlines()) - 1) if metrics.exists() else 0


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow)])
def test_sigkill_then_resume(tmp_path, seed):
    rng = random.Random(seed)
    config = write_config(tmp_path, iterations=12)
    run = tmp_path / "run"
    proc = subprocess.Popen(train_cmd(config, run), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    # Kill at a random moment after a random number of completed iterations, always at least three
    # iterations before the end, so the SIGKILL lands in a running training and never after it.
    kill_after = rng.randint(2, 8)
    deadline = time.time() + 240
    while completed_iterations(run) < kill_after and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(rng.uniform(0.0, 0.3))
    assert proc.poll() is None, f"training ended before the kill: {proc.stderr.read() if proc.stderr else ''}"
    done_before_kill = completed_iterations(run)
    assert kill_after <= done_before_kill < 12
    os.kill(proc.pid, signal.SIGKILL)
    assert proc.wait() == -signal.SIGKILL  # it was killed, not finished
    checkpoints = run / "checkpoints"
    last = latest_checkpoint(checkpoints)
    assert last is not None
    saved = torch.load(last, weights_only=True)  # complete and loadable: never a torn file
    kept_iteration = int(saved["iter"])
    # At most one save interval (2 iterations) of work is lost.
    assert done_before_kill - (kept_iteration + 1) <= 2
    for path in checkpoints.iterdir():
        assert CHECKPOINT_PATTERN.match(path.name) or path.name.endswith(".tmp")
    result = subprocess.run(train_cmd(config, run, "--resume"), capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    assert latest_checkpoint(checkpoints).name == "model_11.pt"
    assert torch.load(checkpoints / "model_11.pt", weights_only=True)["iter"] == 11
    assert (run / "policy.pt").is_file()
