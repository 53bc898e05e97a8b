"""Cost of one learning step of the actor network for several conv trunks, on CPU.

    python benchmarks/bench_network.py [--batch 512] [--repeats 20] [--threads 1]

Times forward + backward + Adam step of PPO-PSD's actor (``MapNavModel`` with the shipped config's
network, 28 logits, both maps) on random inputs, for the shipped trunk (stride-2 first conv, three 2x2 pools), the
same without its last pool, and the paper's stride-1 trunk; prints milliseconds per mini-batch,
samples/s and the multiply-adds per sample. No files are written.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from tensordict import TensorDict
from torch import nn
from torch.utils.flop_counter import FlopCounterMode

from pedsimkit.policies.config import load_train_config
from pedsimkit.policies.rsl import MapNavModel

SHIPPED = Path(__file__).resolve().parents[1] / "configs" / "ppo_psd_mixed_base.yaml"

TRUNKS = {
    "stride 2, 3 pools (shipped)": {"strides": (2, 1, 1), "pools": (True, True, True)},
    "stride 2, no last pool": {"strides": (2, 1, 1), "pools": (True, True, False)},
    "stride 1, 3 pools (paper)": {"strides": (1, 1, 1), "pools": (True, True, True)},
}


def actor(trunk: dict[str, object], observations: TensorDict) -> MapNavModel:
    """PPO-PSD's actor as training builds it (28 logits over both maps and the goal), with ``trunk``
    over the shipped config's network."""
    network = {**load_train_config(SHIPPED).policy.network.model_dump(mode="json"), **trunk}
    return MapNavModel(observations, {"actor": list(observations.keys())}, "actor", 28, network=network)


def multiply_adds(model: MapNavModel, observations: TensorDict) -> int:
    """Multiply-adds of one sample through the actor (torch's FLOP counter counts two per multiply-add)."""
    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        model.mlp(model.get_latent(observations[:1]))
    return counter.get_total_flops() // 2


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=512)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    if min(args.batch, args.repeats, args.threads) < 1:
        parser.error("--batch, --repeats and --threads must be at least 1")
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    observations = TensorDict(
        {
            "sensor_map": torch.rand(args.batch, 1, 48, 48),
            "ped_map": torch.rand(args.batch, 3, 48, 48),
            "goal": torch.rand(args.batch, 3),
        },
        batch_size=[args.batch],
    )
    target = torch.randint(0, 28, (args.batch,))
    print(f"batch {args.batch}, {args.threads} torch thread(s), median of {args.repeats} steps")
    print("| trunk | weights | multiply-adds per sample | ms per step | samples/s |")
    print("|---|---|---|---|---|")
    for name, trunk in TRUNKS.items():
        model = actor(trunk, observations)
        optimizer = torch.optim.Adam(model.parameters(), lr=1e-5)
        times = []
        for repeat in range(args.repeats + 2):  # two warm-up steps
            started = time.perf_counter()
            logits = model.mlp(model.get_latent(observations))  # what PPO's and cloning's losses read
            loss = nn.functional.cross_entropy(logits, target)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            if repeat >= 2:
                times.append(time.perf_counter() - started)
        step = sorted(times)[len(times) // 2]
        weights = sum(p.numel() for p in model.parameters())
        macs = multiply_adds(model, observations)
        print(f"| {name} | {weights:,} | {macs / 1e6:.2f} M | {step * 1e3:.0f} | {args.batch / step:,.0f} |")


if __name__ == "__main__":
    main()
