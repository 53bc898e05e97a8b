"""Same seed, bitwise the same trajectories and observations, within a process and across processes."""

import hashlib
import subprocess
import sys

import numpy as np
import pytest

from pedsimkit.core.plugins import get_registry

BUILTIN = ["orca", "sfm", "constant-velocity", "static"]

SCRIPT = r"""
import hashlib, sys
import numpy as np
from pedsimkit.envs import CrowdNavVecEnv, EnvConfig
strategy = sys.argv[1]
cfg = EnvConfig.model_validate({"groups": [
    {"scenario": "random", "behavior": strategy, "count": 3},
    {"scenario": "circular", "behavior": strategy, "count": 2}], "max_episode_steps": 40, "seed": 17,
    "sensors": {"sensor-map": {"laser": {"noise_std": 0.02}},
                "ped-map": {"tracker": {"position_noise_std": 0.05, "drop_probability": 0.1}}, "goal": {}}})
env = CrowdNavVecEnv(cfg)
rng = np.random.default_rng(3)
digest = hashlib.sha256()
for _ in range(120):
    obs, reward, terminated, truncated, info = env.step(rng.integers(0, 28, env.num_agents))
    for key in sorted(obs):
        digest.update(obs[key].tobytes())
    digest.update(reward.tobytes())
    digest.update(env.world.state.pedestrians.position.tobytes())
    digest.update(env.world.state.robots.position.tobytes())
print(digest.hexdigest())
"""


def run_in_subprocess(strategy: str) -> str:
    result = subprocess.run([sys.executable, "-c", SCRIPT, strategy], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip().splitlines()[-1]


@pytest.mark.parametrize("strategy", BUILTIN)
def test_bitwise_identical_across_processes(strategy):
    if strategy not in get_registry().names("behavior"):
        pytest.skip(f"{strategy} not registered")
    first, second = run_in_subprocess(strategy), run_in_subprocess(strategy)
    assert first == second


def test_mixture_within_process_and_different_seed_differs():
    from pedsimkit.envs import CrowdNavVecEnv, EnvConfig

    def trace(seed: int) -> str:
        cfg = EnvConfig.model_validate(
            {"groups": [{"scenario": "random", "behavior": {"orca": 0.5, "sfm": 0.5}, "count": 4}], "seed": seed}
        )
        env = CrowdNavVecEnv(cfg)
        rng = np.random.default_rng(0)
        digest = hashlib.sha256()
        for _ in range(60):
            obs, *_ = env.step(rng.integers(0, 28, env.num_agents))
            digest.update(obs["ped_map"].tobytes())
            digest.update(env.world.state.pedestrians.position.tobytes())
        return digest.hexdigest()

    assert trace(1) == trace(1)
    assert trace(1) != trace(2)
