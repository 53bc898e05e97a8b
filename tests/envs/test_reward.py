import numpy as np
import pytest

from pedsimkit.envs.reward import RewardConfig, compute_reward

PAPER = RewardConfig()


def reward_of(prev=3.0, now=3.0, arrived=False, collided=False, nearest=np.inf, config=PAPER):
    total, terms = compute_reward(
        config, np.array([prev]), np.array([now]), np.array([arrived]), np.array([collided]), np.array([nearest])
    )
    return float(total[0]), {k: float(v[0]) for k, v in terms.items()}


def test_paper_constants():
    assert (PAPER.arrival, PAPER.collision, PAPER.eps1, PAPER.eps2, PAPER.step) == (500, -500, 50, 200, -5)


def test_step_term_alone():
    total, terms = reward_of()
    assert terms == {"goal": 0.0, "safe": 0.0, "step": -5.0, "shaping": 0.0}
    assert total == -5.0


def test_shaping_is_progress_times_eps2():
    _total, terms = reward_of(prev=3.0, now=2.94)
    assert terms["shaping"] == pytest.approx(200 * 0.06)
    _, away = reward_of(prev=2.94, now=3.0)
    assert away["shaping"] == pytest.approx(-200 * 0.06)


def test_arrival():
    total, terms = reward_of(prev=0.25, now=0.15, arrived=True)
    assert terms["goal"] == 500.0
    assert total == pytest.approx(500 - 5 + 200 * 0.1)


def test_collision_replaces_proximity_and_voids_arrival():
    _, terms = reward_of(collided=True, nearest=0.0, arrived=True)
    assert terms["safe"] == -500.0
    assert terms["goal"] == 0.0


@pytest.mark.parametrize(("d", "expected"), [(0.25, -50 * 0.75), (0.999, -50 * 0.001), (1.0, 0.0), (3.0, 0.0)])
def test_proximity_penalty(d, expected):
    _, terms = reward_of(nearest=d)
    assert terms["safe"] == pytest.approx(expected)


def test_constants_are_configurable():
    config = RewardConfig(arrival=10, collision=-7, eps1=2, eps2=3, step=-1, safety_distance=2.0)
    _, terms = reward_of(prev=1.0, now=0.5, nearest=1.5, config=config)
    assert terms == {"goal": 0.0, "safe": pytest.approx(-2 * 0.5), "step": -1.0, "shaping": pytest.approx(1.5)}
