"""The native vector env behind ``gymnasium.make_vec("pedsimkit/CrowdNav-v0")``.

Gymnasium ships no checker for vector envs; its reference is ``SyncVectorEnv``, so the batched env
is held to agree with ``SyncVectorEnv`` over the single env exactly, in every autoreset mode.
"""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode

import pedsimkit  # noqa: F401  (registers pedsimkit/CrowdNav-v0)
from pedsimkit.envs.gym_vector import CrowdNavVectorEnv

ENV_ID = "pedsimkit/CrowdNav-v0"
SCENE = {"scenario": "random", "behavior": {"orca": 0.5, "sfm": 0.5}, "max_episode_steps": 12}


def test_make_vec_uses_the_native_vector_env():
    envs = gymnasium.make_vec(ENV_ID, num_envs=4, scenario="circular", behavior="sfm")
    assert isinstance(envs.unwrapped, CrowdNavVectorEnv)
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert "rgb_array" in envs.metadata["render_modes"]
    assert envs.num_envs == 4
    assert envs.single_action_space == gymnasium.spaces.Discrete(28)
    assert envs.action_space == gymnasium.spaces.MultiDiscrete([28] * 4)
    assert envs.single_observation_space["ped_map"].shape == (3, 48, 48)
    assert envs.observation_space["ped_map"].shape == (4, 3, 48, 48)
    obs, infos = envs.reset(seed=0)
    assert obs in envs.observation_space
    assert infos["_scene"].all() and set(infos["scene"]) == {"circular"}
    obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
    assert obs in envs.observation_space
    assert rewards.shape == (4,) and rewards.dtype == np.float64
    assert terminated.dtype == np.bool_ and truncated.shape == (4,)
    assert infos["_arrived"].all() and set(infos["reward_terms"]) >= {"goal", "_goal"}
    envs.close()
    envs.close()  # safe twice


@pytest.mark.parametrize("mode", list(AutoresetMode))
@pytest.mark.parametrize("action", ["discrete", "continuous"])
def test_agrees_with_sync_vector_env(mode, action):
    """Same seeds, same actions: identical observations, rewards, flags and infos, through resets."""
    kwargs = {**SCENE, "action": action}
    reference = gymnasium.make_vec(
        ENV_ID, num_envs=3, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **kwargs
    )
    native = gymnasium.make_vec(ENV_ID, num_envs=3, autoreset_mode=mode, **kwargs)
    assert native.observation_space == reference.observation_space
    assert native.action_space == reference.action_space
    obs_ref, info_ref = reference.reset(seed=11)
    obs, info = native.reset(seed=11)
    assert data_equivalence(obs, obs_ref, exact=True)
    assert data_equivalence(info, info_ref)
    native.action_space.seed(0)
    ended = 0
    for _ in range(30):
        actions = native.action_space.sample()
        out_ref = reference.step(actions)
        out = native.step(actions)
        names = ("obs", "rewards", "terminated", "truncated", "infos")
        for name, mine, theirs in zip(names, out, out_ref, strict=True):
            assert data_equivalence(mine, theirs, exact=name != "infos"), name
        done = out[2] | out[3]
        ended += int(done.sum())
        if mode is AutoresetMode.DISABLED and done.any():
            obs_ref, _ = reference.reset(options={"reset_mask": done.copy()})
            obs, _ = native.reset(options={"reset_mask": done.copy()})
            assert data_equivalence(obs, obs_ref, exact=True)
    assert ended >= 3  # every sub-environment went through at least one reset


def test_episode_end_keeps_the_last_observation_and_restarts_next_step():
    envs = CrowdNavVectorEnv(num_envs=2, scenario="empty", max_episode_steps=5)
    obs, _ = envs.reset(seed=3)
    for _ in range(5):
        obs, rewards, terminated, truncated, _ = envs.step(np.array([10, 10]))
    assert truncated.all() and not terminated.any()
    # The last observation is the robot's own view where it stopped, not the zeros of a parked robot.
    assert np.abs(obs["goal"]).sum() > 0 and obs["sensor_map"].any()
    obs_next, rewards, terminated, truncated, infos = envs.step(np.array([10, 10]))
    assert not (terminated | truncated).any() and np.all(rewards == 0.0)
    assert infos["_scene"].all() and "arrived" not in infos  # reset infos only
    assert not np.array_equal(obs_next["goal"], obs["goal"])


def test_seeding_reproduces_and_distinguishes():
    def rollout(seed):
        envs = CrowdNavVectorEnv(num_envs=3, **SCENE)
        obs, _ = envs.reset(seed=seed)
        trace = [obs["goal"]]
        for step in range(20):
            obs, *_ = envs.step(np.full(3, step % 28))
            trace.append(obs["goal"])
        return np.stack(trace)

    np.testing.assert_array_equal(rollout(4), rollout(4))
    assert not np.array_equal(rollout(4), rollout(5))


def test_observations_are_new_arrays_every_step():
    envs = CrowdNavVectorEnv(num_envs=2, **SCENE)
    first, _ = envs.reset(seed=0)
    second, *_ = envs.step(np.array([3, 3]))
    for key in first:
        assert not np.shares_memory(first[key], second[key]), key


def test_disabled_mode_needs_a_masked_reset_and_bad_input_is_named():
    envs = CrowdNavVectorEnv(num_envs=2, scenario="empty", max_episode_steps=2, autoreset_mode="Disabled")
    with pytest.raises(gymnasium.error.ResetNeeded):
        envs.step(np.array([0, 0]))
    envs.reset(seed=0)
    envs.step(np.array([0, 0]))
    _, _, _, truncated, _ = envs.step(np.array([0, 0]))
    assert truncated.all()
    with pytest.raises(gymnasium.error.ResetNeeded, match="reset_mask"):
        envs.step(np.array([0, 0]))
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": np.array([1, 0])})
    envs.reset(options={"reset_mask": np.array([True, True])})
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        envs.step(np.array([0, 0, 0]))


def test_gymnasium_vector_wrappers_run_on_it():
    from gymnasium.wrappers.vector import DictInfoToList, RecordEpisodeStatistics

    envs = RecordEpisodeStatistics(CrowdNavVectorEnv(num_envs=2, scenario="empty", max_episode_steps=4))
    envs = DictInfoToList(envs)
    envs.reset(seed=0)
    episodes = []
    for _ in range(6):
        *_, infos = envs.step(np.array([0, 0]))
        assert isinstance(infos, list) and len(infos) == 2
        episodes += [info["episode"] for info in infos if "episode" in info]
    assert episodes and all(int(e["l"]) == 4 for e in episodes)


def test_restarting_a_slot_equals_a_batch_seeded_afresh():
    """restart_envs(seed) in a running batch gives what a new one-environment batch seeded so gives."""
    from pedsimkit.envs.batched import CrowdNavVecEnv
    from pedsimkit.envs.gym_env import make_env_config

    config = make_env_config(1, "random", {"orca": 0.5, "sfm": 0.5}, None, "discrete", None, {})
    running = CrowdNavVecEnv(config, auto_reset=False, keep_final_observation=True)
    for _ in range(5):
        running.step(np.array([24]))
    running.restart_envs(np.array([0]), [1234])
    fresh = CrowdNavVecEnv(config, auto_reset=False, keep_final_observation=True)
    observations = [(running.observe(), fresh.reset(seed=1234))]
    for step in range(15):
        observations.append((running.step(np.array([step % 28]))[0], fresh.step(np.array([step % 28]))[0]))
    for mine, theirs in observations:
        assert data_equivalence(mine, theirs, exact=True)
