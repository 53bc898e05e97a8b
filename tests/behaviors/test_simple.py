"""``constant-velocity`` and ``static``: CrowdNav's non-cooperative walker and a standing pedestrian."""

from __future__ import annotations

import numpy as np

from pedsimkit.core import PedestrianSpec, RobotSpec, Scene, World, WorldConfig


def _world(behavior: str) -> World:
    scene = Scene(
        pedestrians=[
            PedestrianSpec((1.0, 1.0), (7.0, 1.0), behavior, max_speed=0.5),
            PedestrianSpec((4.0, 1.05), (4.0, 1.05), "static"),  # right in its way
            PedestrianSpec((1.0, 4.0), (1.0, 4.3), behavior, max_speed=1.0),
        ],
        robots=[RobotSpec((2.5, 1.0), (2.5, 6.0))],
        polygons=[np.array([(5.5, 0.5), (6.0, 0.5), (6.0, 1.5), (5.5, 1.5)])],
        bounds=(0.0, 0.0, 8.0, 8.0),
    )
    return World([scene], config=WorldConfig(dt=0.1), seed=0)


def _decide(world: World, name: str) -> np.ndarray:
    st = world.state
    return world.behaviors[name].compute_velocities(st, st.strategy_mask(name), world.context)


def test_constant_velocity_walks_straight_at_max_speed() -> None:
    world = _world("constant-velocity")
    out = _decide(world, "constant-velocity")
    np.testing.assert_allclose(out[0, 0], (0.5, 0.0))
    # 0.3 m from its goal at dt 0.1: slowed to 0.3 / 0.1 = 3 m/s > 1 m/s, so max speed still.
    np.testing.assert_allclose(out[0, 2], (0.0, 1.0))


def test_constant_velocity_ignores_everyone_and_does_not_overshoot() -> None:
    world = _world("constant-velocity")
    world.config.pedestrian_goal_tolerance = 1e-6  # keep walking to the very point
    for _ in range(200):
        world.step()
    p = world.state.pedestrians
    # Straight through the robot, the standing pedestrian and the box, to the goal exactly.
    np.testing.assert_allclose(p.position[0, 0], (7.0, 1.0), atol=1e-12)
    np.testing.assert_allclose(p.position[0, 2], (1.0, 4.3), atol=1e-12)
    np.testing.assert_allclose(_decide(world, "constant-velocity")[0, [0, 2]], 0.0, atol=1e-12)


def test_static_stands_still() -> None:
    world = _world("static")
    start = world.state.pedestrians.position.copy()
    np.testing.assert_array_equal(_decide(world, "static"), 0.0)
    for _ in range(20):
        world.step()
    np.testing.assert_array_equal(world.state.pedestrians.position, start)
