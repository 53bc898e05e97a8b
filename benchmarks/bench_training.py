"""CPU training throughput of PPO-PSD: environment steps/s while collecting, learning s per iteration.

    python benchmarks/bench_training.py [--envs 16 64 256] [--iterations 2]

Uses configs/ppo_psd_mixed_base.yaml (the paper's four groups, 2 robots per environment) with the
environment count scaled; one PPO update sees runner.transitions_per_update (2048) robot steps, so
the rollout per environment shrinks as environments grow. No files are written.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch

from pedsimkit.policies.config import load_train_config
from pedsimkit.policies.trainer import build_rsl_config, env_config_for

REPO = Path(__file__).resolve().parents[1]


def measure(num_envs: int, iterations: int) -> tuple[int, int, float, float, float]:
    from pedsimkit.envs.rsl_vecenv import RslRlNavEnv
    from pedsimkit.policies.rsl import NavRunner

    per_group = max(1, num_envs // 4)
    groups = [
        {"scenario": s, "behavior": b, "count": per_group} for s in ("random", "circular") for b in ("orca", "sfm")
    ]
    config = load_train_config(REPO / "configs" / "ppo_psd_mixed_base.yaml", {"env.groups": groups})
    env = RslRlNavEnv(env_config_for(config))
    rsl = build_rsl_config(config, env.num_envs)
    with tempfile.TemporaryDirectory() as tmp:
        runner = NavRunner(env, rsl, log_dir=None)
        steps = rsl["num_steps_per_env"]
        collect, learn = [], []
        for it in range(iterations + 1):  # the first iteration compiles kernels: not counted
            torch.set_num_threads(config.runner.rollout_threads or torch.get_num_threads())
            obs = env.get_observations()
            start = time.perf_counter()
            with torch.inference_mode():
                for _ in range(steps):
                    actions = runner.alg.act(obs)
                    obs, rewards, dones, extras = env.step(actions)
                    runner.alg.process_env_step(obs, rewards, dones, extras)
                runner.alg.compute_returns(obs)
            middle = time.perf_counter()
            torch.set_num_threads(config.runner.learn_threads or torch.get_num_threads())
            runner.alg.update()
            end = time.perf_counter()
            if it:
                collect.append(middle - start)
                learn.append(end - middle)
        del tmp
    robot_steps = steps * env.num_envs
    c, lr = sum(collect) / len(collect), sum(learn) / len(learn)
    return num_envs, env.num_envs, robot_steps / c, lr, robot_steps / (c + lr)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, nargs="+", default=[16, 64, 256])
    parser.add_argument("--iterations", type=int, default=2)
    args = parser.parse_args()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads available")
    print(f"{'envs':>5} {'robots':>6} {'collect robot-steps/s':>22} {'learn s/it':>11} {'overall robot-steps/s':>22}")
    for n in args.envs:
        envs, robots, collect_rate, learn_s, overall = measure(n, args.iterations)
        print(f"{envs:>5} {robots:>6} {collect_rate:>22,.0f} {learn_s:>11.2f} {overall:>22,.0f}")


if __name__ == "__main__":
    main()
