import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import pedsimkit  # noqa: F401  (registers pedsimkit/CrowdNav-v0)
from pedsimkit.envs.config import EnvConfig
from pedsimkit.envs.rsl_vecenv import RslRlNavEnv


@pytest.mark.parametrize("action", ["discrete", "continuous"])
def test_gymnasium_checker(action):
    env = gymnasium.make("pedsimkit/CrowdNav-v0", scenario="random", behavior={"orca": 0.5, "sfm": 0.5}, action=action)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert set(obs) == {"sensor_map", "ped_map", "goal"}
    assert env.observation_space["ped_map"].shape == (3, 48, 48)


def test_gym_episode_ends_and_needs_reset():
    from pedsimkit.envs.gym_env import CrowdNavEnv

    # (gymnasium.make takes max_episode_steps for its own TimeLimit wrapper; the env's own limit is a config field.)
    env = CrowdNavEnv(scenario="empty", max_episode_steps=5)
    env.reset(seed=0)
    for _ in range(5):
        *_, terminated, truncated, _info = env.step(3)
    assert truncated and not terminated
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(3)


def test_gym_same_seed_same_observation():
    env = gymnasium.make("pedsimkit/CrowdNav-v0", scenario="circular", behavior="sfm").unwrapped
    a, _ = env.reset(seed=7)
    for _ in range(10):
        a, *_ = env.step(10)
    b, _ = env.reset(seed=7)
    for _ in range(10):
        b, *_ = env.step(10)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])


def test_rsl_vecenv_contract():
    from rsl_rl.env import VecEnv

    cfg = EnvConfig.model_validate(
        {"groups": [{"scenario": "random", "behavior": "orca", "count": 2}], "max_episode_steps": 20}
    )
    env = RslRlNavEnv(cfg)
    assert isinstance(env, VecEnv)
    assert env.num_envs == 4 and env.num_actions == 1 and env.max_episode_length == 20
    obs = env.get_observations()
    assert obs.batch_size == torch.Size([4])
    logged = False
    for _ in range(45):
        with torch.inference_mode():
            previous = obs["goal"]
            obs, rewards, dones, extras = env.step(torch.randint(0, 28, (4, 1)).float())
        assert obs["goal"] is not previous  # new tensors every step (PPO keeps the old one)
        assert rewards.shape == (4,) and dones.shape == (4,)
        assert set(extras) == {"time_outs", "log"}
        assert not torch.any(extras["time_outs"] & ~dones)
        if extras["log"]:
            logged = True
            assert 0.0 <= float(extras["log"]["/nav/success_rate"].mean()) <= 1.0
    assert logged
    # The runner may rewrite episode lengths (init_at_random_ep_len); the env adopts them.
    env.episode_length_buf[:] = 19
    _, _, dones, extras = env.step(torch.full((4, 1), 3.0))
    assert bool(extras["time_outs"].all()) or bool(dones.all())


def test_rsl_vecenv_scales_rewards_but_logs_paper_returns():
    cfg = EnvConfig.model_validate(
        {"groups": [{"scenario": "random", "behavior": "sfm", "count": 2}], "max_episode_steps": 15, "seed": 4}
    )
    plain, scaled = RslRlNavEnv(cfg), RslRlNavEnv(cfg, reward_scale=0.01)
    actions = torch.from_numpy(np.random.default_rng(0).integers(0, 28, (15, 4, 1))).float()
    totals = torch.zeros(2, 4)
    for step in range(15):
        _, reward_plain, _, extras_plain = plain.step(actions[step])
        _, reward_scaled, _, extras_scaled = scaled.step(actions[step])
        torch.testing.assert_close(reward_scaled, reward_plain * 0.01)
        totals += torch.stack([reward_plain, reward_scaled])
    # Every episode ended by the 15th step at the latest; the logged returns are the env's, unscaled.
    assert extras_plain["log"] and extras_scaled["log"]
    torch.testing.assert_close(extras_scaled["log"]["/nav/episode_return"], extras_plain["log"]["/nav/episode_return"])
    assert float(totals[0].abs().max()) > 100.0  # paper-scale rewards, so the scaling is visible


def test_episodes_cut_by_a_scene_resample_are_not_counted_as_failures():
    # Robots standing still never finish on their own before the 200-step limit; the scenes are
    # re-sampled after 30 steps, which cuts every running episode short.
    cfg = EnvConfig.model_validate(
        {"groups": [{"scenario": "empty", "behavior": "static", "count": 2}], "scene_max_steps": 30}
    )
    env = RslRlNavEnv(cfg)
    stand_still = np.full(env.num_envs, 3)  # action 3: v = 0, w = 0
    for _ in range(29):
        *_, terminated, truncated, info = env.env.step(stand_still)
        assert not (terminated | truncated).any()
    *_, terminated, truncated, info = env.env.step(stand_still)
    assert truncated.all() and not terminated.any()  # PPO bootstraps them, as any truncation
    assert info.cut.all() and not info.finished.any()
    assert env.episode_log(info) == {}  # no success, collision or time-out rate from cut episodes
    # An episode that reaches its own limit is a time-out, counted as a failure.
    timed = RslRlNavEnv(cfg.model_copy(update={"max_episode_steps": 10}))
    for _ in range(10):
        *_, info = timed.env.step(stand_still)
    assert not info.cut.any() and info.finished.all()
    assert float(timed.episode_log(info)["/nav/timeout_rate"].mean()) == 1.0
