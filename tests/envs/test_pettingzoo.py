"""The multi-robot scenes as a PettingZoo ParallelEnv, checked with PettingZoo's own tests."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from pedsimkit.envs.pettingzoo_env import CrowdNavParallelEnv


def test_parallel_api_test_on_the_two_robot_scene():
    env = CrowdNavParallelEnv(scenario="random", behavior={"orca": 0.5, "sfm": 0.5}, max_episode_steps=25)
    assert env.possible_agents == ["robot_0", "robot_1"]
    parallel_api_test(env, num_cycles=30)


def test_parallel_api_test_continuous_five_robots():
    env = CrowdNavParallelEnv(scenario="robots-circular", action="continuous", max_episode_steps=10)
    assert len(env.possible_agents) == 5
    parallel_api_test(env, num_cycles=12)


def test_parallel_seed_test():
    parallel_seed_test(lambda: CrowdNavParallelEnv(scenario="circular", max_episode_steps=15), num_cycles=20)


def test_finished_robots_leave_with_their_last_observation():
    env = CrowdNavParallelEnv(scenario="random", max_episode_steps=6)
    observations, infos = env.reset(seed=1)
    assert set(observations) == set(infos) == {"robot_0", "robot_1"}
    assert observations["robot_0"]["ped_map"].shape == (3, 48, 48)
    steps = 0
    while env.agents:
        live = list(env.agents)
        observations, rewards, terminations, truncations, infos = env.step(dict.fromkeys(live, 3))
        steps += 1
        assert set(observations) == set(rewards) == set(live)
        for agent in live:
            if terminations[agent] or truncations[agent]:
                assert agent not in env.agents
                assert np.abs(observations[agent]["goal"]).sum() > 0  # its own view, not a parked robot's zeros
    assert steps <= 6
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})
    env.reset(seed=2)
    with pytest.raises(ValueError, match="robot_1"):
        env.step({"robot_0": 0})


def test_same_seed_same_episode_and_rgb_frames():
    def run(seed):
        env = CrowdNavParallelEnv(scenario="circular", behavior="sfm", max_episode_steps=8, render_mode="rgb_array")
        env.reset(seed=seed)
        rewards = []
        while env.agents:
            _, reward, *_ = env.step(dict.fromkeys(env.agents, 24))
            rewards.append(sorted(reward.items()))
        return rewards, env.render()

    first, frame = run(3)
    again, frame_again = run(3)
    assert first == again and np.array_equal(frame, frame_again)
    assert frame.shape == (500, 400, 3) and frame.dtype == np.uint8
    assert run(4)[0] != first
