import numpy as np
import pytest

from pedsimkit.envs import CrowdNavVecEnv, EnvConfig
from pedsimkit.errors import ConfigError

MIXED = {
    "groups": [
        {"scenario": "random", "behavior": "orca", "count": 2},
        {"scenario": "circular", "behavior": "sfm", "count": 2},
        {"scenario": "robots-circular", "behavior": "orca", "count": 1},
    ],
    "max_episode_steps": 50,
}


def make(**overrides):
    return CrowdNavVecEnv(EnvConfig.model_validate({**MIXED, **overrides}))


def test_agents_and_observation_shapes():
    env = make()
    assert env.num_agents == 2 * 2 + 2 * 2 + 5
    obs = env.observe()
    assert obs["sensor_map"].shape == (13, 1, 48, 48)
    assert obs["ped_map"].shape == (13, 3, 48, 48)
    assert obs["goal"].shape == (13, 3)
    assert all(v.dtype == np.float32 for v in obs.values())


def test_thousands_of_random_steps_across_auto_resets():
    env = make()
    rng = np.random.default_rng(0)
    episodes = {"arrived": 0, "collided": 0, "timeout": 0}
    for _ in range(400):
        obs, reward, terminated, truncated, info = env.step(rng.integers(0, 28, env.num_agents))
        assert np.all(np.isfinite(reward))
        assert not np.any(terminated & truncated)
        collided = info.collision_pedestrian | info.collision_robot | info.collision_obstacle
        assert np.array_equal(terminated, info.arrived | collided)
        episodes["arrived"] += int(info.arrived.sum())
        episodes["collided"] += int((terminated & collided).sum())
        episodes["timeout"] += int(truncated.sum())
        assert np.all(info.episode_length[info.done] >= 1)
        assert np.all(env.episode_length[info.done] == 0)
        for value in obs.values():
            assert np.all(np.isfinite(value))
    assert episodes["collided"] > 0 and episodes["timeout"] > 0
    # 400 steps x 13 agents, at most 50 steps an episode: many auto-resets happened.
    assert sum(episodes.values()) >= 13 * 400 // 50


def test_same_seed_same_observations_and_rewards():
    runs = []
    for _ in range(2):
        env = make(seed=11)
        rng = np.random.default_rng(5)
        trace = []
        for _ in range(60):
            obs, reward, *_ = env.step(rng.integers(0, 28, env.num_agents))
            trace.append((obs["sensor_map"].copy(), obs["ped_map"].copy(), reward.copy()))
        runs.append(trace)
    for a, b in zip(*runs, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
    other = make(seed=12)
    assert not np.array_equal(other.observe()["goal"], make(seed=11).observe()["goal"])


def test_park_mode_restarts_a_scene_when_all_its_robots_are_done():
    env = make(robot_reset="park", max_episode_steps=5)
    first_goal = env.world.state.robots.goal.copy()
    for _ in range(5):
        _, _, _, truncated, _info = env.step(np.full(env.num_agents, 3))  # stand still -> time-out
    assert truncated.all()
    assert not np.array_equal(env.world.state.robots.goal, first_goal)  # new scenes
    assert env.world.state.robots.present[env.agent_env, env.agent_robot].all()


def test_continuous_actions_and_bad_actions():
    env = make(action="continuous")
    env.step(np.tile([0.3, 0.1], (env.num_agents, 1)))
    with pytest.raises(ConfigError, match="NaN"):
        env.step(np.full((env.num_agents, 2), np.nan))
    discrete = make()
    with pytest.raises(ConfigError, match="out of range"):
        discrete.step(np.full(discrete.num_agents, 40))


def test_bad_config_names_the_field():
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match=r"groups\.0\.count"):
        EnvConfig.model_validate({"groups": [{"scenario": "random", "count": 0}]})
    with pytest.raises(ConfigError, match="unknown scenario 'randum'"):
        make(groups=[{"scenario": "randum"}])


def test_robot_pedestrian_distances_from_the_index_equal_brute_force():
    # The nearest pedestrian of every robot (surface and centre distance) comes from the world's
    # neighbour index; the loop over every pedestrian gives the same floats.
    env = make(reward={"distance": "center"})
    rng = np.random.default_rng(3)
    for _ in range(25):
        *_, info = env.step(rng.integers(0, 28, env.num_agents))
        st = env.world.state
        r, p = st.robots, st.pedestrians
        pos = r.position[env.agent_env, env.agent_robot]
        centre = np.linalg.norm(p.position[env.agent_env] - pos[:, None, :], axis=-1)
        centre = np.where(p.valid[env.agent_env], centre, np.inf)
        assert np.array_equal(env._nearest_centre_distance(), centre.min(axis=1))
        gap = centre - p.radius[env.agent_env] - r.radius[env.agent_env, env.agent_robot][:, None]
        present = r.present[env.agent_env, env.agent_robot] & ~info.done  # not respawned since the step
        assert np.allclose(info.nearest_pedestrian_distance[present], gap.min(axis=1)[present], rtol=0, atol=1e-12)


@pytest.mark.parametrize("kind", ["surface", "center"])
def test_robots_in_d_min_penalises_closeness_to_the_other_robots(kind):
    # Five robots on a circle and no pedestrians: the paper's d_min is inf there, so only the
    # option gives a proximity penalty, from the nearest other robot's distance.
    groups = [{"scenario": "robots-circular", "behavior": "orca", "count": 2}]
    paper = make(groups=groups, reward={"distance": kind})
    counted = make(groups=groups, reward={"distance": kind, "robots_in_d_min": True})
    rng = np.random.default_rng(5)
    penalised = 0
    for step in range(40):
        actions = rng.integers(0, 28, counted.num_agents)
        if step % 10 == 0:  # bring robot 1 of scene 0 near robot 0, both standing still
            for env in (paper, counted):
                r = env.world.state.robots
                start = r.position[0, 0] + [0.45 + 0.01 * step, 0.0]
                env.world.place_robot(0, 1, start, 0.0, r.goal[0, 1], 0.0)
            actions[(counted.agent_env == 0) & (counted.agent_robot < 2)] = 3  # v = 0, w = 0
        *_, info_paper = paper.step(actions)
        *_, info = counted.step(actions)
        r = counted.world.state.robots
        pos = r.position[counted.agent_env, counted.agent_robot]
        distance = np.linalg.norm(r.position[counted.agent_env] - pos[:, None, :], axis=-1)  # (A, R)
        if kind == "surface":
            distance -= r.radius[counted.agent_env] + r.radius[counted.agent_env, counted.agent_robot][:, None]
        mask = r.present[counted.agent_env] & (np.arange(r.count)[None, :] != counted.agent_robot[:, None])
        nearest = np.where(mask, distance, np.inf).min(axis=1)
        expected = np.where(nearest < 1.0, -50.0 * (1.0 - np.minimum(nearest, 1.0)), 0.0)
        settled = ~info.done & ~info_paper.done & r.present[counted.agent_env, counted.agent_robot]
        assert np.allclose(info.reward_terms["safe"][settled], expected[settled], atol=1e-9)
        assert np.all(info_paper.reward_terms["safe"][settled] == 0.0)
        penalised += int((expected[settled] < 0).sum())
    assert penalised >= 8  # the placed pairs, at least
