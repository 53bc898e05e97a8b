import numpy as np
import pytest

from pedsimkit.core.scene import PedestrianSpec, RobotSpec, Scene
from pedsimkit.core.state import GoalMode
from pedsimkit.core.world import World, WorldConfig
from pedsimkit.errors import ConfigError


def one_robot_world(**config):
    scene = Scene(robots=[RobotSpec((0.0, 0.0), (5.0, 0.0), heading=0.0)])
    return World([scene], WorldConfig(**config))


def test_unicycle_straight_and_arc():
    world = one_robot_world()
    world.step(np.array([[[0.5, 0.0]]]))
    np.testing.assert_allclose(world.state.robots.position[0, 0], [0.05, 0.0])
    world = one_robot_world()
    v, w = 0.6, 0.9
    for _ in range(10):
        world.step(np.array([[[v, w]]]))
    # Exact arc: after 1 s the robot is on a circle of radius v / w through the start.
    theta = w * 1.0
    expected = [v / w * np.sin(theta), v / w * (1 - np.cos(theta))]
    np.testing.assert_allclose(world.state.robots.position[0, 0], expected, atol=1e-12)
    assert world.state.robots.heading[0, 0] == pytest.approx(theta)


def test_commands_are_clipped_and_never_backwards():
    world = one_robot_world()
    world.step(np.array([[[-1.0, 5.0]]]))
    assert world.state.robots.linear[0, 0] == 0.0
    assert world.state.robots.angular[0, 0] == pytest.approx(0.9)
    world.step(np.array([[[3.0, -5.0]]]))
    assert world.state.robots.linear[0, 0] == pytest.approx(0.6)
    assert world.state.robots.angular[0, 0] == pytest.approx(-0.9)


def test_acceleration_limits():
    world = one_robot_world(max_linear_acceleration=1.0, max_angular_acceleration=2.0)
    world.step(np.array([[[0.6, 0.9]]]))
    assert world.state.robots.linear[0, 0] == pytest.approx(0.1)
    assert world.state.robots.angular[0, 0] == pytest.approx(0.2)


def test_nan_command_is_an_error():
    world = one_robot_world()
    with pytest.raises(ConfigError, match="NaN"):
        world.step(np.array([[[np.nan, 0.0]]]))


def test_collision_classification():
    scene = Scene(
        robots=[
            RobotSpec((0.0, 0.0), (5, 0)),
            RobotSpec((0.0, 3.0), (5, 3)),
            RobotSpec((3.0, -3.0), (3, 3), heading=np.pi / 2),
        ],
        pedestrians=[PedestrianSpec((0.6, 0.0), (0.6, 0.0), "static")],
        polygons=[np.array([[0.3, 3.0], [1.0, 3.0], [1.0, 4.0], [0.3, 4.0]])],
        circles=[(3.0, -2.55, 0.2)],
    )
    world = World([scene])
    drive = np.array([[[0.6, 0.0], [0.6, 0.0], [0.6, 0.0]]])
    events = world.step(drive)
    # Robot 0 moves to x=0.06: gap to the pedestrian 0.54 - 0.47 > 0: no collision yet.
    assert not events.robot_pedestrian[0, 0]
    for _ in range(2):
        events = world.step(drive)
    assert events.robot_pedestrian[0, 0] and events.robot_pedestrian_index[0, 0] == 0
    assert events.robot_obstacle[0, 1]  # touches the polygon edge
    assert events.robot_obstacle[0, 2]  # drove into the circle
    assert not events.robot_robot.any()


def test_robot_robot_collision_and_parking():
    scene = Scene(robots=[RobotSpec((0.0, 0.0), (5, 0)), RobotSpec((0.4, 0.0), (-5, 0), heading=np.pi)])
    world = World([scene])
    events = world.step(np.array([[[0.6, 0.0], [0.6, 0.0]]]))
    assert events.robot_robot[0].all()
    world.park_robots(np.array([[False, True]]))
    events = world.step(np.array([[[0.0, 0.0], [0.6, 0.0]]]))
    assert not events.robot_robot.any()
    np.testing.assert_allclose(world.state.robots.velocity[0, 1], 0.0)


def test_goal_modes():
    scene = Scene(
        bounds=(0, 0, 11, 11),
        pedestrians=[
            PedestrianSpec((2.0, 2.0), (6.0, 2.0), "constant-velocity", on_goal=GoalMode.STOP),
            PedestrianSpec((2.0, 5.0), (6.0, 5.0), "constant-velocity", on_goal=GoalMode.RETURN),
            PedestrianSpec((2.0, 8.0), (6.0, 8.0), "constant-velocity", on_goal=GoalMode.NEW_GOAL),
        ],
    )
    world = World([scene], seed=3)
    arrivals = np.zeros(3, int)
    for _ in range(100):
        arrivals += world.step().pedestrian_arrived[0]
    p = world.state.pedestrians
    assert np.linalg.norm(p.position[0, 0] - [6.0, 2.0]) < 0.3
    np.testing.assert_allclose(p.goal[0, 1], [2.0, 5.0])  # walking back to its start
    assert np.linalg.norm(p.goal[0, 2] - [6.0, 8.0]) > 1.0  # took a new goal
    assert np.linalg.norm(p.goal[0, 2] - p.start[0, 2]) >= 3.0
    assert arrivals[1] == 1 and arrivals[2] == 1


def test_mixed_counts_are_padded_and_batched_equals_single():
    scenes = [
        Scene(pedestrians=[PedestrianSpec((0, 0), (5, 0), "constant-velocity")], robots=[RobotSpec((0, 3), (5, 3))]),
        Scene(
            pedestrians=[PedestrianSpec((0, 0), (0, 5), "constant-velocity"), PedestrianSpec((3, 0), (3, 5), "static")],
            robots=[RobotSpec((0, -3), (5, -3)), RobotSpec((0, -5), (5, -5))],
        ),
    ]
    import copy

    batch = World(copy.deepcopy(scenes), seed=1)
    assert batch.state.pedestrians.position.shape == (2, 2, 2)
    assert not batch.state.pedestrians.valid[0, 1]
    singles = [
        World([copy.deepcopy(s)], rngs=[r])
        for s, r in zip(scenes, World(copy.deepcopy(scenes), seed=1).rngs, strict=True)
    ]
    for _ in range(20):
        batch.step(np.tile([0.4, 0.1], (2, 2, 1)))
        for single in singles:
            single.step(np.tile([0.4, 0.1], (1, single.state.robots.count, 1)))
    np.testing.assert_array_equal(batch.state.pedestrians.position[0, :1], singles[0].state.pedestrians.position[0])
    np.testing.assert_array_equal(batch.state.pedestrians.position[1], singles[1].state.pedestrians.position[0])
    np.testing.assert_array_equal(batch.state.robots.position[1], singles[1].state.robots.position[0])


def test_unknown_strategy_lists_known():
    from pedsimkit.errors import PluginError

    scene = Scene(pedestrians=[PedestrianSpec((0, 0), (5, 0), "orcaa")])
    with pytest.raises(PluginError, match=r"unknown behavior 'orcaa'.*known: .*constant-velocity"):
        World([scene])
