"""Cost of the action shield's vetoes (pedsimkit.policies.shield) on real training observations.

Usage::

    python benchmarks/bench_shield.py               # 512 observations of configs/ppo_psd_mixed_base.yaml's mixture
    python benchmarks/bench_shield.py --batch 2048 --repeats 9

The observations come from the shipped PPO-PSD config's 16 environments driven by random actions
(seeded). Every figure is the best of ``--repeats`` rounds (the machine is shared). "every cell"
is the movers' check without the shield's reach filter: every pedestrian-map cell against every
arc sample, the rule the shield implements; the table says whether the two give the same vetoes.
``algorithm.shield_veto`` runs the check once per PPO mini-batch: 16 mini-batches of 512 samples
per update for the shipped config (4 epochs x 4 mini-batches of 2048 transitions).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from numpy.typing import NDArray

from pedsimkit.envs.rsl_vecenv import RslRlNavEnv
from pedsimkit.policies.config import load_train_config
from pedsimkit.policies.shield import SensorMapShield, shield_for_sensors
from pedsimkit.policies.trainer import env_config_for

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "ppo_psd_mixed_base.yaml"


def best_ms(fn: Callable[[], object], repeats: int) -> float:
    fn()
    best = np.inf
    for _ in range(repeats):
        started = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - started)
    return best * 1e3


def every_cell_vetoes(shield: SensorMapShield, peds: NDArray[np.float32]) -> NDArray[np.bool_]:
    """(B, A) the movers' vetoes with every occupied cell checked at every arc sample."""
    assert shield.velocity_scale is not None
    movers = (peds[:, 0] > 0.5).reshape(len(peds), -1) & ~shield._own[None, :]
    batch, cell = np.nonzero(movers)
    velocity = peds[:, 1:3].reshape(len(peds), 2, -1)[batch, :, cell] * shield.velocity_scale
    future = shield._centres[cell][:, None, :] + velocity[:, None, :] * shield._times[None, :, None]
    gap = np.linalg.norm(shield._arcs[None] - future[:, None], axis=-1).min(axis=-1)
    hit = (gap <= shield._reach) & (gap < shield._distance_now[cell][:, None] - 1e-6)
    out = np.zeros((len(peds), len(shield._arcs)), dtype=bool)
    np.logical_or.at(out, batch, hit)
    return out


def observations(batch: int, seed: int) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    config = load_train_config(CONFIG)
    env_config = env_config_for(config)
    env_config.seed = seed
    env = RslRlNavEnv(env_config, device="cpu")
    generator = torch.Generator().manual_seed(seed)
    sensor, peds = [], []
    while sum(len(s) for s in sensor) < batch:
        actions = torch.randint(0, 28, (env.num_envs, 1), generator=generator).float()
        obs, *_ = env.step(actions)
        sensor.append(obs["sensor_map"].numpy())
        peds.append(obs["ped_map"].numpy())
    return np.concatenate(sensor)[:batch], np.concatenate(peds)[:batch]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=512)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.batch < 1 or args.repeats < 1:
        parser.error("--batch and --repeats must be >= 1")
    torch.set_num_threads(1)
    sensor, peds = observations(args.batch, args.seed)
    config = load_train_config(CONFIG)
    print(f"## Shield vetoes on {args.batch} observations of {CONFIG.name}'s mixture (one thread)\n")
    print(
        "| horizon s | static ms | static + movers ms | every cell ms | same vetoes | vetoed states | ms per update |"
    )
    print("|---:|---:|---:|---:|:---:|---:|---:|")
    for horizon in (0.6, 1.0):
        shield, _ = shield_for_sensors(config.env.sensors, config.observation_groups, horizon, 0.17, 0.05, True)
        static_only, _ = shield_for_sensors(config.env.sensors, config.observation_groups, horizon, 0.17, 0.05, False)
        static_ms = best_ms(lambda: static_only.vetoed(sensor), args.repeats)  # noqa: B023
        movers_ms = best_ms(lambda: shield.vetoed(sensor, peds), args.repeats)  # noqa: B023
        full_ms = best_ms(lambda: every_cell_vetoes(shield, peds), args.repeats)  # noqa: B023
        _, moving = shield._vetoes(sensor, peds)
        same = bool((moving == every_cell_vetoes(shield, peds)).all())
        states = float(shield.vetoed(sensor, peds).any(axis=1).mean())
        per_update = movers_ms * 16 * 512 / args.batch
        print(
            f"| {horizon:g} | {static_ms:.1f} | {movers_ms:.1f} | {full_ms:.1f} | {'yes' if same else 'NO'} | "
            f"{states:.3f} | {per_update:.0f} |"
        )


if __name__ == "__main__":
    main()
