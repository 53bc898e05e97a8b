"""The look-ahead expert: its rollouts, its shortest-path field and what it achieves."""

import numpy as np
import pytest

from pedsimkit.core.plugins import get_registry
from pedsimkit.core.scene import PedestrianSpec, RobotSpec, Scene
from pedsimkit.core.world import World
from pedsimkit.envs.actions import DISCRETE_ACTIONS
from pedsimkit.eval import evaluate, summarize
from pedsimkit.eval.runner import EVAL_SCENARIOS
from pedsimkit.policies._navigation_field import NavigationField
from pedsimkit.policies.lookahead import rollout_clearance, two_action_plans, unicycle_arcs


def test_rollouts_are_the_worlds_own_unicycle_motion():
    start, heading = np.array([[[1.0, -2.0]]]), np.array([[0.7]])
    poses, headings = unicycle_arcs(start, heading, DISCRETE_ACTIONS, 0.1 * np.arange(1, 11))
    for index, command in enumerate(DISCRETE_ACTIONS):
        world = World([Scene(robots=[RobotSpec((1.0, -2.0), (9.0, 9.0), heading=0.7)])])
        for _ in range(10):
            world.step(command[None, None, :])
        np.testing.assert_allclose(poses[0, 0, index, -1], world.state.robots.position[0, 0], atol=1e-9)
        assert headings[0, 0, index, -1] == pytest.approx(world.state.robots.heading[0, 0], abs=1e-9)


def test_clearance_sees_a_pedestrian_walking_into_the_path():
    # The pedestrian crosses the robot's straight line 1 m ahead at t = 2 s; the robot driving
    # straight at 0.5 m/s is there at t = 2 s too.
    scene = Scene(
        robots=[RobotSpec((0.0, 0.0), (5.0, 0.0), heading=0.0)],
        pedestrians=[PedestrianSpec((1.0, -2.0), (1.0, 5.0), "orca", velocity=(0.0, 1.0))],
    )
    world = World([scene])
    times = np.array([1.0, 2.0, 3.0])
    poses, _ = unicycle_arcs(world.state.robots.position, world.state.robots.heading, np.array([[0.5, 0.0]]), times)
    movers, static = rollout_clearance(world.state, poses, times)
    radii = world.state.robots.radius[0, 0] + world.state.pedestrians.radius[0, 0]
    expected = [np.hypot(0.5, 1.0) - radii, -radii, np.hypot(0.5, 1.0) - radii]
    np.testing.assert_allclose(movers[0, 0, 0], expected, atol=1e-12)
    assert np.all(np.isinf(static))  # no obstacle, no walls


def test_the_field_goes_around_a_wall():
    cell = 0.1
    xs = np.arange(0.0, 10.0 + cell / 2, cell)
    centres = np.stack(np.meshgrid(xs, xs, indexing="xy"), axis=-1)
    blocked = (np.abs(centres[..., 0] - 5.0) < 0.25) & (centres[..., 1] < 8.0)  # a wall from y = 0 to 8
    field = NavigationField(np.array([8.0, 2.0]), np.zeros(2), np.where(blocked, np.inf, 1.0), cell)
    distance, direction = field.lookup(np.array([[2.0, 2.0], [8.0, 5.0]]))
    # From (2, 2): up past the wall's end (5, 8.05), then down: 2 x sqrt(3^2 + 6.05^2) = 13.5 m, which
    # an 8-connected grid path overestimates by at most 8.2 % (moves at 0 and 45 degrees only).
    straight_around = 2 * np.hypot(3.0, 6.05)
    assert straight_around <= distance[0] <= 1.083 * straight_around + 2 * cell
    assert direction[0, 1] > 0.5  # it heads up, along the wall, not into it
    assert distance[1] == pytest.approx(3.0, abs=1e-9)  # free straight line: exact on the grid axis
    np.testing.assert_allclose(direction[1], [0.0, -1.0])


def test_it_gets_around_an_obstacle_between_it_and_its_goal():
    # A wide block straight between start and goal: a straight-line cost-to-go stops in front of it.
    block = np.array([[3.0, -1.5], [3.6, -1.5], [3.6, 1.5], [3.0, 1.5]])
    scene = Scene(robots=[RobotSpec((1.5, 0.0), (5.5, 0.0), heading=0.0)], polygons=[block], bounds=(0, -4, 7, 4))
    arrived = {}
    for grid_cell in (0.1, 0.0):
        world = World([scene])
        expert = get_registry().policy("lookahead-unicycle", {"grid_cell": grid_cell})
        for _ in range(300):
            events = world.step(expert.act({}, world.state))
            assert not events.robot_obstacle.any()
            if events.robot_arrived.any():
                break
        arrived[grid_cell] = bool(events.robot_arrived.any())
    assert arrived == {0.1: True, 0.0: False}


def test_it_drives_the_paper_scenarios():
    expert = get_registry().policy("lookahead-unicycle")
    assert expert.kinematics == "unicycle" and expert.spec().reads_world
    summary = summarize(evaluate(expert, EVAL_SCENARIOS["circular-orca"], episodes=40, seed=3))
    # 0.75 on these 40 episodes (0.98 on 50 of seed 12345); 500 per scenario: docs/training.md,
    # "A look-ahead expert". `straight` (avoiding nothing): 0.0 on the same episodes.
    assert summary.mean("success_rate") >= 0.65
    commands = expert.act({}, World([Scene(robots=[RobotSpec((0.0, 0.0), (4.0, 0.0))])]).state)
    assert any(np.allclose(commands[0, 0], action) for action in DISCRETE_ACTIONS)  # one of the 28


def _crowded_state():
    """The state of a random-orca scene (pedestrians, robots, polygon obstacles) after 20 steps."""
    from pedsimkit.core.scenarios import make_scene

    scene = make_scene("random", np.random.default_rng([4, 0]), behavior="orca")
    world = World([scene], seed=4)
    expert = get_registry().policy("lookahead-unicycle")
    for _ in range(20):
        world.step(expert.act({}, world.state))
    return world.state


def test_two_action_plans_start_as_the_single_arcs_and_turn_at_the_switch():
    start, heading = np.array([[[1.0, -2.0], [0.0, 3.0]]]), np.array([[0.7, -2.0]])
    times = 0.1 * np.arange(1, 31)
    poses, headings = unicycle_arcs(start, heading, DISCRETE_ACTIONS, times)
    plans, plan_headings = two_action_plans(poses, headings, 10, times)
    assert plans.shape == (1, 2, 28 * 28, 30, 2)
    for first, second in [(0, 0), (5, 5), (27, 3), (12, 20)]:
        plan = 28 * first + second
        np.testing.assert_allclose(plans[:, :, plan, :10], poses[:, :, first, :10])
        # From the switch on: the second action's arc from the pose the first one reached.
        later, _ = unicycle_arcs(plans[:, :, plan, 9], plan_headings[:, :, plan, 9], DISCRETE_ACTIONS, times[:20])
        np.testing.assert_allclose(plans[:, :, plan, 10:], later[:, :, second], atol=1e-12)
        if first == second:
            np.testing.assert_allclose(plans[:, :, plan], poses[:, :, first], atol=1e-9)


def test_an_action_costs_its_best_two_action_plan():
    state = _crowded_state()
    single = get_registry().policy("lookahead-unicycle")
    planner = get_registry().policy("lookahead-unicycle", {"switch_time": 1.0})
    # Every plan scored from scratch, without the shared first-action gaps and the chunks.
    times = 0.1 * np.arange(1, 31)
    poses, headings = unicycle_arcs(state.robots.position, state.robots.heading, DISCRETE_ACTIONS, times)
    plans, plan_headings = two_action_plans(poses, headings, 10, times)
    movers, static = rollout_clearance(state, plans, times)
    every_plan = planner._plan_costs(state, plans, plan_headings, movers, static, times)
    expected = every_plan.reshape(*every_plan.shape[:-1], 28, 28).min(axis=-1)
    present = state.robots.present
    np.testing.assert_allclose(planner.action_costs(state)[present], expected[present], rtol=1e-12)
    # Holding the same action after the switch is one of the plans: never worse than one arc.
    assert np.all(planner.action_costs(state)[present] <= single.action_costs(state)[present] + 1e-9)
    assert np.any(planner.action_costs(state)[present] < single.action_costs(state)[present] - 0.1)
