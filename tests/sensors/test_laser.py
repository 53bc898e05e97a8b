"""The ``laser`` sensor against hand-computed ranges."""

from __future__ import annotations

import numpy as np
import pytest
from _sensor_helpers import box, scene, world

from pedsimkit.core.state import PedestrianState
from pedsimkit.sensors import Laser, LegParams, leg_centers


def beam_angles(laser: Laser) -> np.ndarray:
    return laser.scanner.beam_angles


def ray_circle(angles: np.ndarray, cx: float, cy: float, r: float) -> np.ndarray:
    """Distance along rays from the origin at ``angles`` to the disc (inf when missed)."""
    u = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    b = u @ np.array([cx, cy])
    disc = b * b - (cx * cx + cy * cy - r * r)
    t = b - np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc >= 0.0) & (b > 0.0), t, np.inf)


def test_beam_layout_defaults():
    laser = Laser()
    a = beam_angles(laser)
    assert laser.spec().key == "laser" and laser.spec().shape == (960,)
    assert a.shape == (960,)
    assert a[0] == pytest.approx(-np.pi / 2) and a[-1] == pytest.approx(np.pi / 2)
    assert np.allclose(np.diff(a), np.pi / 959)
    full = beam_angles(Laser({"fov_deg": 360, "beams": 8}))
    assert np.allclose(full, -np.pi + np.arange(8) * np.pi / 4)
    assert np.allclose(beam_angles(Laser({"beams": 1})), [0.0])


def test_wall_at_known_distance():
    w = world(scene(polygons=[box(3.0, -5.0, 4.0, 5.0)]))
    laser = Laser()
    ranges = laser.observe(w.state, w.context)[0, 0]
    a = beam_angles(laser)
    hits_face = np.abs(3.0 * np.tan(a)) <= 5.0
    expected = np.where(hits_face, 3.0 / np.cos(a), 10.0)
    assert np.allclose(ranges, expected, atol=1e-5)
    assert ranges.dtype == np.float32


def test_robot_heading_and_mount_offset():
    # Robot facing +y with the wall 3 m above it; the laser is mounted 0.2 m ahead, yawed 10 degrees left.
    w = world(scene(robots=[((0.0, 0.0), np.pi / 2)], polygons=[box(-20.0, 3.0, 20.0, 4.0)]))
    laser = Laser({"mount": (0.2, 0.0, 10.0)})
    ranges = laser.observe(w.state, w.context)[0, 0]
    world_angles = np.pi / 2 + np.deg2rad(10.0) + beam_angles(laser)
    expected = 2.8 / np.sin(world_angles)
    expected = np.where((expected > 0) & (expected <= 10.0), expected, 10.0)
    assert np.allclose(ranges, expected, atol=1e-5)
    ends = laser.debug_info()["end_points"][0, 0]
    on_wall = ranges < 10.0
    assert np.allclose(ends[on_wall, 1], 3.0, atol=1e-5)


def test_circle_obstacle():
    w = world(scene(circles=[(5.0, 1.0, 1.0)]))
    laser = Laser()
    ranges = laser.observe(w.state, w.context)[0, 0]
    expected = np.minimum(ray_circle(beam_angles(laser), 5.0, 1.0, 1.0), 10.0)
    assert np.allclose(ranges, expected, atol=1e-5)
    assert (ranges < 10.0).sum() > 20


def test_nothing_in_range_reads_max_range():
    w = world(scene(polygons=[box(12.0, -1.0, 13.0, 1.0)]))
    ranges = Laser().observe(w.state, w.context)
    assert np.all(ranges == 10.0)


def test_room_walls_seen_from_inside():
    w = world(scene(robots=[((2.0, 5.0), 0.0)], bounds=(0.0, 0.0, 11.0, 11.0)))
    laser = Laser({"fov_deg": 360, "beams": 720})
    ranges = laser.observe(w.state, w.context)[0, 0]
    a = beam_angles(laser)
    u = np.stack([np.cos(a), np.sin(a)], axis=-1)
    with np.errstate(divide="ignore"):
        tx = np.where(u[:, 0] > 0, 9.0 / u[:, 0], np.where(u[:, 0] < 0, -2.0 / u[:, 0], np.inf))
        ty = np.where(u[:, 1] > 0, 6.0 / u[:, 1], np.where(u[:, 1] < 0, -5.0 / u[:, 1], np.inf))
    assert np.allclose(ranges, np.minimum(np.minimum(tx, ty), 10.0), atol=1e-5)


def test_field_of_view_edges():
    # 90 degrees, 91 beams one degree apart: beam 0 at -45 deg, beam 90 at +45 deg.
    laser = Laser({"fov_deg": 90, "beams": 91})
    inside = [(4.0 * np.cos(np.deg2rad(d)), 4.0 * np.sin(np.deg2rad(d)), 0.05) for d in (-45.0, 45.0)]
    outside = [(4.0 * np.cos(np.deg2rad(d)), 4.0 * np.sin(np.deg2rad(d)), 0.05) for d in (-47.0, 47.0, 180.0)]
    w = world(scene(circles=inside + outside))
    ranges = laser.observe(w.state, w.context)[0, 0]
    assert ranges[0] == pytest.approx(3.95, abs=1e-5)
    assert ranges[90] == pytest.approx(3.95, abs=1e-5)
    assert np.all(ranges[1:90] == 10.0)


def test_standing_pedestrian_shows_two_legs_side_by_side():
    # 4 m ahead, facing its goal straight away from the robot (+x): legs 0.38 m apart across x.
    w = world(scene(pedestrians=[((4.0, 0.0), (8.0, 0.0))]))
    laser = Laser()
    ranges = laser.observe(w.state, w.context)[0, 0]
    legs = laser.debug_info()["legs"]
    assert legs.shape == (1, 1, 2, 2)
    assert np.allclose(legs[0, 0], [[4.0, 0.19], [4.0, -0.19]])  # left leg, right leg
    a = beam_angles(laser)
    expected = np.minimum(np.minimum(ray_circle(a, 4.0, 0.19, 0.1), ray_circle(a, 4.0, -0.19, 0.1)), 10.0)
    assert np.allclose(ranges, expected, atol=1e-5)
    # Two separate groups of returns at the bearings of the two legs, nearest range 3.9 m in front.
    hit = np.flatnonzero(ranges < 10.0)
    groups = np.split(hit, np.flatnonzero(np.diff(hit) > 1) + 1)
    assert len(groups) == 2
    bearings = sorted(np.mean(a[g]) for g in groups)
    assert bearings[0] == pytest.approx(-np.arctan2(0.19, 4.0), abs=0.005)
    assert bearings[1] == pytest.approx(np.arctan2(0.19, 4.0), abs=0.005)
    assert ranges.min() == pytest.approx(np.hypot(4.0, 0.19) - 0.1, abs=2e-3)
    # Seen side-on (walking across the beams), the two legs line up along the beam: one group.
    w = world(scene(pedestrians=[((4.0, 0.0), (4.0, 6.0))]))
    ranges = laser.observe(w.state, w.context)[0, 0]
    assert np.allclose(laser.debug_info()["legs"][0, 0], [[3.81, 0.0], [4.19, 0.0]])
    assert ranges.min() == pytest.approx(3.71, abs=1e-3)  # no beam points exactly at 0 deg


def test_pedestrian_as_disc_or_invisible():
    w = world(scene(pedestrians=[((4.0, 0.0), (4.0, 6.0))]))
    disc = Laser({"pedestrians": "disc"}).observe(w.state, w.context)[0, 0]
    assert disc.min() == pytest.approx(3.7, abs=2e-4)  # body radius 0.3; no beam exactly at 0 deg
    assert np.all(Laser({"pedestrians": "none"}).observe(w.state, w.context) == 10.0)


def _peds(position, velocity, goal, phase) -> PedestrianState:
    n = len(position)
    return PedestrianState(
        position=np.array([position], float),
        velocity=np.array([velocity], float),
        goal=np.array([goal], float),
        start=np.array([position], float),
        radius=np.full((1, n), 0.3),
        max_speed=np.full((1, n), 0.5),
        valid=np.ones((1, n), bool),
        strategy=np.zeros((1, n), np.int64),
        goal_mode=np.zeros((1, n), np.int64),
        gait_phase=np.array([phase], float),
    )


def test_legs_swing_with_speed_and_gait_phase():
    legs = LegParams()
    # Walking along +x at 0.5 m/s, quarter cycle: left leg 0.15 m ahead, right leg 0.15 m behind.
    p = _peds([(1.0, 1.0)], [(0.5, 0.0)], [(-5.0, 0.0)], [np.pi / 2])
    c = leg_centers(p, legs)[0, 0]
    assert np.allclose(c, [[1.15, 1.19], [0.85, 0.81]])
    # Same walker half a cycle later: legs swapped along the walking direction.
    p.gait_phase[:] = 3 * np.pi / 2
    assert np.allclose(leg_centers(p, legs)[0, 0], [[0.85, 1.19], [1.15, 0.81]])
    # Fast walker: the swing is capped at max_swing; walking direction from velocity (+y), not the goal.
    p = _peds([(0.0, 0.0)], [(0.0, 2.0)], [(5.0, 0.0)], [np.pi / 2])
    assert np.allclose(leg_centers(p, legs)[0, 0], [[-0.19, 0.25], [0.19, -0.25]])
    # Standing at its goal: +x, legs side by side whatever the phase.
    p = _peds([(0.0, 0.0)], [(0.0, 0.0)], [(0.0, 0.0)], [1.0])
    assert np.allclose(leg_centers(p, legs)[0, 0], [[0.0, 0.19], [0.0, -0.19]])


def test_other_robots_seen_parked_and_padding_read_max_range():
    s = scene(robots=[((0.0, 0.0), 0.0), ((3.0, 0.0), np.pi)])
    w = world(s, scene(robots=[((0.0, 0.0), 0.0)]))
    laser = Laser()
    ranges = laser.observe(w.state, w.context)
    assert ranges.shape == (2, 2, 960)
    assert ranges[0, 0].min() == pytest.approx(3.0 - 0.17, abs=1e-4)
    assert ranges[0, 1].min() == pytest.approx(3.0 - 0.17, abs=1e-4)
    assert np.all(ranges[1, 1] == 10.0)  # padding slot
    w.park_robots(np.array([[False, True], [False, False]]))
    ranges = laser.observe(w.state, w.context)
    assert np.all(ranges[0, 0] == 10.0)  # the parked robot is no longer seen ...
    assert np.all(ranges[0, 1] == 10.0)  # ... and its own laser reads max range
    assert np.all(Laser({"see_robots": False}).observe(w.state, w.context) == 10.0)


def test_min_range_clips_near_hits():
    w = world(scene(circles=[(0.5, 0.0, 0.1)]))
    ranges = Laser({"min_range": 0.45}).observe(w.state, w.context)[0, 0]
    assert ranges.min() == pytest.approx(0.45)
    assert ranges.max() == 10.0


def test_noise_is_seeded_per_environment_and_only_on_returns():
    s1 = scene(polygons=[box(3.0, -5.0, 4.0, 5.0)], pedestrians=[((2.0, 1.0), (2.0, 4.0))])
    s2 = scene(robots=[((0.0, 0.0), 0.5), ((-2.0, 0.0), 0.0)], circles=[(4.0, 0.0, 1.0)])
    laser = Laser({"noise_std": 0.05})

    def first_scan(seed: int) -> np.ndarray:
        w = world(s1, s2, seed=seed)
        return laser.observe(w.state, w.context)

    a = first_scan(3)
    w = world(s1, s2, seed=3)
    b = laser.observe(w.state, w.context)
    c = laser.observe(w.state, w.context)  # the generators moved on
    d = first_scan(4)
    assert np.array_equal(a, b) and not np.array_equal(b, c) and not np.array_equal(a, d)
    clean = Laser().observe(w.state, w.context)
    returned = clean < 10.0
    assert np.all(b[~returned] == 10.0)
    err = (b - clean)[returned]
    assert 0.03 < err.std() < 0.07


def test_batch_equals_one_environment_at_a_time():
    scenes = [
        scene(
            polygons=[box(3.0, -5.0, 4.0, 5.0)],
            pedestrians=[((2.0, 1.0), (2.0, 4.0)), ((2.0, -1.0), (0.0, 0.0))],
        ),
        scene(
            robots=[((0.0, 0.0), 0.5), ((-2.0, 0.0), 0.0)],
            circles=[(4.0, 0.0, 1.0)],
            bounds=(-5.0, -5.0, 8.0, 8.0),
        ),
        scene(robots=[((1.0, 1.0), -2.0)], pedestrians=[((0.0, 2.0), (3.0, 3.0))]),
    ]
    laser = Laser({"noise_std": 0.02})
    seeds = np.random.SeedSequence(11).spawn(3)
    batch = world(*scenes, rngs=[np.random.default_rng(s) for s in seeds])
    # Walk the pedestrians so the legs swing.
    batch.state.pedestrians.velocity[:, :, 0] = 0.3
    out = [laser.observe(batch.state, batch.context) for _ in range(2)]  # two calls: the streams move on
    for e, sc in enumerate(scenes):
        single = world(sc, rngs=[np.random.default_rng(seeds[e])])
        n = len(sc.pedestrians)
        single.state.pedestrians.velocity[:, :n, 0] = 0.3
        r = len(sc.robots)
        for step in range(2):
            one = laser.observe(single.state, single.context)
            assert np.array_equal(out[step][e, :r], one[0, :r])


def test_debug_info_shapes():
    w = world(scene(pedestrians=[((4.0, 2.0), (4.0, 6.0)), ((-3.0, 2.0), (0.0, 0.0))]))
    laser = Laser({"beams": 30})
    laser.observe(w.state, w.context)
    info = laser.debug_info()
    assert info["end_points"].shape == (1, 1, 30, 2)
    assert info["legs"].shape == (1, 2, 2, 2)
