"""Run under ``torchrun --nproc_per_node=2``: train a tiny config and compare the ranks' parameters.

After every PPO update each rank flattens its actor and critic parameters; the vectors are gathered
and rank 0 writes the largest difference between ranks (and each rank's environment count) to
``RUN_DIR/ddp_check.json``. Used by tests/policies/test_distributed.py.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import torch

from pedsimkit.policies.config import load_train_config
from pedsimkit.policies.trainer import train


def main() -> None:
    config_path, run_dir, iterations, resume = sys.argv[1], Path(sys.argv[2]), int(sys.argv[3]), sys.argv[4] == "1"
    config = load_train_config(config_path, {"runner.iterations": iterations, "logging.progress_bar": False})
    differences: list[float] = []
    env_counts: list[int] = []

    def compare(runner: Any, iteration: int) -> None:
        flat = torch.cat(
            [p.detach().reshape(-1) for p in [*runner.alg.actor.parameters(), *runner.alg.critic.parameters()]]
        )
        gathered = [torch.empty_like(flat) for _ in range(torch.distributed.get_world_size())]
        torch.distributed.all_gather(gathered, flat)
        differences.append(max(float((g - gathered[0]).abs().max()) for g in gathered))
        if not env_counts:
            counts = [torch.zeros(1, dtype=torch.int64) for _ in gathered]
            torch.distributed.all_gather(counts, torch.tensor([runner.env.num_envs]))
            env_counts.extend(int(c) for c in counts)

    train(config, run_dir, resume=resume, show_progress=False, on_update=compare)
    if torch.distributed.get_rank() == 0:
        report = {"max_difference_per_update": differences, "robots_per_rank": env_counts}
        (run_dir / f"ddp_check{'_resumed' if resume else ''}.json").write_text(json.dumps(report))


if __name__ == "__main__":
    main()
