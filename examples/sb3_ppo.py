"""Train Stable-Baselines3's PPO on pedsimkit's batched env, with the paper's network trunk.

    pip install -e ".[rl]"
    python examples/sb3_ppo.py --timesteps 20000 --num-envs 16 --out runs/sb3_smoke
    python examples/sb3_ppo.py --scenario random --behavior sfm --timesteps 2000000 --paper-net

The default scene is configs/smoke.yaml's (an empty room, the goal 1-2 m away); ``--scenario`` and
``--behavior`` pick another. The policy is SB3's ``MultiInputPolicy`` with
:class:`pedsimkit.envs.sb3.PaperTrunkExtractor` (the conv trunk of Fig. 2; ``--paper-net`` uses the
paper's full sizes, the default a small trunk that trains in seconds on a CPU). Rewards are
normalised by ``VecNormalize`` (the paper's rewards reach +-500); observations are not. The script
prints the deterministic policy's mean return on 16 held-out episodes before and after training and
saves the model (``model.zip``) and the normaliser (``vecnormalize.pkl``) under ``--out``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from pedsimkit.envs.sb3 import PaperTrunkExtractor, evaluate_returns, make_sb3_vec_env

SMOKE_SCENE = {
    "scenario": "empty",
    "behavior": "static",
    "scenario_params": {"goal_distance": [1.0, 2.0], "heading_noise": 3.14159},
    "sensors": {"sensor-map": {"laser": {"beams": 240}}, "ped-map": {}, "goal": {}},
    "max_episode_steps": 100,
}
SMALL_TRUNK = {"channels": [8, 16, 16], "strides": [2, 1, 1], "feature_dim": 64}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=20_000, help="environment steps over all sub-environments")
    parser.add_argument("--num-envs", type=int, default=16)
    parser.add_argument("--scenario", default=None, help="a generated scenario or file (default: the smoke scene)")
    parser.add_argument("--behavior", default="orca", help="pedestrian strategy with --scenario")
    parser.add_argument("--paper-net", action="store_true", help="the paper's sizes: 16/32/32 channels, FC 512 x 3")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("runs/sb3_ppo"))
    args = parser.parse_args()

    torch.set_num_threads(1)  # small networks: threads cost more than they bring on a shared CPU
    scene = dict(SMOKE_SCENE) if args.scenario is None else {"scenario": args.scenario, "behavior": args.behavior}
    venv = VecNormalize(VecMonitor(make_sb3_vec_env(args.num_envs, **scene)), norm_obs=False, norm_reward=True)
    venv.seed(args.seed)
    network = {} if args.paper_net else SMALL_TRUNK
    hidden = [512, 512] if args.paper_net else [64, 64]
    model = PPO(
        "MultiInputPolicy",
        venv,
        n_steps=32,  # the settings of tests/envs/test_sb3.py, which raise the return in two updates
        batch_size=128,
        n_epochs=4,
        learning_rate=3e-4,
        seed=args.seed,
        policy_kwargs={
            "features_extractor_class": PaperTrunkExtractor,
            "features_extractor_kwargs": {"network": network},
            "net_arch": hidden,
        },
        verbose=1,
    )
    before = evaluate_returns(model, num_episodes=16, seed=10_000, **scene).mean()
    start = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    seconds = time.perf_counter() - start
    after = evaluate_returns(model, num_episodes=16, seed=10_000, **scene).mean()
    args.out.mkdir(parents=True, exist_ok=True)
    model.save(args.out / "model.zip")
    venv.save(str(args.out / "vecnormalize.pkl"))
    print(f"mean return on 16 held-out episodes: {before:.1f} before, {after:.1f} after")
    print(f"{args.timesteps} steps in {seconds:.0f} s ({args.timesteps / seconds:.0f} steps/s incl. updates)")
    print(f"saved {args.out / 'model.zip'}")


if __name__ == "__main__":
    main()
