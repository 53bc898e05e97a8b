"""Stable-Baselines3 on the pedsimkit envs: SB3's checker, its DummyVecEnv as reference, PPO learning."""

import warnings

import gymnasium
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import pedsimkit  # noqa: F401  (registers pedsimkit/CrowdNav-v0)
from pedsimkit.envs.gym_env import CrowdNavEnv
from pedsimkit.envs.sb3 import PaperTrunkExtractor, evaluate_returns, make_sb3_vec_env

# configs/smoke.yaml's scene: an empty room, the goal 1-2 m away in any direction.
SMOKE = {
    "scenario": "empty",
    "behavior": "static",
    "scenario_params": {"goal_distance": [1.0, 2.0], "heading_noise": 3.14159},
    "sensors": {"sensor-map": {"laser": {"beams": 240}}, "ped-map": {}, "goal": {}},
}
SMALL_TRUNK = {"channels": [8, 16, 16], "strides": [2, 1, 1], "feature_dim": 64}


@pytest.mark.parametrize("action", ["discrete", "continuous"])
def test_sb3_check_env_passes_on_the_single_env(action):
    with warnings.catch_warnings():
        # SB3 warns that float maps are not uint8 images; they are not meant to be (no CNN normalisation).
        warnings.filterwarnings("ignore", message=".*is an image but.*")
        check_env(CrowdNavEnv(scenario="random", behavior="sfm", action=action), warn=True)


def test_vec_env_agrees_with_dummy_vec_env():
    kwargs = {"scenario": "random", "behavior": {"orca": 0.5, "sfm": 0.5}, "max_episode_steps": 10}
    reference = DummyVecEnv([lambda: gymnasium.make("pedsimkit/CrowdNav-v0", **kwargs)] * 3)
    native = make_sb3_vec_env(3, **kwargs)
    reference.seed(7)
    native.seed(7)
    obs_ref, obs = reference.reset(), native.reset()
    for key in obs:
        np.testing.assert_array_equal(obs[key], obs_ref[key])
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(25):
        actions = rng.integers(0, 28, 3)
        obs_ref, rew_ref, done_ref, info_ref = reference.step(actions)
        obs, rew, done, info = native.step(actions)
        for key in obs:
            np.testing.assert_array_equal(obs[key], obs_ref[key])
        np.testing.assert_array_equal(rew, rew_ref)
        np.testing.assert_array_equal(done, done_ref)
        for mine, theirs in zip(info, info_ref, strict=True):
            assert mine["TimeLimit.truncated"] == theirs["TimeLimit.truncated"]
            assert mine["arrived"] == theirs["arrived"]
            assert ("terminal_observation" in mine) == ("terminal_observation" in theirs)
            if "terminal_observation" in mine:
                final, final_ref = mine["terminal_observation"], theirs["terminal_observation"]
                for key in obs:
                    np.testing.assert_array_equal(final[key], final_ref[key])
        ended += int(done.sum())
    assert ended >= 3


def test_ppo_with_the_paper_trunk_moves_the_return_on_the_smoke_scene():
    """Two PPO updates of 512 environment steps (16 sub-environments x 32 steps): the deterministic
    policy's mean return on 32 held-out episodes rises far above the untrained one's (measured:
    -116 before; 180 after one update, 68 after two)."""
    scene = {**SMOKE, "max_episode_steps": 40}
    venv = VecNormalize(make_sb3_vec_env(16, **scene), norm_obs=False, norm_reward=True)
    venv.seed(0)
    model = PPO(
        "MultiInputPolicy",
        venv,
        n_steps=32,
        batch_size=128,
        n_epochs=4,
        learning_rate=3e-4,
        seed=0,
        policy_kwargs={
            "features_extractor_class": PaperTrunkExtractor,
            "features_extractor_kwargs": {"network": SMALL_TRUNK},
            "net_arch": [64, 64],
        },
    )
    before = evaluate_returns(model, num_episodes=32, seed=100, **scene)
    model.learn(total_timesteps=2 * 32 * 16)
    after = evaluate_returns(model, num_episodes=32, seed=100, **scene)
    assert after.mean() > before.mean() + 100.0, (before.mean(), after.mean())


def test_paper_trunk_shapes_and_bad_spaces():
    env = CrowdNavEnv(scenario="empty")
    extractor = PaperTrunkExtractor(env.observation_space, SMALL_TRUNK)
    assert extractor.features_dim == 64 + 3
    obs, _ = env.reset(seed=0)
    batch = {k: torch.as_tensor(v)[None].repeat(5, *([1] * v.ndim)) for k, v in obs.items()}
    assert extractor(batch).shape == (5, 67)
    flat = gymnasium.spaces.Dict({"goal": gymnasium.spaces.Box(-1, 1, (3,))})
    with pytest.raises(ValueError, match="maps"):
        PaperTrunkExtractor(flat)
