"""The ``orca`` behaviour against RVO2 itself (pyrvo, RVO2 2.0.3) and on its own properties.

Reference tests build the same agents and obstacles in pyrvo and compare velocities after one step
from random states, and whole trajectories in scenes that are not chaotic (checked in the test, by
perturbing RVO2's own start). They skip when pyrvo is not installed; the property tests do not
need it.
"""

from __future__ import annotations

import math
import re
import types
from typing import Any

import numba
import numpy as np
import pytest

from pedsimkit.behaviors import orca as orca_module
from pedsimkit.behaviors.orca import Orca, OrcaParams, _build_tree, obstacle_polygons
from pedsimkit.core.geometry import circle_polygon
from pedsimkit.core.hookspecs import hookimpl
from pedsimkit.core.neighbors import NeighborIndex
from pedsimkit.core.plugins import get_registry, load_registry
from pedsimkit.core.scene import PedestrianSpec, RobotSpec, Scene
from pedsimkit.core.world import World, WorldConfig
from pedsimkit.errors import ConfigError
from pedsimkit.policies.orca_robot import OrcaRobot
from pedsimkit.testing import check_behavior

PARAMS = {"neighbor_dist": 10.0, "max_neighbors": 10, "time_horizon": 5.0, "time_horizon_obst": 5.0}
DT = 0.1


# --- helpers -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pyrvo() -> Any:
    return pytest.importorskip("pyrvo")


def _world(scenes: list[Scene], params: dict[str, Any] | None = None, dt: float = DT) -> World:
    for scene in scenes:
        scene.behavior_params = {"orca": dict(PARAMS if params is None else params)}
    return World(scenes, WorldConfig(dt=dt), seed=0)


def _random_scene(rng: np.random.Generator, n: int, obstacles: bool = True) -> Scene:
    """n pedestrians at random free, non-overlapping places; polygons, circles and walls if asked."""
    scene = Scene(bounds=(-9.0, -9.0, 9.0, 9.0) if obstacles else None)
    if obstacles:
        for _ in range(int(rng.integers(1, 4))):
            centre, size, sides = rng.uniform(-6, 6, 2), rng.uniform(0.4, 1.5), int(rng.integers(3, 6))
            scene.polygons.append(circle_polygon(centre, size, sides))
        for _ in range(int(rng.integers(0, 3))):
            x, y = rng.uniform(-6, 6, 2)
            scene.circles.append((float(x), float(y), float(rng.uniform(0.3, 1.0))))
    while len(scene.pedestrians) < n:
        p = rng.uniform(-8.5, 8.5, 2)
        if scene.obstacle_overlap(p, 0.3):
            continue
        if any(np.hypot(*(p - q.position)) < 0.6 for q in scene.pedestrians):
            continue
        scene.pedestrians.append(
            PedestrianSpec(
                position=tuple(p), goal=tuple(rng.uniform(-8, 8, 2)), behavior="orca", radius=0.3, max_speed=1.0
            )
        )
    return scene


def _rvo_sim(pyrvo: Any, world: World, env: int, params: dict[str, Any], dt: float, with_robots: bool = False) -> Any:
    """An RVO2 simulator holding environment ``env``: its valid pedestrians in order, then (if asked)
    its robots as agents, then its obstacles as :func:`obstacle_polygons` lists them."""
    st = world.state
    p, r = st.pedestrians, st.robots
    nd, mn = params["neighbor_dist"], params["max_neighbors"]
    th, tho = params["time_horizon"], params["time_horizon_obst"]
    sim = pyrvo.RVOSimulator(dt, nd, mn, th, tho, 0.3, 1.0)
    agents = [
        (p.position[env, i], p.velocity[env, i], p.radius[env, i], p.max_speed[env, i])
        for i in np.nonzero(p.valid[env])[0]
    ]
    if with_robots:
        agents += [
            (r.position[env, k], r.velocity[env, k], r.radius[env, k], 1.0) for k in np.nonzero(r.present[env])[0]
        ]
    for pos, vel, radius, vmax in agents:
        sim.add_agent(tuple(map(float, pos)), nd, mn, th, tho, float(radius), float(vmax), tuple(map(float, vel)))
    for polygon in obstacle_polygons(st.obstacles, env, 8):
        sim.add_obstacle([tuple(map(float, v)) for v in polygon])
    sim.process_obstacles()
    return sim


def _rvo_one_step(
    pyrvo: Any, world: World, preferred: np.ndarray, params: dict[str, Any], with_robots: bool = False
) -> tuple[np.ndarray, Any]:
    """RVO2's new velocities (n, 2) of environment 0's pedestrians from the world's current state."""
    sim = _rvo_sim(pyrvo, world, 0, params, world.config.dt, with_robots)
    n = int(world.state.pedestrians.valid[0].sum())
    for i in range(n):
        sim.set_agent_pref_velocity(i, tuple(map(float, preferred[0, i])))
    for k in range(n, sim.get_num_agents()):
        sim.set_agent_pref_velocity(k, sim.get_agent_velocity(k).to_tuple())
    sim.do_step()
    return np.array([sim.get_agent_velocity(i).to_tuple() for i in range(n)]), sim


def _scramble(world: World, rng: np.random.Generator, squeeze: float = 1.0, vary: bool = False) -> None:
    """Random current velocities; optionally pull everyone together (overlaps) and vary radii and speeds."""
    p = world.state.pedestrians
    angle = rng.uniform(0, 2 * np.pi, p.valid.shape)
    speed = rng.uniform(0, 1, p.valid.shape)
    p.velocity[:] = np.stack([np.cos(angle), np.sin(angle)], axis=-1) * speed[..., None]
    p.position[:] *= squeeze
    if vary:
        p.radius[:] = rng.uniform(0.2, 0.5, p.radius.shape)
        p.max_speed[:] = rng.uniform(0.5, 1.5, p.radius.shape)


def _solve(world: World) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    orca = world.behaviors["orca"]
    velocity = orca.compute_velocities(world.state, world.state.strategy_mask("orca"), world.context)
    return velocity, orca.debug_info()


def _preferred(position: np.ndarray, goal: np.ndarray, max_speed: np.ndarray, dt: float) -> np.ndarray:
    """pedsimkit's preferred velocity: at max speed toward the goal, never overshooting in one step."""
    to_goal = goal - position
    dist = np.linalg.norm(to_goal, axis=-1)
    return to_goal * (np.minimum(max_speed, dist / dt) / np.maximum(dist, 1e-12))[:, None]


def _rvo_trajectory(pyrvo: Any, world: World, starts: np.ndarray, steps: int) -> np.ndarray:
    """RVO2 positions (steps + 1, n, 2) of environment 0's pedestrians from ``starts``, at rest."""
    p = world.state.pedestrians
    n = int(p.valid[0].sum())
    goal, vmax = p.goal[0, :n], p.max_speed[0, :n]
    sim = _rvo_sim(pyrvo, world, 0, PARAMS, world.config.dt)
    for i in range(n):
        sim.set_agent_position(i, tuple(map(float, starts[i])))
        sim.set_agent_velocity(i, (0.0, 0.0))
    out = np.zeros((steps + 1, n, 2))
    out[0] = starts
    for t in range(1, steps + 1):
        preferred = _preferred(out[t - 1], goal, vmax, world.config.dt)
        for i in range(n):
            sim.set_agent_pref_velocity(i, tuple(map(float, preferred[i])))
        sim.do_step()
        out[t] = [sim.get_agent_position(i).to_tuple() for i in range(n)]
    return out


def _run(world: World, steps: int) -> np.ndarray:
    """Positions (steps + 1, N, 2) of environment 0."""
    out = [world.state.pedestrians.position[0].copy()]
    for _ in range(steps):
        world.step()
        out.append(world.state.pedestrians.position[0].copy())
    return np.array(out)


# --- plug-in and parameters -------------------------------------------------------------------


def test_registered_through_the_entry_point() -> None:
    info = get_registry().info("behavior", "orca")
    assert info.cls is Orca
    assert info.entry_point == "orca = pedsimkit.behaviors.orca"


def test_defaults_are_rvo2_example_values() -> None:
    params = Orca().params
    got = (params.neighbor_dist, params.max_neighbors, params.time_horizon, params.time_horizon_obst)
    assert got == (10.0, 10, 5.0, 5.0)
    assert params.robot_mode == "reciprocal"
    assert params.circle_sides == 8


def test_unknown_parameter_is_a_config_error_naming_it() -> None:
    with pytest.raises(ConfigError, match=re.escape("behavior 'orca'") + ".*time_horizont"):
        get_registry().behavior("orca", {"time_horizont": 3.0})


def test_bad_robot_mode_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="robot_mode"):
        get_registry().behavior("orca", {"robot_mode": "yield"})


def test_negative_horizon_rejected() -> None:
    with pytest.raises(ConfigError, match="time_horizon"):
        get_registry().behavior("orca", {"time_horizon": 0.0})


def test_wrong_preferred_shape_is_a_config_error() -> None:
    world = _world([_random_scene(np.random.default_rng(0), 3, obstacles=False)])
    orca = world.behaviors["orca"]
    with pytest.raises(ConfigError, match=re.escape("expected (1, 3, 2) (E, N, 2)")):
        orca.solve(world.state, world.state.strategy_mask("orca"), np.zeros((1, 2, 2)), DT)


def test_params_model_forbids_extra_keys() -> None:
    assert OrcaParams.model_config.get("extra") == "forbid"


def test_passes_the_conformance_kit() -> None:
    report = check_behavior(Orca)
    assert all(result.passed is not False for result in report.results)


def test_passes_the_conformance_kit_with_robots_avoided() -> None:
    check_behavior(Orca, {"robot_mode": "avoid", "max_neighbors": 4, "circle_sides": 5})


# --- obstacles: RVO2's structure ----------------------------------------------------------------


def test_obstacle_tree_splits_edges_like_rvo2(pyrvo: Any) -> None:
    rng = np.random.default_rng(1)
    for _ in range(10):
        polygons = [
            circle_polygon(rng.uniform(-8, 8, 2), rng.uniform(0.3, 1.5), int(rng.integers(3, 7)))
            for _ in range(int(rng.integers(1, 8)))
        ]
        # Room walls: clockwise, an inside-out obstacle.
        walls = np.array([[-10.0, -10.0], [-10.0, 10.0], [10.0, 10.0], [10.0, -10.0]])
        polygons.append(walls)
        points, nxt, prv, *_ = _build_tree(polygons)
        sim = pyrvo.RVOSimulator(DT, 10.0, 10, 5.0, 5.0, 0.3, 1.0)
        for polygon in polygons:
            sim.add_obstacle([tuple(v) for v in polygon])
        sim.process_obstacles()
        count = sim.get_num_obstacle_vertices()
        assert count == len(points) > sum(len(p) for p in polygons)  # some edges were split
        expected = np.array([sim.get_obstacle_vertex(i).to_tuple() for i in range(count)])
        np.testing.assert_allclose(points, expected, atol=1e-4)
        assert [sim.get_next_obstacle_vertex(i) for i in range(count)] == nxt.tolist()
        assert [sim.get_prev_obstacle_vertex(i) for i in range(count)] == prv.tolist()


def test_obstacle_polygons_order_and_orientation() -> None:
    box = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    scene = Scene(
        polygons=[box],
        circles=[(4.0, 0.0, 0.5)],
        bounds=(-5.0, -5.0, 6.0, 5.0),
        pedestrians=[PedestrianSpec(position=(-3.0, 0.0), goal=(3.0, 3.0), behavior="orca")],
    )
    world = _world([scene])
    polygons = obstacle_polygons(world.state.obstacles, 0, 6)
    assert [len(p) for p in polygons] == [4, 6, 4]
    np.testing.assert_array_equal(polygons[0], box)
    # The hexagon circumscribes the circle: every edge is tangent to it (apothem = radius).
    hexagon = polygons[1]
    mid = 0.5 * (hexagon + np.roll(hexagon, -1, axis=0))
    np.testing.assert_allclose(np.linalg.norm(mid - [4.0, 0.0], axis=1), 0.5)
    area = lambda q: 0.5 * np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1])  # noqa: E731
    assert area(polygons[0]) > 0 and area(polygons[1]) > 0 and area(polygons[2]) < 0  # walls clockwise


# --- one step against RVO2 ----------------------------------------------------------------------


def test_one_step_matches_rvo2_from_random_states(pyrvo: Any) -> None:
    rng = np.random.default_rng(0)
    errors = []
    for trial in range(60):
        n = int(rng.integers(5, 40))
        world = _world([_random_scene(rng, n, obstacles=trial % 5 != 0)])
        _scramble(world, rng)
        velocity, debug = _solve(world)
        expected, sim = _rvo_one_step(pyrvo, world, debug["orca/preferred_velocity"], PARAMS)
        errors.append(np.abs(velocity[0, :n] - expected).max())
        assert debug["orca/num_lines"][0, :n].tolist() == [sim.get_agent_num_orca_lines(i) for i in range(n)]
    assert max(errors) < 1e-3, f"max one-step error {max(errors):.2e} m/s"


def _max_violation(sim: Any, agent: int, velocity: np.ndarray, first_agent_line: int) -> float:
    """Largest violation of RVO2's agent ORCA lines (m/s) by ``velocity``."""
    worst = 0.0
    for j in range(first_agent_line, sim.get_agent_num_orca_lines(agent)):
        (dx, dy), (px, py) = sim.get_agent_orca_line(agent, j)
        worst = max(worst, dx * (py - velocity[1]) - dy * (px - velocity[0]))  # det(direction, point - v)
    return worst


def test_one_step_matches_rvo2_in_dense_overlapping_crowds(pyrvo: Any) -> None:
    """Crowds squeezed until they overlap, radii and speeds varied, parameters varied. Where RVO2's
    float32 fallback program (LP3) strays beyond 1e-3 m/s, the float64 answer must be within the
    speed limit and either RVO2's answer is not (its float32 error) or ours violates RVO2's own lines
    no more than RVO2's answer does."""
    rng = np.random.default_rng(5)
    errors, strays = [], 0
    for _ in range(60):
        params = {
            "neighbor_dist": float(rng.choice([3.0, 10.0])),
            "max_neighbors": int(rng.choice([3, 10, 16])),
            "time_horizon": float(rng.choice([2.0, 5.0])),
            "time_horizon_obst": float(rng.choice([1.0, 5.0])),
        }
        n = int(rng.integers(10, 40))
        world = _world([_random_scene(rng, n)], params)
        _scramble(world, rng, squeeze=float(rng.uniform(0.3, 1.0)), vary=True)
        velocity, debug = _solve(world)
        expected, sim = _rvo_one_step(pyrvo, world, debug["orca/preferred_velocity"], params)
        error = np.abs(velocity[0, :n] - expected).max(axis=1)
        errors.append(error)
        for i in np.nonzero(error > 1e-3)[0]:
            strays += 1
            first = int(debug["orca/num_obstacle_lines"][0, i])
            vmax = world.state.pedestrians.max_speed[0, i]
            assert np.linalg.norm(velocity[0, i]) <= vmax + 1e-9
            rvo2_outside_disc = np.linalg.norm(expected[i]) > vmax + 1e-5  # float32 error in RVO2's LP3
            mine = _max_violation(sim, i, velocity[0, i], first)
            theirs = _max_violation(sim, i, expected[i], first)
            no_worse = mine <= theirs + 1e-6
            assert rvo2_outside_disc or no_worse
    all_errors = np.concatenate(errors)
    assert strays <= 0.005 * len(all_errors)
    assert np.quantile(all_errors, 0.99) < 1e-4


def test_reciprocal_robot_matches_rvo2_robot_agent(pyrvo: Any) -> None:
    rng = np.random.default_rng(3)
    for _ in range(10):
        scene = _random_scene(rng, 12)
        while len(scene.robots) < 2:
            p = rng.uniform(-8, 8, 2)
            if not scene.is_free(p, 0.3, [(np.array(q.position), q.radius) for q in scene.pedestrians]):
                continue
            scene.robots.append(RobotSpec(position=tuple(p), goal=(0.0, 0.0), radius=0.3))
        world = _world([scene])
        _scramble(world, rng)
        world.state.robots.velocity[:] = rng.uniform(-0.5, 0.5, world.state.robots.velocity.shape)
        velocity, debug = _solve(world)
        expected, _ = _rvo_one_step(pyrvo, world, debug["orca/preferred_velocity"], PARAMS, with_robots=True)
        assert np.abs(velocity[0, :12] - expected).max() < 1e-3


# --- trajectories against RVO2 ------------------------------------------------------------------


def _corridor() -> Scene:
    peds = []
    for k in range(5):
        peds.append(
            PedestrianSpec(
                position=(-6.0 - 0.4 * (k % 2), -1.5 + 0.8 * k + 0.05 * k * k),
                goal=(6.0, -1.0 + 0.7 * k),
                behavior="orca",
            )
        )
        peds.append(
            PedestrianSpec(
                position=(6.0 + 0.3 * (k % 2), -1.3 + 0.75 * k), goal=(-6.0, -1.6 + 0.8 * k), behavior="orca"
            )
        )
    bump = np.array([[-0.5, -2.0], [0.5, -2.0], [0.3, -1.3], [-0.4, -1.4]])
    return Scene(pedestrians=peds, bounds=(-8.0, -2.2, 8.0, 2.9), polygons=[bump])


def _crowd(seed: int) -> Scene:
    rng = np.random.default_rng(seed)
    scene = Scene(
        circles=[(1.0, -1.0, 0.8)],
        polygons=[np.array([[-3.0, 1.0], [-1.5, 1.2], [-2.2, 2.5]])],
        bounds=(-7.0, -7.0, 7.0, 7.0),
    )
    while len(scene.pedestrians) < 16:
        p, g = rng.uniform(-6.5, 6.5, 2), rng.uniform(-6.5, 6.5, 2)
        if scene.obstacle_overlap(p, 0.3) or scene.obstacle_overlap(g, 0.3):
            continue
        if any(np.hypot(*(p - q.position)) < 0.7 for q in scene.pedestrians):
            continue
        scene.pedestrians.append(
            PedestrianSpec(
                position=tuple(p),
                goal=tuple(g),
                behavior="orca",
                radius=float(rng.uniform(0.25, 0.35)),
                max_speed=float(rng.uniform(0.8, 1.2)),
            )
        )
    return scene


@pytest.mark.parametrize(
    "make_scene", [_corridor, lambda: _crowd(0), lambda: _crowd(2)], ids=["corridor", "crowd0", "crowd2"]
)
def test_trajectories_match_rvo2_over_100_steps(pyrvo: Any, make_scene: Any) -> None:
    world = _world([make_scene()])
    starts = world.state.pedestrians.position[0].copy()
    mine = _run(world, 100)
    reference = _rvo_trajectory(pyrvo, world, starts, 100)
    # The scene is not chaotic: RVO2 itself barely moves when its start is perturbed by 1e-4 m.
    nudged = starts + np.random.default_rng(9).normal(0, 1e-4, starts.shape)
    perturbed = _rvo_trajectory(pyrvo, world, nudged, 100)
    assert np.linalg.norm(perturbed - reference, axis=-1).mean() < 1e-3
    assert np.linalg.norm(reference[-1] - starts, axis=-1).mean() > 4.0  # and people did walk
    assert np.linalg.norm(mine - reference, axis=-1).mean() < 0.01


# --- circle8+box: the reference of /work/shared/notes/libs.md 1a ---------------------------------

_BOX = [(0.501163781, -1.24085641), (1.44085634, -0.898836255), (1.09883618, 0.0408563837), (0.159143612, -0.301163763)]
_REFERENCE = {  # RVO2 positions of agents 0..7 after t steps (libs.md, 3 decimals)
    25: [
        (3.276, 0.151),
        (2.176, 2.200),
        (0.024, 3.307),
        (-2.334, 2.346),
        (-3.330, 0.008),
        (-2.244, -2.217),
        (-0.276, -3.276),
        (2.032, -2.566),
    ],
    50: [
        (2.204, 0.245),
        (1.185, 1.283),
        (0.133, 2.360),
        (-1.522, 1.811),
        (-2.333, 0.307),
        (-1.543, -1.207),
        (-1.029, -1.929),
        (0.519, -1.681),
    ],
    75: [
        (1.781, 0.272),
        (-0.070, -0.060),
        (0.489, 1.781),
        (-0.697, 1.594),
        (-1.411, 0.812),
        (-1.020, -0.285),
        (-1.575, -0.525),
        (-0.834, -0.875),
    ],
    100: [
        (1.626, 0.209),
        (-1.832, -1.833),
        (1.194, 1.181),
        (0.297, 1.257),
        (-0.315, 1.249),
        (-0.228, 0.407),
        (-1.064, 1.789),
        (-2.109, 1.014),
    ],
    150: [
        (0.140, 0.292),
        (-3.519, -3.519),
        (1.465, -1.658),
        (2.548, -0.938),
        (3.639, 0.535),
        (2.624, 2.724),
        (-0.020, 4.940),
        (-3.517, 3.502),
    ],
    200: [
        (-4.592, 0.023),
        (-3.535, -3.535),
        (0.034, -4.923),
        (3.524, -3.504),
        (4.992, 0.003),
        (3.531, 3.531),
        (-0.000, 5.000),
        (-3.535, 3.535),
    ],
}
_REFERENCE_ARRIVAL = [220, 143, 205, 197, 184, 181, 153, 148]


class _ExampleOrca(Orca):
    """ORCA with the preferred velocity of RVO2's examples: unit speed, or the offset itself within 1 m."""

    name = "orca-rvo2-example"

    def preferred_velocities(self, world: Any) -> np.ndarray:
        p = world.pedestrians
        to_goal = p.goal - p.position
        dist = np.linalg.norm(to_goal, axis=-1, keepdims=True)
        return np.where(dist > 1.0, to_goal / np.maximum(dist, 1e-12), to_goal)


def test_circle8_box_reproduces_the_recorded_rvo2_run() -> None:
    @hookimpl
    def pedsimkit_behaviors() -> list[type[Orca]]:
        return [_ExampleOrca]

    plugin = types.SimpleNamespace(pedsimkit_behaviors=pedsimkit_behaviors)
    registry = load_registry(entry_points=False, extra_plugins=[("example", plugin)])
    starts = [(5 * math.cos(2 * math.pi * i / 8), 5 * math.sin(2 * math.pi * i / 8)) for i in range(8)]
    scene = Scene(
        pedestrians=[
            PedestrianSpec(position=s, goal=(-s[0], -s[1]), behavior="orca-rvo2-example", radius=0.3, max_speed=1.0)
            for s in starts
        ],
        polygons=[np.array(_BOX)],
    )
    world = World([scene], WorldConfig(dt=0.1), seed=0, registry=registry)
    trajectory = _run(world, 300)
    goals = -np.array(starts)
    # Loose tolerance: RVO2 is float32 and this run is sensitive to 1e-4 m changes of the box.
    for t, positions in _REFERENCE.items():
        np.testing.assert_allclose(trajectory[t], positions, atol=0.02, err_msg=f"step {t}")
    arrival = [int(np.argmax(np.linalg.norm(trajectory[:, i] - goals[i], axis=-1) < 0.05)) for i in range(8)]
    assert np.abs(np.array(arrival) - _REFERENCE_ARRIVAL).max() <= 2, arrival
    assert np.linalg.norm(trajectory[300] - goals, axis=-1).max() < 1e-3
    distances = np.linalg.norm(trajectory[:, :, None] - trajectory[:, None], axis=-1) + 9 * np.eye(8)
    assert distances.min() > 0.6 - 1e-3


# --- properties (no RVO2 needed) ----------------------------------------------------------------


def test_no_collision_in_a_20_agent_circle_swap() -> None:
    rng = np.random.default_rng(0)
    angle = 2 * np.pi * np.arange(20) / 20 + rng.uniform(-0.05, 0.05, 20)  # break RVO2's symmetric jam
    starts = 6.0 * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    scene = Scene(
        pedestrians=[
            PedestrianSpec(position=tuple(s), goal=tuple(-s), behavior="orca", radius=0.3, max_speed=1.0)
            for s in starts
        ]
    )
    trajectory = _run(_world([scene]), 300)
    distances = np.linalg.norm(trajectory[:, :, None] - trajectory[:, None], axis=-1) + 9 * np.eye(20)
    assert distances.min() >= 0.6 - 0.01  # RVO2 itself comes to 0.5946 m here (its fallback program)
    assert np.all(np.linalg.norm(trajectory[-1] + starts, axis=-1) < 0.05)


def test_walls_and_circles_keep_pedestrians_out() -> None:
    peds = [
        PedestrianSpec(position=(-3.0, y), goal=(12.0, -y), behavior="orca", radius=0.3, max_speed=1.0)
        for y in (-2.0, -1.0, 0.0, 1.0, 2.0)
    ]
    scene = Scene(pedestrians=peds, circles=[(0.0, 0.0, 0.7)], bounds=(-4.0, -3.0, 4.0, 3.0))
    trajectory = _run(_world([scene]), 150)
    margin = 0.3 - 1e-3
    assert trajectory[..., 0].max() <= 4.0 - margin and trajectory[..., 0].min() >= -4.0 + margin
    assert trajectory[..., 1].max() <= 3.0 - margin and trajectory[..., 1].min() >= -3.0 + margin
    assert np.linalg.norm(trajectory, axis=-1).min() >= 0.7 + margin
    assert trajectory[-1, :, 0].mean() > 3.0  # they pressed on toward goals beyond the wall


def _robot_scene(mode: str) -> World:
    scene = Scene(
        pedestrians=[PedestrianSpec(position=(-3.0, 0.0), goal=(3.0, 0.05), behavior="orca", max_speed=1.0)],
        robots=[RobotSpec(position=(0.0, 0.0), goal=(0.0, 3.0), radius=0.3)],
    )
    return _world([scene], {**PARAMS, "robot_mode": mode})


def test_robot_modes() -> None:
    """A robot standing in the way: 'ignore' walks through it, 'avoid' takes a velocity that stays
    clear of it for the whole time horizon, 'reciprocal' only half of that correction."""
    horizon = PARAMS["time_horizon"]
    times = np.linspace(0.0, horizon, 501)
    gaps = {}
    for mode in ("ignore", "reciprocal", "avoid"):
        world = _robot_scene(mode)
        world.state.pedestrians.velocity[0, 0] = (1.0, 0.0)
        velocity, _ = _solve(world)
        # Closest approach over the horizon if the pedestrian kept this velocity and the robot stood.
        path = world.state.pedestrians.position[0, 0] + times[:, None] * velocity[0, 0]
        gaps[mode] = np.linalg.norm(path, axis=-1).min() - 0.6
    assert gaps["ignore"] < -0.5
    assert gaps["avoid"] >= -1e-9
    assert gaps["ignore"] < gaps["reciprocal"] < gaps["avoid"]


def test_ignore_equals_no_robot_and_parked_robots_are_not_seen() -> None:
    with_robot = _robot_scene("reciprocal")
    with_robot.park_robots(np.ones((1, 1), bool))
    without = _world([Scene(pedestrians=_robot_scene("ignore").scenes[0].pedestrians)])
    ignoring = _robot_scene("ignore")
    for world in (with_robot, without, ignoring):
        world.state.pedestrians.velocity[0, 0] = (1.0, 0.0)
    reference, _ = _solve(without)
    np.testing.assert_array_equal(_solve(with_robot)[0], reference)
    np.testing.assert_array_equal(_solve(ignoring)[0], reference)


def test_pedestrians_of_other_strategies_are_neighbours_but_not_driven() -> None:
    peds = [
        PedestrianSpec(position=(-3.0, 0.0), goal=(3.0, 0.0), behavior="orca", max_speed=1.0),
        PedestrianSpec(position=(0.0, 0.02), goal=(0.0, 0.02), behavior="static"),
    ]
    world = _world([Scene(pedestrians=peds)])
    velocity, debug = _solve(world)
    assert debug["orca/num_lines"][0].tolist() == [1.0, 0.0]
    np.testing.assert_array_equal(velocity[0, 1], 0.0)
    assert velocity[0, 0, 1] != 0.0  # it swerves around the standing one
    trajectory = _run(world, 80)
    assert np.linalg.norm(trajectory[:, 0] - trajectory[:, 1], axis=-1).min() > 0.6 - 0.02


def test_batch_equals_environments_one_at_a_time() -> None:
    rng = np.random.default_rng(11)
    scenes = [_random_scene(rng, n, obstacles=k != 1) for k, n in enumerate((7, 15, 3))]
    batch = _world([Scene(**vars(s)) for s in scenes])
    _scramble(batch, rng)
    together, debug = _solve(batch)
    assert debug["orca/new_velocity"].shape == (3, 15, 2)
    assert debug["orca/preferred_velocity"].shape == (3, 15, 2)
    assert debug["orca/num_lines"].shape == (3, 15)
    for e, scene in enumerate(scenes):
        single = _world([scene])
        n = len(scene.pedestrians)
        single.state.pedestrians.velocity[0, :n] = batch.state.pedestrians.velocity[e, :n]
        alone, _ = _solve(single)
        np.testing.assert_array_equal(together[e, :n], alone[0])
        np.testing.assert_array_equal(together[e, n:], 0.0)


def test_result_does_not_depend_on_thread_count(monkeypatch: pytest.MonkeyPatch) -> None:
    world = _world([_random_scene(np.random.default_rng(4), 40)])
    _scramble(world, np.random.default_rng(5), squeeze=0.5)
    serial, _ = _solve(world)  # 40 agents: below the parallel threshold
    monkeypatch.setattr(orca_module, "_PARALLEL_MIN_AGENTS", 1)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        parallel, _ = _solve(world)
        numba.set_num_threads(1)
        one_thread, _ = _solve(world)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(serial, parallel)
    np.testing.assert_array_equal(serial, one_thread)


def test_obstacles_follow_a_reset_to_a_new_scene() -> None:
    rng = np.random.default_rng(8)
    first, second = _random_scene(rng, 10), _random_scene(rng, 10)
    world = _world([first])
    _solve(world)
    world.reset_envs([0], [second])
    fresh = _world([second])
    np.testing.assert_array_equal(_solve(world)[0], _solve(fresh)[0])


def test_obstacles_changed_in_place_are_noticed() -> None:
    peds = [PedestrianSpec(position=(-2.0, 0.0), goal=(2.0, 0.0), behavior="orca", max_speed=1.0)]
    world = _world([Scene(pedestrians=peds, circles=[(0.0, 0.0, 0.5)])])
    blocked, _ = _solve(world)
    world.state.obstacles.circles[0, 0] = (0.0, 5.0, 0.5)  # moved out of the way without a reset
    free, _ = _solve(world)
    assert blocked[0, 0, 1] != 0.0
    np.testing.assert_allclose(free[0, 0], (1.0, 0.0))


# --- the shared neighbour index ------------------------------------------------------------------


def _layout_scenes(rng: np.random.Generator, mode: str) -> World:
    """A random scene with obstacles and a 1.5 m lattice (exact distance ties), both with robots."""
    crowd = _random_scene(rng, 150)
    others = [(np.array(p.position), p.radius) for p in crowd.pedestrians]
    spots = [q for q in rng.uniform(-8.5, 8.5, (200, 2)) if crowd.is_free(q, 0.5, others)]
    crowd.robots = [RobotSpec(tuple(q), (8.0, -8.0)) for q in spots[:3]]
    lattice = Scene(
        pedestrians=[
            PedestrianSpec(position=(1.5 * x, 1.5 * y), goal=(12.0 - 1.5 * x, 1.5 * y), behavior="orca")
            for x in range(9)
            for y in range(9)
        ],
        robots=[RobotSpec((-5.0, 0.0), (3.0, 20.0)), RobotSpec((-5.0, 5.0), (0.0, 0.0))],
    )
    world = _world([crowd, lattice], {**PARAMS, "max_neighbors": 6, "robot_mode": mode})
    r = world.state.robots
    # Robots among the pedestrians (placed after the scene checks: overlaps do not matter here).
    r.position[0, :3] = [(-2.0, 7.0), (0.2, 0.1), (6.0, -5.5)]
    r.position[1, :2] = [(3.0, 3.75), (6.75, 6.0)]
    r.velocity[:] = rng.uniform(-0.5, 0.5, r.velocity.shape)
    p = world.state.pedestrians
    p.valid[0, ::7] = False  # scheduled pedestrians: in the index (exists), not candidates
    return world


def _one_cell_index(world: World) -> None:
    """Serve the world a one-cell index: every query visits every member (the all-pairs reference)."""
    st = world.state
    p, r = st.pedestrians, st.robots
    st._neighbors = NeighborIndex.build(
        p.position, p.exists | p.valid, min_cell=1e6, robot_position=r.position, robot_members=r.present
    )
    assert st.neighbor_index().dims.prod(axis=1).max() == 1  # served as it is, not rebuilt


@pytest.mark.parametrize("mode", ["reciprocal", "avoid", "ignore"])
def test_velocities_on_the_shared_index_equal_the_all_pairs_search(mode: str) -> None:
    """ORCA (pedestrians, and robots solved as agents) on the world's neighbour index equals the
    same solve on a one-cell index bit for bit: robots, scheduled pedestrians, exact ties cut by
    max_neighbors (the lattice) and the index's layout change nothing."""
    world = _layout_scenes(np.random.default_rng(21), mode)
    assert world.state.neighbor_index().dims.prod(axis=1).min() > 16  # a real grid
    assert world.state.neighbor_index().robots.members.sum() == 5
    grid_peds, _ = _solve(world)
    grid_robots = OrcaRobot({}).act({}, world.state)
    _one_cell_index(world)
    all_peds, _ = _solve(world)
    all_robots = OrcaRobot({}).act({}, world.state)
    np.testing.assert_array_equal(grid_peds, all_peds)
    np.testing.assert_array_equal(grid_robots, all_robots)
    assert np.abs(grid_robots).max() > 0.1 and np.abs(grid_peds).max() > 0.5  # not a standing scene
