import re

import numpy as np
import pytest

from pedsimkit.core.scenarios import SCENARIOS, make_scene
from pedsimkit.errors import ConfigError


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_same_seed_same_scene(name):
    a = make_scene(name, np.random.default_rng(7), "static")
    b = make_scene(name, np.random.default_rng(7), "static")
    c = make_scene(name, np.random.default_rng(8), "static")

    def key(s):
        return [p.position for p in s.pedestrians] + [r.position for r in s.robots] + [r.goal for r in s.robots]

    assert key(a) == key(b)
    assert key(a) != key(c)


@pytest.mark.parametrize("seed", range(20))
def test_random_scenario_matches_the_paper(seed):
    scene = make_scene("random", np.random.default_rng(seed), "static")
    assert len(scene.robots) == 2 and len(scene.pedestrians) == 4
    assert len(scene.polygons) + len(scene.circles) == 4
    scene.validate("random")
    for agent in [*scene.robots, *scene.pedestrians]:
        assert np.linalg.norm(np.subtract(agent.goal, agent.position)) >= 3.0
        assert np.all((np.array(agent.position) >= 2.5) & (np.array(agent.position) <= 8.5))
    assert scene.bounds == (0.0, 0.0, 11.0, 11.0)


@pytest.mark.parametrize("seed", range(20))
def test_circular_scenario_goals_opposite(seed):
    scene = make_scene("circular", np.random.default_rng(seed), "static")
    assert len(scene.robots) == 2 and len(scene.pedestrians) == 4
    centre = np.array([5.5, 5.5])
    radius = np.linalg.norm(np.subtract(scene.robots[0].position, centre))
    assert 1.8 <= radius <= 3.2
    for agent in [*scene.robots, *scene.pedestrians]:
        np.testing.assert_allclose(np.add(agent.position, agent.goal) / 2, centre, atol=1e-9)
        assert np.linalg.norm(np.subtract(agent.position, centre)) == pytest.approx(radius)
    scene.validate("circular")


def test_robots_circular_has_five_robots_and_no_pedestrians():
    scene = make_scene("robots-circular", np.random.default_rng(0))
    assert len(scene.robots) == 5 and not scene.pedestrians


def test_mixture_draws_both_strategies():
    names = set()
    for seed in range(10):
        scene = make_scene("random", np.random.default_rng(seed), {"orca": 0.5, "sfm": 0.5})
        names |= {p.behavior for p in scene.pedestrians}
    assert names == {"orca", "sfm"}


def test_unknown_scenario_lists_known():
    with pytest.raises(ConfigError, match=re.escape("unknown scenario 'circle' (did you mean 'circular'?)")):
        make_scene("circle", np.random.default_rng(0))


def test_bad_scenario_parameter_names_the_field():
    with pytest.raises(ConfigError, match=re.escape("scenario 'random' parameters: pedestrians:")):
        make_scene("random", np.random.default_rng(0), params={"pedestrians": -1})
    with pytest.raises(ConfigError, match="pedestrains: Extra inputs are not permitted"):
        make_scene("random", np.random.default_rng(0), params={"pedestrains": 3})
