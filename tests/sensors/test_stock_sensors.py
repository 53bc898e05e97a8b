"""``sensor-map``, ``ped-map`` and ``goal`` on hand-built worlds; registration and settings errors."""

from __future__ import annotations

import re

import numpy as np
import pytest
from _sensor_helpers import box, scene, world

from pedsimkit.core.plugins import get_registry
from pedsimkit.core.scenarios import make_scene
from pedsimkit.errors import ConfigError
from pedsimkit.sensors import Laser, MapGeometry, PedestrianMap, SensorMap, TargetPose
from pedsimkit.sensors.maps import rasterize_sensor_map

FOOTPRINT = (slice(23, 25), slice(23, 25))


def test_registered_under_the_env_names():
    reg = get_registry()
    for name, key, shape in [
        ("laser", "laser", (960,)),
        ("sensor-map", "sensor_map", (1, 48, 48)),
        ("ped-map", "ped_map", (3, 48, 48)),
        ("goal", "goal", (3,)),
    ]:
        sensor = reg.sensor(name)
        assert sensor.spec().key == key and sensor.spec().shape == shape
        assert reg.info("sensor", name).distribution == "pedsimkit"


def test_sensor_map_of_a_known_wall():
    # A wall 1.55 m ahead across the whole map: row floor((3 - 1.55) / 0.125) = 11 fully marked.
    w = world(scene(polygons=[box(1.55, -8.0, 2.5, 8.0)]))
    sm = SensorMap()
    m = sm.observe(w.state, w.context)
    assert m.shape == (1, 1, 1, 48, 48) and m.dtype == np.float32
    expected = np.zeros((48, 48), np.float32)
    expected[11, :] = 1.0
    expected[FOOTPRINT] = 1.0
    assert np.array_equal(m[0, 0, 0], expected)
    ends = sm.debug_info()["end_points"]
    assert ends.shape == (1, 1, 960, 2)


def test_sensor_map_footprint_only_in_open_space_and_parked_robots_blank():
    w = world(scene(robots=[((0.0, 0.0), 0.3), ((5.0, 5.0), 0.0)]))
    w.park_robots(np.array([[False, True]]))
    m = SensorMap().observe(w.state, w.context)
    expected = np.zeros((48, 48), np.float32)
    expected[FOOTPRINT] = 1.0
    assert np.array_equal(m[0, 0, 0], expected)
    assert not m[0, 1].any()
    assert not SensorMap({"footprint": False}).observe(w.state, w.context).any()


def test_sensor_map_sees_robots_and_legs_but_map_stops_at_its_edge():
    # Another robot ahead-left; a pedestrian's legs 2 m ahead; a wall 4 m ahead lies off the map.
    s = scene(
        robots=[((0.0, 0.0), 0.0), ((0.5, 1.3), 0.0)],
        pedestrians=[((2.0, -0.5), (6.0, -0.5))],
        polygons=[box(4.0, -8.0, 5.0, 8.0)],
    )
    w = world(s)
    m = SensorMap().observe(w.state, w.context)[0, 0, 0]
    # Nearest surface point of each disc as seen from the robot: centre minus radius towards the robot.
    discs = np.array([[0.5, 1.3, 0.17], [2.0, -0.31, 0.1], [2.0, -0.69, 0.1]])
    centres = discs[:, :2]
    nearest = centres - discs[:, 2:] * centres / np.linalg.norm(centres, axis=-1, keepdims=True)
    rows, cols = MapGeometry().cell_of(nearest)
    assert (rows.tolist(), cols.tolist()) == ([20, 8, 8], [14, 26, 29])
    assert m[rows, cols].tolist() == [1.0, 1.0, 1.0]
    assert m[:4].sum() == 0.0  # nothing beyond 2.5 m ahead: the wall lies beyond the map
    # The scan stops at the map's reach, yet gives the map a full 10 m scan gives.
    full = Laser()
    ranges = full.observe(w.state, w.context)[0, 0].astype(np.float64)
    pts = full.scanner.points_robot_frame(ranges[None, None])[0]
    by_hand = rasterize_sensor_map(pts, ranges[None] < 10.0)[0, 0]
    assert np.array_equal(m, by_hand)


def test_pedestrian_map_from_ground_truth():
    # Robot at (1, 2) facing +y; pedestrian at (0.3, 3.1): 1.1 m ahead, 0.7 m left -> cell (15, 18).
    s = scene(robots=[((1.0, 2.0), np.pi / 2), ((2.5, 2.0), 0.0)], pedestrians=[((0.3, 3.1), (5.0, 3.1))])
    w = world(s)
    w.state.pedestrians.velocity[0, 0] = (0.3, 0.0)  # world +x = the robot's right
    pm = PedestrianMap()
    m = pm.observe(w.state, w.context)
    assert m.shape == (1, 2, 3, 48, 48)
    centres = MapGeometry().cell_centers()
    covered = np.linalg.norm(centres - [1.1, 0.7], axis=-1) <= 0.3
    assert covered[15, 18]
    assert np.array_equal(m[0, 0, 0] == 1.0, covered)
    assert np.allclose(m[0, 0, 1][covered], 0.0, atol=1e-6)
    assert np.allclose(m[0, 0, 2][covered], -0.6)
    # Other robots are not pedestrians: robot 0, 1.5 m behind robot 1, is not in robot 1's map.
    seen_from_1 = np.linalg.norm(centres - [-2.2, 1.1], axis=-1) <= 0.3
    assert np.array_equal(m[0, 1, 0] == 1.0, seen_from_1)
    # Relative velocity: minus the robot's own velocity, scaled by 1.1 m/s by default.
    w.state.robots.velocity[0, 0] = (0.0, 0.2)
    rel = PedestrianMap({"velocity": "relative"}).observe(w.state, w.context)
    assert np.allclose(rel[0, 0, 1][covered], -0.2 / 1.1)
    assert np.allclose(rel[0, 0, 2][covered], -0.3 / 1.1)


def test_pedestrian_map_can_draw_the_other_robots():
    # Robot 0 at (1, 2) facing +y, robot 1 at (2.5, 2) facing +x, no pedestrians.
    s = scene(robots=[((1.0, 2.0), np.pi / 2), ((2.5, 2.0), 0.0)])
    w = world(s)
    w.state.robots.velocity[0, 0] = (0.0, 0.2)  # robot 0 walks world +y: robot 1's left
    assert not PedestrianMap().observe(w.state, w.context).any()  # the paper's map: people only
    m = PedestrianMap({"robots": True}).observe(w.state, w.context)
    centres = MapGeometry().cell_centers()
    # Robot 1 sees robot 0 1.5 m behind, with its body radius (0.17 m) and velocity (0, 0.2) / 0.5.
    behind = np.linalg.norm(centres - [-1.5, 0.0], axis=-1) <= 0.17
    behind[MapGeometry().cell_of(np.array([-1.5, 0.0]))] = True  # the cell holding the centre, always
    assert np.array_equal(m[0, 1, 0] == 1.0, behind)
    assert np.allclose(m[0, 1, 1][behind], 0.0, atol=1e-6) and np.allclose(m[0, 1, 2][behind], 0.4)
    # Robot 0 sees robot 1 1.5 m to its right, standing; never itself.
    right = np.linalg.norm(centres - [0.0, -1.5], axis=-1) <= 0.17
    right[MapGeometry().cell_of(np.array([0.0, -1.5]))] = True
    assert np.array_equal(m[0, 0, 0] == 1.0, right)
    assert not m[0, 0, 1:].any()
    # A parked robot is seen by nobody.
    w.state.robots.active[0, 0] = False
    assert not PedestrianMap({"robots": True}).observe(w.state, w.context)[0, 1].any()


def test_tracker_field_of_view_range_and_drops():
    s = scene(pedestrians=[((2.0, 0.3), (2.0, 5.0)), ((-2.0, 0.0), (-2.0, 5.0)), ((0.4, 2.7), (5.0, 5.0))])
    w = world(s)
    ahead = PedestrianMap({"tracker": {"fov_deg": 180}}).observe(w.state, w.context)[0, 0, 0]
    truth = PedestrianMap().observe(w.state, w.context)[0, 0, 0]
    geometry = MapGeometry()
    behind = geometry.cell_of(np.array([-2.0, 0.0]))
    assert truth[behind] == 1.0 and ahead[behind] == 0.0
    near = PedestrianMap({"tracker": {"max_range": 2.5}}).observe(w.state, w.context)[0, 0, 0]
    far = geometry.cell_of(np.array([0.4, 2.7]))
    assert truth[far] == 1.0 and near[far] == 0.0 and near[geometry.cell_of(np.array([2.0, 0.3]))] == 1.0
    assert not PedestrianMap({"tracker": {"drop_probability": 1.0}}).observe(w.state, w.context).any()
    debug = PedestrianMap({"tracker": {"fov_deg": 180}})
    debug.observe(w.state, w.context)
    tracks = debug.debug_info()["tracks"]
    assert tracks.shape == (1, 1, 3, 2) and np.isnan(tracks[0, 0, 1]).all()


def test_tracker_noise_is_seeded():
    s = scene(pedestrians=[((2.0, 0.3), (2.0, 5.0)), ((1.0, -1.2), (4.0, 5.0))])
    params = {"tracker": {"position_noise_std": 0.2, "velocity_noise_std": 0.1, "drop_probability": 0.3}}

    def observe(seed: int, times: int = 1) -> np.ndarray:
        w = world(s, seed=seed)
        w.state.pedestrians.velocity[0] = (0.2, 0.1)
        pm = PedestrianMap(params)
        return np.stack([pm.observe(w.state, w.context) for _ in range(times)])

    a, b = observe(5, 3), observe(5, 3)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[0], a[1])
    assert not np.array_equal(a, observe(6, 3))


def test_target_pose_in_robot_frame():
    s = scene(robots=[((1.0, 1.0), np.pi / 2), ((-3.0, 0.0), 0.0)])
    s.robots[0].goal, s.robots[0].goal_heading = (1.0, 3.0), 0.0
    s.robots[1].goal, s.robots[1].goal_heading = (-4.0, 1.0), np.pi / 4
    w = world(s, scene())
    g = TargetPose().observe(w.state, w.context)
    assert g.shape == (2, 2, 3) and g.dtype == np.float32
    assert np.allclose(g[0, 0], [2.0, 0.0, -np.pi / 2], atol=1e-6)
    assert np.allclose(g[0, 1], [-1.0, 1.0, np.pi / 4], atol=1e-6)
    assert np.all(g[1, 1] == 0.0)  # padding slot


def test_same_seed_same_observations_and_batch_equals_single_envs():
    params = {
        "laser": {"noise_std": 0.03},
        "sensor-map": {"laser": {"noise_std": 0.03}, "inflation_radius": 0.1},
        "ped-map": {"tracker": {"position_noise_std": 0.1, "drop_probability": 0.2}},
        "goal": {},
    }
    rng = np.random.default_rng(1)
    scenes = [make_scene(name, rng, "static") for name in ("random", "circular", "corridor", "random")]
    seeds = np.random.SeedSequence(9).spawn(len(scenes))
    reg = get_registry()

    def run(scene_list, seed_list):
        w = world(*scene_list, rngs=[np.random.default_rng(s) for s in seed_list])
        w.state.pedestrians.velocity[..., 0] = 0.2  # walking legs and non-zero map velocities
        sensors = {name: reg.sensor(name, p) for name, p in params.items()}
        return [{name: s.observe(w.state, w.context) for name, s in sensors.items()} for _ in range(2)]

    batch = run(scenes, seeds)
    again = run(scenes, seeds)
    for step_a, step_b in zip(batch, again, strict=True):
        for name in params:
            assert np.array_equal(step_a[name], step_b[name]), name
    assert not np.array_equal(batch[0]["laser"], batch[1]["laser"])  # noise differs between steps
    for e, sc in enumerate(scenes):
        single = run([sc], [seeds[e]])
        r = len(sc.robots)
        for step_b, step_s in zip(batch, single, strict=True):
            for name in params:
                assert np.array_equal(step_b[name][e, :r], step_s[name][0, :r]), (name, e)


@pytest.mark.parametrize(
    ("name", "params", "setting"),
    [
        ("laser", {"beams": 0}, "beams"),
        ("laser", {"max_range": -1.0}, "max_range"),
        ("laser", {"fov_deg": float("nan")}, "fov_deg"),
        ("laser", {"min_range": 12.0}, "min_range: Value error, must be below max_range (10.0), got 12.0"),
        ("laser", {"legs": {"radius": 0.0}}, "legs.radius"),
        ("laser", {"beam": 10}, "beam"),
        ("sensor-map", {"map": {"size": 0}}, "map.size"),
        ("sensor-map", {"map": {"center": (4.0, 0.0)}}, "puts the robot outside the 6 m map"),
        ("sensor-map", {"laser": {"beams": -3}}, "laser.beams"),
        ("sensor-map", {"inflation_radius": -0.1}, "inflation_radius"),
        ("ped-map", {"tracker": {"drop_probability": 2.0}}, "tracker.drop_probability"),
        ("ped-map", {"map": {"resolution": 0.0}}, "map.resolution"),
        ("ped-map", {"velocity": "sideways"}, "velocity"),
        ("goal", {"scale": 1.0}, "scale"),
    ],
)
def test_bad_settings_raise_config_error_naming_the_setting(name, params, setting):
    cls = {"laser": Laser, "sensor-map": SensorMap, "ped-map": PedestrianMap, "goal": TargetPose}[name]
    with pytest.raises(ConfigError, match=re.escape(setting)) as direct:
        cls(params)
    assert str(direct.value).startswith(f"sensor {name!r}: ")
    with pytest.raises(ConfigError, match=re.escape(setting)):
        get_registry().sensor(name, params)
