"""Does the conv trunk's resolution limit the clone near obstacles? The same demonstrations, cloned
by several trunks, scored on the same held-out states.

The shipped network's stride-2 first conv and three 2x2 pools leave 3 x 3 output cells of 2 m
each; the paper's stride 1 leaves 6 x 6 of 1 m (4x the convolution cost), and a stride-2 first conv
without the last pool also leaves 6 x 6 (1.12x the time per learning step). This script collects ``--transitions``
expert-labelled steps of a training config's scenes once (with the config's cloning settings:
soft labels, mirroring, near-obstacle weights), plus ``--held-out`` steps on scenes of their own,
then clones each trunk for ``--epochs`` epochs (initial weights from ``--init-seed``, default the
config's seed; mini-batch order from ``--shuffle-seed``) and prints, per trunk,
the held-out accuracy and regret (s: the expert's cost of the clone's action minus that of its own)
overall and by the gap between the robot's disc and the nearest obstacle or wall, and the seconds
the cloning took on one torch thread.

    python docs/experiments/clone_architecture.py docs/experiments/configs/l_obstacle_weight_scene_reset.yaml \
        --transitions 50000 --held-out 12000 --epochs 10 --shuffle-seed 0
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from pedsimkit.errors import ConfigError
from pedsimkit.policies.config import load_train_config
from pedsimkit.policies.distributed import process_ranks
from pedsimkit.policies.pretrain import _batch, _head, pretrain
from pedsimkit.policies.trainer import (
    VALIDATION_SEED_OFFSET,
    _build_runner,
    _expert_policy,
    _labelled_demonstrations,
    env_config_for,
)

TRUNKS: dict[str, dict[str, object]] = {
    "stride 2, 3 pools (shipped, 3x3 cells of 2 m)": {"strides": [2, 1, 1], "pools": [True, True, True]},
    "stride 2, no last pool (6x6 of 1 m)": {"strides": [2, 1, 1], "pools": [True, True, False]},
    "stride 1, 3 pools (paper, 6x6 of 1 m)": {"strides": [1, 1, 1], "pools": [True, True, True]},
}
GAP_BANDS = ((-np.inf, 0.3), (0.3, 1.0), (1.0, np.inf))  # m, as in clone_fit.py


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", help="a discrete training config whose pretrain.expert scores actions")
    parser.add_argument("--transitions", type=int, default=60_000, help="expert-driven steps to clone from")
    parser.add_argument("--held-out", type=int, default=15_000, help="expert-driven steps to score on")
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument(
        "--init-seed", type=int, default=None, help="the clones' initial weights (default: config's seed)"
    )
    parser.add_argument("--shuffle-seed", type=int, default=0, help="the order of the clones' mini-batches")
    parser.add_argument("--trunks", nargs="*", type=int, help="indices into the trunk list (default: all)")
    args = parser.parse_args()
    if min(args.transitions, args.held_out, args.epochs) < 1:
        parser.error("--transitions, --held-out and --epochs must be at least 1")
    if args.trunks and not all(0 <= i < len(TRUNKS) for i in args.trunks):
        parser.error(f"--trunks: indices 0 to {len(TRUNKS) - 1}")

    torch.set_num_threads(1)
    try:
        config = load_train_config(args.config)
        expert = _expert_policy(config)
    except ConfigError as exc:
        parser.error(str(exc))
    if expert is None or config.policy.variant not in ("psd", "sd"):
        parser.error(f"{args.config}: needs a discrete variant and pretrain.expert")
    env_config = env_config_for(config)
    demo_config = env_config.model_copy(deep=True)
    demo_config.seed = env_config.seed + config.pretrain.seed_offset
    held_out_config = demo_config.model_copy(deep=True)
    held_out_config.seed = demo_config.seed + VALIDATION_SEED_OFFSET
    started = time.time()
    demos = _labelled_demonstrations(config, demo_config, expert, args.transitions, progress="expert drives")
    held_out = _labelled_demonstrations(config, held_out_config, expert, args.held_out, progress="held out")
    assert held_out.action_costs is not None and held_out.obstacle_gap is not None
    print(f"{len(demos.returns)} demonstrations, {len(held_out.returns)} held out, {time.time() - started:.0f} s")
    costs = torch.from_numpy(held_out.action_costs)
    best = costs.argmin(dim=-1)
    gap = held_out.obstacle_gap

    init_seed = config.seed if args.init_seed is None else args.init_seed
    print(f"\n{args.config}: {args.epochs} epochs, initial weights seed {init_seed}, shuffle seed {args.shuffle_seed}")
    header = "| trunk | weights | clone s | accuracy | mean regret s | within 2 s |"
    header += "".join(f" gap {lo:g}-{hi:g} m: acc, regret |" for lo, hi in GAP_BANDS)
    print(header + "\n" + "|---" * (6 + len(GAP_BANDS)) + "|")
    names = list(TRUNKS)
    for index in args.trunks if args.trunks else range(len(names)):
        name = names[index]
        network = {**config.policy.network.model_dump(mode="json"), **TRUNKS[name]}
        # The runner seeds torch with the config's seed before it builds the networks.
        overrides = {"policy.network": network, "logging.tensorboard": False, "seed": init_seed}
        variant = load_train_config(args.config, overrides)
        with tempfile.TemporaryDirectory() as tmp:
            runner, _ = _build_runner(variant, process_ranks(), "cpu", Path(tmp), variant.model_dump(mode="json"))
            actor = runner.alg.actor
            generator = torch.Generator().manual_seed(args.shuffle_seed)
            result = pretrain(
                actor, None, demos, variant.pretrain, True, torch.device("cpu"), generator, epochs=args.epochs
            )
        actor.eval()
        chosen = []
        with torch.inference_mode():
            for rows in np.array_split(np.arange(len(held_out.returns)), 16):
                chosen.append(_head(actor, _batch(held_out.observations, rows, torch.device("cpu"))).argmax(-1))
        picked = torch.cat(chosen)
        regret = (costs.gather(1, picked[:, None])[:, 0] - costs.min(dim=-1).values).numpy()
        agree = (picked == best).numpy()
        weights = sum(p.numel() for p in actor.parameters())
        line = f"| {name} | {weights:,} | {result.seconds:.0f} | {agree.mean():.3f} | {regret.mean():.2f} |"
        line += f" {(regret <= 2.0).mean():.3f} |"
        for low, high in GAP_BANDS:
            band = (gap >= low) & (gap < high)
            line += f" {agree[band].mean():.3f}, {regret[band].mean():.2f} ({band.sum()}) |"
        print(line, flush=True)


if __name__ == "__main__":
    main()
