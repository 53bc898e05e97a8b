"""Wall-clock cost of a PPO update of the shipped config: one process against data-parallel ranks.

    python benchmarks/bench_data_parallel.py [--iterations 6] [--critics paper privileged]

For each critic (the paper's conv critic, the privileged MLP critic) it runs
``pedsimkit train configs/ppo_psd_mixed_base.yaml`` without pretraining for a few iterations as

- one process, one torch thread for the update;
- one process, two torch threads;
- ``torchrun --nproc_per_node=2``, one thread per rank (``runner.rank_environments: split``: the
  same 2,048 robot steps per update as one process, so the algorithm is unchanged);

and prints the mean collection and update seconds per iteration (the first iteration, which
compiles the kernels, is left out), robot steps per second, and the speed-up over the one-thread
process. Each run writes to a temporary directory.
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "configs" / "ppo_psd_mixed_base.yaml"


def run(config: dict[str, object], ranks: int, threads: int, iterations: int) -> tuple[float, float]:
    """Mean (collect s, learn s) per iteration after the first."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.yaml"
        runner = dict(config["runner"])  # type: ignore[arg-type]  # a mapping in every shipped config
        runner.update(iterations=iterations, learn_threads=threads, save_interval=iterations)
        path.write_text(yaml.safe_dump({**config, "runner": runner, "logging": {"tensorboard": False}}))
        command = ["-m", "pedsimkit.cli.main", "train", str(path), "--run-dir", f"{tmp}/run", "--quiet"]
        if ranks > 1:
            command = ["-m", "torch.distributed.run", "--standalone", f"--nproc_per_node={ranks}", *command]
        env = {**os.environ, "OMP_NUM_THREADS": "1"}
        subprocess.run([sys.executable, *command], check=True, env=env, capture_output=True, cwd=REPO)
        with open(f"{tmp}/run/metrics.csv") as handle:
            rows = list(csv.DictReader(handle))[1:]
    return (
        sum(float(r["collect_s"]) for r in rows) / len(rows),
        sum(float(r["learn_s"]) for r in rows) / len(rows),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=6)
    parser.add_argument("--critics", nargs="+", default=["paper", "privileged"], choices=["paper", "privileged"])
    args = parser.parse_args()
    shipped = yaml.safe_load(CONFIG.read_text())
    shipped.pop("pretrain", None)
    transitions = shipped["runner"]["transitions_per_update"]
    print(f"{CONFIG.name} without pretraining, {transitions} robot steps per update, {args.iterations} iterations")
    header = f"{'critic':>10} {'set-up':>22} {'collect s/it':>13} {'learn s/it':>11} {'robot-steps/s':>14}"
    header += f" {'speed-up':>9}"
    print(header)
    for critic in args.critics:
        config = {**shipped, "policy": {**shipped["policy"], "critic": critic}}
        base = None
        for label, ranks, threads in (
            ("1 process, 1 thread", 1, 1),
            ("1 process, 2 threads", 1, 2),
            ("2 ranks, 1 thread each", 2, 1),
        ):
            collect, learn = run(config, ranks, threads, args.iterations)
            rate = transitions / (collect + learn)
            base = base or rate
            print(f"{critic:>10} {label:>22} {collect:>13.2f} {learn:>11.2f} {rate:>14,.0f} {rate / base:>8.2f}x")


if __name__ == "__main__":
    main()
