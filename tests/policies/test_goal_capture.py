"""Goal capture: which actions reach the goal, what the policy then takes, and its teacher's labels."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pedsimkit.envs.actions import DISCRETE_ACTIONS
from pedsimkit.errors import ConfigError
from pedsimkit.policies.goal_capture import GoalCapture
from pedsimkit.policies.lookahead import unicycle_arcs

DATA = Path(__file__).resolve().parents[2] / "pedsimkit" / "data"


def test_reaching_matches_the_world_arcs_step_by_step():
    """Against the lookahead expert's arcs in the world frame, from a pose that is not the origin."""
    capture = GoalCapture(horizon=1.5, dt=0.1, tolerance=0.2, margin=0.02)
    rng = np.random.default_rng(7)
    position, heading = np.array([[[2.0, -1.0]]]), np.array([[0.7]])
    times = 0.1 * np.arange(1, 16)
    arcs, _ = unicycle_arcs(position, heading, DISCRETE_ACTIONS, times)  # (1, 1, 28, 15, 2)
    goals_world = position[0, 0] + rng.uniform(-1.2, 1.2, size=(400, 2))
    offset = goals_world - position[0, 0]
    c, s = np.cos(heading[0, 0]), np.sin(heading[0, 0])
    goals_robot = np.stack([c * offset[:, 0] + s * offset[:, 1], -s * offset[:, 0] + c * offset[:, 1]], axis=1)
    expected = (np.linalg.norm(arcs[0, 0][None] - goals_world[:, None, None], axis=-1) < 0.18).any(axis=-1)
    np.testing.assert_array_equal(capture.reaching(goals_robot), expected)
    assert 20 < expected.any(axis=1).sum() < 400  # some goals reachable, some not


def test_what_reaches_a_goal_ahead_beside_and_far():
    capture = GoalCapture(horizon=1.0, dt=0.1, tolerance=0.2, margin=0.02)
    speed, turn = DISCRETE_ACTIONS[:, 0], DISCRETE_ACTIONS[:, 1]
    ahead = capture.reaching(np.array([[0.5, 0.0, 0.0]]))[0]
    assert ahead[(speed >= 0.4) & (turn == 0)].all() and not ahead[speed == 0].any()
    # 0.3 m ahead and 0.3 m to the left: out of reach driving straight, reached turning left.
    beside = capture.reaching(np.array([[0.3, 0.3, 0.0]]))[0]
    assert beside.any() and (turn[beside] > 0).all()
    assert not capture.reaching(np.array([[5.0, 0.0, 0.0]])).any()


def test_choose_takes_the_most_probable_allowed_reaching_action():
    capture = GoalCapture(horizon=1.0, dt=0.1, tolerance=0.2)
    goal = np.array([[0.5, 0.0, 0.0], [5.0, 0.0, 0.0]])
    probabilities = np.full((2, 28), 1.0 / 28)
    probabilities[:, 0] = 0.5  # (v 0, w -0.9) most probable: it reaches nothing
    fast_straight, medium_straight = 7 * 3 + 3, 7 * 2 + 3
    probabilities[:, medium_straight] = 0.2
    assert capture.choose(probabilities, goal).tolist() == [medium_straight, 0]
    assert capture.captured_action(probabilities, goal).tolist() == [medium_straight, -1]  # the far goal: none
    allowed = np.ones((2, 28), dtype=bool)
    allowed[:, medium_straight] = False  # the shield removed it: the next reaching one
    allowed[1, 0] = False
    chosen = capture.choose(probabilities, goal, allowed)
    assert capture.reaching(goal)[0, chosen[0]] and chosen[0] != medium_straight
    assert chosen[1] != 0 and allowed[1, chosen[1]]
    assert fast_straight in np.nonzero(capture.reaching(goal)[0])[0]


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="margin"):
        GoalCapture(horizon=1.0, dt=0.1, tolerance=0.2, margin=0.2)
    with pytest.raises(ValueError, match="horizon"):
        GoalCapture(horizon=0.0, dt=0.1, tolerance=0.2)


def _observations(policy, goals: np.ndarray) -> dict[str, np.ndarray]:
    """Empty maps (nothing near) with these (B, 3) target poses, in the policy's shapes."""
    shapes = policy.loaded.shapes
    batch = {k: np.zeros((len(goals), *shapes[k]), np.float32) for k in policy.loaded.groups}
    batch["goal"] = goals.astype(np.float32)
    return batch


def test_the_shipped_policy_with_capture_reaches_a_goal_it_would_circle():
    from pedsimkit.core.plugins import get_registry
    from pedsimkit.policies.shield import VETOED_COST

    plain = get_registry().policy("ppo", {"checkpoint": str(DATA / "ppo_psd_mixed.pt")})
    captured = get_registry().policy(
        "ppo", {"checkpoint": str(DATA / "ppo_psd_mixed.pt"), "capture_horizon": 1.5, "shield_horizon": 0.6}
    )
    rng = np.random.default_rng(0)
    angle, distance = rng.uniform(-np.pi, np.pi, 256), rng.uniform(0.25, 0.9, 256)
    goals = np.stack([distance * np.cos(angle), distance * np.sin(angle), np.zeros(256)], axis=1)
    batch = _observations(plain, goals)
    reaching = captured.capture.reaching(goals)
    ours, theirs = captured.act_per_agent(batch), plain.act_per_agent(batch)
    index = {tuple(a): i for i, a in enumerate(DISCRETE_ACTIONS.tolist())}
    ours_i = np.array([index[tuple(a)] for a in ours.tolist()])
    theirs_i = np.array([index[tuple(a)] for a in theirs.tolist()])
    can = reaching.any(axis=1)
    assert can.sum() > 50 and reaching[can, ours_i[can]].all()  # it always takes a reaching action
    assert (~reaching[can, theirs_i[can]]).sum() > 0  # the network alone does not always
    np.testing.assert_array_equal(ours_i[~can], theirs_i[~can])  # no reaching action: the network's choice
    # As a teacher: the captured action is the only one left.
    costs = captured.observed_action_costs({k: v[:, None] for k, v in batch.items()})[:, 0]
    np.testing.assert_array_equal(costs.argmin(axis=1), ours_i)
    assert (np.sort(costs[can], axis=1)[:, 1:] == VETOED_COST).all() and (costs[can].min(axis=1) == 0).all()


def test_capture_refuses_policies_it_cannot_steer(cli):
    from pedsimkit.core.plugins import get_registry

    with pytest.raises(ConfigError, match="capture_horizon: goal capture chooses among the 28 discrete actions"):
        get_registry().policy("ppo", {"checkpoint": str(DATA / "ppo_psc_mixed.pt"), "capture_horizon": 1.0})
    with pytest.raises(ConfigError, match="capture_horizon: goal capture keeps the most probable reaching action"):
        get_registry().policy(
            "ppo", {"checkpoint": str(DATA / "ppo_psd_mixed.pt"), "capture_horizon": 1.0, "stochastic": True}
        )
    with pytest.raises(ConfigError, match="capture_margin"):
        get_registry().policy(
            "ppo", {"checkpoint": str(DATA / "ppo_psd_mixed.pt"), "capture_horizon": 1.0, "capture_margin": 0.5}
        )
    bad = cli("evaluate", f"ppo(checkpoint={DATA / 'ppo_psd_mixed.pt'}, capture_horizon=-1)", "--episodes", "1")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "capture_horizon" in bad.stderr
