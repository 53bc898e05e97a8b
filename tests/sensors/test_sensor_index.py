"""Sensors that look at the pedestrians near a robot read them from the world's neighbour index: on a
large random scene their output equals, bit for bit, the output computed over every pedestrian (the
way these sensors worked before the index, restated here as the reference)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from pedsimkit.core import PedestrianSpec, RobotSpec, Scene, World
from pedsimkit.core.state import WorldState
from pedsimkit.sensors.laser import Laser, LaserScanner
from pedsimkit.sensors.maps import rasterize_pedestrian_map, rotate_to_robot_frame, to_robot_frame
from pedsimkit.sensors.ped_map import PedestrianMap
from pedsimkit.sensors.privileged import CrowdState


def _large_world(seed: int = 3) -> World:
    """Two environments of 2,500 and 1,600 pedestrians over 50-60 m, dense around the robots, with
    absent pedestrians, mixed radii, random velocities, three robots (one parked) and padding."""
    rng = np.random.default_rng(seed)
    scenes = []
    for side, n_robots in ((50, 3), (40, 2)):
        starts = [(1.2 * x, 1.2 * y) for x in range(side) for y in range(side)]
        peds = [PedestrianSpec(s, (0.0, 0.0), "static", radius=float(rng.uniform(0.2, 0.35))) for s in starts]
        robots = [RobotSpec((-5.0 - 2 * k, -5.0), (0.0, 0.0), radius=0.17) for k in range(n_robots)]
        scenes.append(Scene(pedestrians=peds, robots=robots))
    world = World(scenes, seed=seed)
    st = world.state
    p, r = st.pedestrians, st.robots
    # Anywhere, overlapping or not (sensors do not care): a dense cluster and a wide field.
    cluster = rng.random(p.valid.shape) < 0.3
    p.position[:] = np.where(cluster[..., None], rng.normal(25.0, 3.0, p.position.shape), p.position)
    p.velocity[:] = rng.uniform(-1.5, 1.5, p.velocity.shape)
    p.valid &= rng.random(p.valid.shape) < 0.9
    r.position[:] = rng.normal(25.0, 4.0, r.position.shape)
    r.position[0, 2] = (70.0, -20.0)  # outside the crowd's box
    r.heading[:] = rng.uniform(-np.pi, np.pi, r.heading.shape)
    r.velocity[:] = rng.uniform(-0.6, 0.6, r.velocity.shape)
    world.park_robots(np.array([[False, True, False], [False, False, False]]))
    return world


def _reference_ped_map(sensor: PedestrianMap, st: WorldState) -> np.ndarray:
    """Every valid pedestrian, in every present robot's frame, painted (the sensor before the index)."""
    p, r = st.pedestrians, st.robots
    e, n_robots = r.valid.shape
    n = p.valid.shape[1]
    positions = to_robot_frame(p.position[:, None], r.position, r.heading)
    world_velocity = np.broadcast_to(p.velocity[:, None], (e, n_robots, n, 2))
    if sensor.params.velocity == "relative":
        world_velocity = world_velocity - r.velocity[:, :, None, :]
    velocities = rotate_to_robot_frame(world_velocity, r.heading)
    seen = p.valid[:, None, :] & r.present[:, :, None]
    radius: Any = sensor.params.disc_radius
    if radius is None:
        radius = np.broadcast_to(p.radius[:, None], (e, n_robots, n)).reshape(e * n_robots, n)
    maps = rasterize_pedestrian_map(
        positions.reshape(e * n_robots, n, 2),
        velocities.reshape(e * n_robots, n, 2),
        seen.reshape(e * n_robots, n),
        sensor.geometry,
        radius,
        sensor.velocity_scale,
    )
    return maps.reshape(e, n_robots, *maps.shape[1:])


@pytest.mark.parametrize(
    "params",
    [
        {},
        {"velocity": "relative", "map": {"size": 40, "resolution": 0.2, "center": [1.5, -0.5], "orientation": "ros"}},
        {"disc_radius": 0.6, "map": {"size": 64, "resolution": 0.25}},
    ],
)
def test_ped_map_equals_the_map_over_every_pedestrian(params: dict[str, Any]) -> None:
    world = _large_world()
    sensor = PedestrianMap(params)
    got = sensor.observe(world.state, world.context)
    expected = _reference_ped_map(sensor, world.state)
    assert np.array_equal(got, expected)
    assert (got[:, :, 0].sum(axis=(-1, -2)) > 20).sum() >= 3  # crowded maps, not empty ones
    tracks = sensor.debug_info()["tracks"]  # every valid pedestrian, as before
    assert tracks.shape == (2, 3, 2500, 2)
    assert np.array_equal(
        np.isfinite(tracks[..., 0]), world.state.pedestrians.valid[:, None] & world.state.robots.present[..., None]
    )


@pytest.mark.parametrize("neighbors", [1, 6, 40])
def test_crowd_state_lists_the_nearest_pedestrians_as_over_every_pedestrian(neighbors: int) -> None:
    world = _large_world(seed=4)
    st = world.state
    p, r = st.pedestrians, st.robots
    sensor = CrowdState({"neighbors": neighbors, "scan_beams": 0})
    got = sensor.observe(st, world.context)
    # The reference ranks every valid pedestrian (the sensor before the index).
    every = np.broadcast_to(p.valid[:, None, :], (*r.valid.shape, p.valid.shape[1]))
    listed = sensor._nearest(st, p.position, p.velocity, p.radius, every, neighbors)
    start = 7
    block = got[..., start : start + 6 * neighbors]
    expected = listed.reshape(*r.valid.shape, -1).astype(np.float32)
    expected[~r.present] = 0.0
    assert np.array_equal(block, expected)
    assert block[r.present][:, 5::6].all()  # every slot holds a pedestrian


def test_crowd_state_with_fewer_pedestrians_than_slots() -> None:
    world = _large_world(seed=5)
    st = world.state
    st.pedestrians.valid[0, :5] = True
    st.pedestrians.valid[0, 5:] = False  # five pedestrians left in environment 0
    got = CrowdState({"neighbors": 8, "scan_beams": 0}).observe(st, world.context)
    present = got[0, 0, 7 : 7 + 48].reshape(8, 6)[:, 5]
    assert present.tolist() == [1.0] * 5 + [0.0] * 3


@pytest.mark.parametrize("pedestrians", ["legs", "disc"])
def test_laser_ranges_equal_the_scan_over_every_pedestrian(pedestrians: str, monkeypatch: pytest.MonkeyPatch) -> None:
    world = _large_world(seed=6)
    st = world.state
    sensor = Laser({"pedestrians": pedestrians, "max_range": 8.0, "beams": 360})
    got = sensor.observe(st, world.context).copy()
    legs = sensor.debug_info()["legs"].copy()

    def every_pedestrian(self: LaserScanner, world: WorldState, origins: np.ndarray, cast_range: float) -> np.ndarray:
        p = world.pedestrians
        return np.where(p.valid, np.arange(p.valid.shape[1]), -1)  # all of them, as before the index

    monkeypatch.setattr(LaserScanner, "_pedestrians_in_reach", every_pedestrian)
    expected = sensor.observe(st, world.context)
    assert np.array_equal(got, expected)
    assert np.array_equal(legs, sensor.debug_info()["legs"])
    hits = got[st.robots.present] < 8.0
    assert hits.mean() > 0.2  # the crowd is in view
