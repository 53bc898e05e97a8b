"""``sfm``: libpedsim's forces against a literal scalar restatement, hand-made force directions,
free walking speeds of both integration modes, arrival, degenerate inputs and PySocialForce."""

from __future__ import annotations

import logging
import math
import re
from pathlib import Path

import numpy as np
import pytest

from pedsimkit.core import PedestrianSpec, RobotSpec, Scene, World, WorldConfig, make_scene
from pedsimkit.core.state import GoalMode
from pedsimkit.errors import ConfigError


def _world(peds, robots=(), polygons=(), circles=(), bounds=None, params=None, dt=0.1) -> World:
    scene = Scene(
        pedestrians=[PedestrianSpec(*p) if isinstance(p, tuple) else p for p in peds],
        robots=list(robots),
        polygons=[np.asarray(p, float) for p in polygons],
        circles=list(circles),
        bounds=bounds,
        behavior_params={"sfm": params or {}},
    )
    return World([scene], config=WorldConfig(dt=dt), seed=0)


def _decide(world: World) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    behavior = world.behaviors["sfm"]
    out = behavior.compute_velocities(world.state, world.state.strategy_mask("sfm"), world.context)
    return out, behavior.debug_info()


# --- a literal, scalar restatement of libpedsim's forces (docs/behaviors/sfm.md) ----------------


def _wrap(angle: float) -> float:
    """libpedsim's Tvector::angleTo wrapping, to (-pi, pi]."""
    if angle > math.pi:
        angle -= 2 * math.pi
    elif angle <= -math.pi:
        angle += 2 * math.pi
    return angle


def oracle_social(p, v, others) -> np.ndarray:
    force = np.zeros(2)
    for q, w in others:
        d = q - p
        if d @ d > 64.0:
            continue
        e = d / np.linalg.norm(d)
        interaction = 2.0 * (v - w) + e
        t = interaction / np.linalg.norm(interaction)
        theta = _wrap(math.atan2(e[1], e[0]) - math.atan2(t[1], t[0]))
        k = 0 if theta == 0 else int(theta / abs(theta))
        b = 0.35 * np.linalg.norm(interaction)
        amount_v = -math.exp(-np.linalg.norm(d) / b - (3 * b * theta) ** 2)
        amount_a = -k * math.exp(-np.linalg.norm(d) / b - (2 * b * theta) ** 2)
        force += amount_v * t + amount_a * np.array([-t[1], t[0]])
    return force


def oracle_look_ahead(p, e, others) -> np.ndarray:
    count = 0
    for q, w in others:
        d = q - p
        if d @ d >= 400 or np.linalg.norm(w) == 0:
            continue
        # libpedsim's angles: atan2(-x, -y).
        at2v, at2d, at2v2 = math.atan2(-e[0], -e[1]), math.atan2(-d[0], -d[1]), math.atan2(-w[0], -w[1])
        s, vv = _wrap(at2d - at2v), _wrap(at2v - at2v2)
        if abs(vv) > 2.5:
            if -0.3 < s < 0:
                count -= 1
            if 0 < s < 0.3:
                count += 1
    if count < 0:
        return 0.5 * np.array([e[1], -e[0]])
    if count > 0:
        return 0.5 * np.array([-e[1], e[0]])
    return np.zeros(2)


def oracle_obstacle(p, radius, segments) -> np.ndarray:
    best, diff = math.inf, None
    for a, b in segments:
        s = b - a
        t = min(1.0, max(0.0, (p - a) @ s / (s @ s)))
        q = a + t * s
        if (p - q) @ (p - q) < best:
            best, diff = (p - q) @ (p - q), p - q
    return math.exp(-(math.sqrt(best) - radius) / 0.8) * diff / np.linalg.norm(diff)


def skipped_pairs_bound(tolerance: float, pairs: int | np.ndarray) -> float | np.ndarray:
    """docs/behaviors/sfm.md: a pair skipped under ``force_tolerance`` has a force below tolerance
    times the largest a pair can exert, sqrt(2); times libpedsim's social factor 2.1, m/s^2."""
    return 2.1 * math.sqrt(2.0) * tolerance * pairs


@pytest.mark.parametrize("tolerance", [0.0, 1e-3])
def test_forces_match_a_scalar_restatement_of_libpedsim(tolerance: float) -> None:
    # tolerance 0 (every pair within 8 m, libpedsim) to the last digits; the default skips the
    # negligible pairs and stays within their bound.
    rng = np.random.default_rng(7)
    box = [(4.0, 4.0), (5.0, 4.0), (5.0, 5.5), (4.0, 5.5)]
    peds = [
        PedestrianSpec(
            tuple(rng.uniform(1, 9, 2)), tuple(rng.uniform(1, 9, 2)), "sfm", velocity=tuple(rng.uniform(-0.3, 0.3, 2))
        )
        for _ in range(12)
    ]
    peds = [p for p in peds if not (3.6 < p.position[0] < 5.4 and 3.6 < p.position[1] < 5.9)]
    keep = []
    for p in peds:  # no overlapping starts
        if all(np.hypot(p.position[0] - k.position[0], p.position[1] - k.position[1]) > 0.7 for k in keep):
            keep.append(p)
    world = _world(
        keep,
        robots=[RobotSpec((0.7, 0.7), (9, 9))],
        polygons=[box],
        bounds=(0, 0, 10, 10),
        params={"force_tolerance": tolerance},
    )
    world.state.robots.velocity[0, 0] = (0.2, 0.25)
    _, debug = _decide(world)
    st = world.state
    p = st.pedestrians
    walls = [((0, 0), (10, 0)), ((10, 0), (10, 10)), ((10, 10), (0, 10)), ((0, 10), (0, 0))]
    edges = [(box[k], box[(k + 1) % 4]) for k in range(4)]
    segments = [(np.array(a, float), np.array(b, float)) for a, b in edges + walls]
    for i in range(len(keep)):
        others = [(p.position[0, j], p.velocity[0, j]) for j in range(len(keep)) if j != i]
        others.append((st.robots.position[0, 0], st.robots.velocity[0, 0]))
        to_goal = p.goal[0, i] - p.position[0, i]
        e = to_goal / np.linalg.norm(to_goal)
        social = 2.1 * oracle_social(p.position[0, i], p.velocity[0, i], others)
        slack = skipped_pairs_bound(tolerance, len(others))
        np.testing.assert_allclose(debug["sfm/social"][0, i], social, rtol=1e-12, atol=1e-14 + slack)
        look = oracle_look_ahead(p.position[0, i], e, others)
        np.testing.assert_allclose(debug["sfm/look_ahead"][0, i], look, atol=1e-15)
        obstacle = oracle_obstacle(p.position[0, i], 0.3, segments)
        np.testing.assert_allclose(debug["sfm/obstacle"][0, i], obstacle, rtol=1e-12, atol=1e-14)


def test_look_ahead_steps_aside_from_oncoming_walkers() -> None:
    # Walking +x; an oncoming walker slightly to the left ahead: step to the right (-y).
    world = _world([((0.0, 0.0), (10.0, 0.0), "sfm"), ((5.0, 0.5), (-10.0, 0.5), "static")])
    world.state.pedestrians.velocity[0, 1] = (-0.5, 0.0)
    _, debug = _decide(world)
    np.testing.assert_allclose(debug["sfm/look_ahead"][0, 0], (0.0, -0.5), atol=1e-15)
    # From the right ahead: step to the left; standing still or walking the same way: no vote.
    world.state.pedestrians.position[0, 1] = (5.0, -0.5)
    np.testing.assert_allclose(_decide(world)[1]["sfm/look_ahead"][0, 0], (0.0, 0.5), atol=1e-15)
    for velocity in ((0.0, 0.0), (0.5, 0.0)):
        world.state.pedestrians.velocity[0, 1] = velocity
        np.testing.assert_array_equal(_decide(world)[1]["sfm/look_ahead"][0, 0], (0.0, 0.0))


# --- force directions on hand-made cases ----------------------------------------------------------


def test_repulsion_away_from_a_neighbour() -> None:
    world = _world([((0.0, 0.0), (0.0, 10.0), "sfm"), ((0.8, 0.0), (0.8, 10.0), "static")])
    _, debug = _decide(world)
    social = debug["sfm/social"][0, 0]
    assert social[0] < -0.1 and abs(social[1]) < 1e-12  # straight away from the neighbour at +x
    assert np.all(debug["sfm/social"][0, 1] == 0)  # the static one is not driven by sfm


def test_social_force_is_antisymmetric_between_two_walkers() -> None:
    world = _world([((0.0, 0.0), (5.0, 3.0), "sfm"), ((1.0, 0.4), (-4.0, 0.0), "sfm")])
    world.state.pedestrians.velocity[0] = [(0.3, 0.1), (-0.4, 0.05)]
    social = _decide(world)[1]["sfm/social"][0]
    np.testing.assert_array_equal(social[0], -social[1])


@pytest.mark.parametrize(
    ("position", "direction"),
    [
        ((1.0, 0.6), (0.0, 1.0)),  # near the bottom wall: pushed up
        ((9.5, 5.0), (-1.0, 0.0)),  # near the right wall: pushed left
        ((3.4, 5.0), (-1.0, 0.0)),  # left of the box: pushed left
        ((7.0, 4.9), (1.0, 0.0)),  # right of the circle at (6, 4.9) r 0.5: pushed right
    ],
)
def test_repulsion_away_from_walls_and_obstacles(position, direction) -> None:
    world = _world(
        [(position, (position[0], 5.0 if position[1] < 1 else position[1]), "sfm")],
        polygons=[[(4.0, 4.0), (5.0, 4.0), (5.0, 6.0), (4.0, 6.0)]],
        circles=[(6.0, 4.9, 0.5)],
        bounds=(0.0, 0.0, 10.0, 10.0),
    )
    force = _decide(world)[1]["sfm/obstacle"][0, 0]
    np.testing.assert_allclose(force / np.linalg.norm(force), direction, atol=1e-12)


def test_obstacle_force_uses_the_nearest_obstacle_only_with_libpedsim_decay() -> None:
    # 1.0 m from the bottom wall, 2 m from the left one: exp(-(1.0 - 0.3) / 0.8) straight up.
    world = _world([((2.0, 1.0), (2.0, 8.0), "sfm")], bounds=(0.0, 0.0, 10.0, 10.0))
    force = _decide(world)[1]["sfm/obstacle"][0, 0]
    np.testing.assert_allclose(force, (0.0, math.exp(-0.7 / 0.8)), rtol=1e-14)
    world = _world(
        [((2.0, 1.0), (2.0, 8.0), "sfm")],
        bounds=(0.0, 0.0, 10.0, 10.0),
        params={"obstacle_radius": 0.2, "obstacle_factor": 2.0},
    )
    expected = (0.0, 2 * math.exp(-0.8 / 0.8))
    np.testing.assert_allclose(_decide(world)[1]["sfm/obstacle"][0, 0], expected, rtol=1e-14)


def test_inside_an_obstacle_is_pushed_out() -> None:
    box = [(4.0, 4.0), (5.0, 4.0), (5.0, 6.0), (4.0, 6.0)]
    world = _world(
        [((1.0, 3.0), (9.0, 9.0), "sfm")], polygons=[box], circles=[(8.0, 2.0, 1.0)], bounds=(0.0, 0.0, 10.0, 10.0)
    )
    p = world.state.pedestrians
    for inside, outward in (((4.2, 5.0), (-1.0, 0.0)), ((8.0, 2.9), (0.0, 1.0)), ((4.5, 4.0), (0.0, -1.0))):
        p.position[0, 0] = inside
        force = _decide(world)[1]["sfm/obstacle"][0, 0]
        np.testing.assert_allclose(force / np.linalg.norm(force), outward, atol=1e-12)
        assert np.linalg.norm(force) > 1.0  # stronger than at the surface
    p.position[0, 0] = (11.0, 5.0)  # outside the room: pushed back in
    force = _decide(world)[1]["sfm/obstacle"][0, 0]
    assert force[0] < 0 and np.isfinite(force).all()


# --- robots ---------------------------------------------------------------------------------------


def test_robot_mode() -> None:
    ped = ((0.0, 0.0), (10.0, 0.0), "sfm")
    robot = RobotSpec((1.0, 0.1), (1.0, 5.0))
    with_robot = _decide(_world([ped], robots=[robot]))[1]["sfm/social"][0, 0]
    assert with_robot[0] < -0.05  # the robot ahead repels like a standing pedestrian
    ignoring = _decide(_world([ped], robots=[robot], params={"robot_mode": "ignore"}))[1]["sfm/social"][0, 0]
    np.testing.assert_array_equal(ignoring, (0.0, 0.0))
    as_pedestrian = _decide(_world([ped, ((1.0, 0.1), (1.0, 5.0), "static")]))[1]["sfm/social"][0, 0]
    np.testing.assert_array_equal(with_robot, as_pedestrian)
    # A parked robot (not present) exerts nothing.
    world = _world([ped], robots=[robot])
    world.state.robots.active[0, 0] = False
    np.testing.assert_array_equal(_decide(world)[1]["sfm/social"][0, 0], (0.0, 0.0))


# --- speeds, arrival, robustness --------------------------------------------------------------------


def _free_speed(params: dict, dt: float, max_speed: float = 0.5) -> float:
    walker = PedestrianSpec((0.0, 0.0), (1000.0, 0.0), "sfm", max_speed=max_speed)
    world = _world([walker], params=params, dt=dt)
    for _ in range(round(40.0 / dt)):
        world.step()
    return float(np.linalg.norm(world.state.pedestrians.velocity[0, 0]))


@pytest.mark.parametrize("dt", [0.05, 0.1, 0.25, 0.5])
def test_relaxation_free_speed_is_max_speed_at_any_dt(dt: float) -> None:
    assert _free_speed({}, dt) == pytest.approx(0.5, rel=1e-9)


@pytest.mark.parametrize(("dt", "expected"), [(0.1, 0.1), (0.25, 0.25), (0.4, 0.4), (0.6, 0.5)])
def test_pedsim_free_speed_is_min_of_max_speed_and_2h_max_speed(dt: float, expected: float) -> None:
    # v' = 0.5 v + h v_max has the fixed point 2 h v_max, clipped at v_max.
    assert _free_speed({"integration": "pedsim"}, dt) == pytest.approx(expected, rel=1e-9)


def test_unstable_relaxation_is_refused() -> None:
    world = _world([((0.0, 0.0), (5.0, 0.0), "sfm")], dt=0.5, params={"relaxation_time": 0.2})
    with pytest.raises(
        ConfigError,
        match=re.escape(
            "behavior 'sfm': dt = 0.5 s is unstable for relaxation_time = 0.2 s (need dt < 2 relaxation_time)"
        ),
    ):
        _decide(world)


@pytest.mark.parametrize("integration", ["relaxation", "pedsim"])
def test_walkers_reach_their_goals_in_an_empty_room(integration: str) -> None:
    rng = np.random.default_rng(3)
    scene = make_scene("empty", rng, "sfm", {"robots": 0, "pedestrians": 6, "on_goal": "stop"})
    scene.behavior_params = {"sfm": {"integration": integration}}
    world = World([scene], config=WorldConfig(dt=0.25 if integration == "pedsim" else 0.1), seed=0)
    for _ in range(600):
        world.step()
        assert np.isfinite(world.state.pedestrians.velocity).all()
    p = world.state.pedestrians
    assert np.all(p.goal_mode[0, :6] == GoalMode.STOP)
    np.testing.assert_array_less(np.linalg.norm(p.goal - p.position, axis=-1)[0, :6], 0.3)
    # They stay there; neighbours and walls still nudge them a little (more in pedsim mode, whose only
    # damping is the factor 0.5 per step).
    limit = 0.05 if integration == "relaxation" else 0.2
    assert np.all(np.linalg.norm(p.velocity[0, :6], axis=-1) < limit)


def test_degenerate_inputs_stay_finite() -> None:
    peds = [((1.0, 1.0), (5.0, 5.0), "sfm"), ((3.0, 3.0), (3.0, 3.0), "sfm"), ((5.0, 1.0), (1.0, 1.0), "sfm")]
    world = _world(peds, bounds=(0.0, 0.0, 6.0, 6.0))
    p = world.state.pedestrians
    p.position[0, 2] = p.position[0, 0]  # coincident, both at rest
    out, debug = _decide(world)
    assert np.isfinite(out).all() and all(np.isfinite(v).all() for v in debug.values())
    # The coincident pair is pushed apart, in opposite directions.
    assert debug["sfm/social"][0, 0] @ debug["sfm/social"][0, 2] < 0
    np.testing.assert_array_equal(debug["sfm/desired"][0, 1], (0.0, 0.0))  # at its goal, at rest
    # Coincident with equal velocities; on a wall; on a box edge.
    p.velocity[0, 0] = p.velocity[0, 2] = (0.3, 0.3)
    assert np.isfinite(_decide(world)[0]).all()
    p.position[0, 1] = (3.0, 0.0)
    force = _decide(world)[1]["sfm/obstacle"][0, 1]
    np.testing.assert_allclose(force / np.linalg.norm(force), (0.0, 1.0), atol=1e-12)


def test_only_controlled_pedestrians_are_driven_and_debug_shapes() -> None:
    rng = np.random.default_rng(0)
    scenes = [make_scene("random", rng, {"sfm": 0.5, "static": 0.5}, {"pedestrians": 8}) for _ in range(3)]
    world = World(scenes, seed=0)
    mask = world.state.strategy_mask("sfm")
    out, debug = _decide(world)
    assert out.shape == world.state.pedestrians.velocity.shape and out.dtype == np.float64
    assert np.all(out[~mask] == 0)
    assert sorted(debug) == ["sfm/desired", "sfm/look_ahead", "sfm/obstacle", "sfm/social"]
    for value in debug.values():
        assert value.shape == out.shape and np.all(value[~mask] == 0)
    # Relaxation mode: v' = v + h (sum of the forces), unless clipped at max speed.
    v = world.state.pedestrians.velocity
    unclipped = v + 0.1 * sum(debug.values())
    speed = np.linalg.norm(unclipped, axis=-1)
    free = mask & (speed <= world.state.pedestrians.max_speed)
    np.testing.assert_allclose(out[free], unclipped[free], rtol=1e-12, atol=1e-15)


# --- PySocialForce: a qualitative comparison (its model differs; see docs/behaviors/sfm.md) --------


def _psf_head_on(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, offset: float) -> np.ndarray:
    monkeypatch.chdir(tmp_path)  # pysocialforce writes file.log into the working directory
    psf = pytest.importorskip("pysocialforce")
    logging.getLogger("numba").setLevel(logging.WARNING)
    config = tmp_path / "psf.toml"
    config.write_text("[scene]\nenable_group = false\nstep_width = 0.1\n")
    state = np.array([[0.0, offset, 0.5, 0.0, 10.0, offset], [10.0, -offset, -0.5, 0.0, 0.0, -offset]])
    sim = psf.Simulator(state, config_file=str(config))
    sim.step(300)
    return sim.get_states()[0][:, :, :2]


def _ours_head_on(offset: float) -> np.ndarray:
    world = _world([((0.0, offset), (10.0, offset), "sfm"), ((10.0, -offset), (0.0, -offset), "sfm")])
    track = [world.state.pedestrians.position[0].copy()]
    for _ in range(300):
        world.step()
        track.append(world.state.pedestrians.position[0].copy())
    return np.array(track)


@pytest.mark.parametrize("offset", [0.05, 0.2])
def test_two_walkers_pass_each_other_like_pysocialforce(tmp_path, monkeypatch, offset: float) -> None:
    theirs, ours = _psf_head_on(tmp_path, monkeypatch, offset), _ours_head_on(offset)
    for track, radius in ((theirs, 0.35), (ours, 0.3)):
        gap = np.linalg.norm(track[:, 0] - track[:, 1], axis=-1)
        assert gap.min() > 2 * radius * 0.9  # no real collision
        assert track[-1, 0, 0] > 8.0 and track[-1, 1, 0] < 2.0  # both got past
        # Both models pass on the side of the initial offset: walker 0 swerves to +y, walker 1 to -y.
        crossing = int(np.argmin(np.abs(track[:, 0, 0] - track[:, 1, 0])))
        assert track[crossing, 0, 1] > offset and track[crossing, 1, 1] < -offset


# --- the neighbour index: the same forces as the all-pairs loop -------------------------------


def _large_crowd(count_side: int = 45, seed: int = 11) -> World:
    """count_side² walkers on a jittered 1.5 m grid, mixed strategies and velocities, two robots."""
    rng = np.random.default_rng(seed)
    peds = []
    for gx in range(count_side):
        for gy in range(count_side):
            start = (gx * 1.5 + rng.uniform(-0.3, 0.3), gy * 1.5 + rng.uniform(-0.3, 0.3))
            peds.append(
                PedestrianSpec(
                    start,
                    tuple(rng.uniform(0, count_side * 1.5, 2)),
                    "sfm" if rng.random() < 0.8 else "constant-velocity",
                    velocity=tuple(rng.uniform(-0.5, 0.5, 2)),
                )
            )
    robots = [RobotSpec((-2.0, -2.0), (30.0, 30.0)), RobotSpec((20.0, -3.0), (20.0, 60.0))]
    scene = Scene(pedestrians=peds, robots=robots, polygons=[np.array([[-6.0, 30.0], [-3.0, 30.0], [-4.0, 33.0]])])
    return World([scene], config=WorldConfig(dt=0.1), seed=0)


@pytest.mark.parametrize("tolerance", [0.0, 1e-3])
def test_index_forces_equal_the_all_pairs_loop_on_a_large_crowd(tolerance: float) -> None:
    # Also with the default force_tolerance, whose whole-cell skips must drop only pairs that the
    # pair-by-pair rule drops: the grid and the one-cell index agree bit for bit.
    from pedsimkit.core.neighbors import NeighborIndex

    world = _large_crowd()
    world.behaviors["sfm"].params.force_tolerance = tolerance
    st = world.state
    st.robots.velocity[0] = [(0.3, 0.2), (0.0, 0.4)]
    grid_velocity, grid_debug = _decide(world)
    index = st.neighbor_index()
    assert index.dims[0].prod() > 100  # a real grid
    # One cell holding everyone turns every neighbour search into the all-pairs loop.
    st._neighbors = NeighborIndex.build(st.pedestrians.position, st.pedestrians.exists, min_cell=1e6)
    assert st.neighbor_index().dims[0].prod() == 1
    all_velocity, all_debug = _decide(world)
    np.testing.assert_array_equal(grid_velocity, all_velocity)  # bit for bit: same sums, same order
    for key in grid_debug:
        np.testing.assert_array_equal(grid_debug[key], all_debug[key])
    # ... and libpedsim's formulas for a few of them, summed over everyone.
    p = st.pedestrians
    n = p.count
    others = [(p.position[0, j], p.velocity[0, j]) for j in range(n)]
    others += [(st.robots.position[0, k], st.robots.velocity[0, k]) for k in range(2)]
    sfm_slots = np.flatnonzero(st.strategy_mask("sfm")[0])
    for i in sfm_slots[:: len(sfm_slots) // 6]:
        rest = others[:i] + others[i + 1 :]
        social = 2.1 * oracle_social(p.position[0, i], p.velocity[0, i], rest)
        within = sum(float(np.sum((q - p.position[0, i]) ** 2)) <= 64.0 for q, _ in rest)
        slack = skipped_pairs_bound(tolerance, within)
        np.testing.assert_allclose(grid_debug["sfm/social"][0, i], social, rtol=1e-9, atol=1e-12 + slack)
        to_goal = p.goal[0, i] - p.position[0, i]
        look = oracle_look_ahead(p.position[0, i], to_goal / np.linalg.norm(to_goal), rest)
        np.testing.assert_allclose(grid_debug["sfm/look_ahead"][0, i], look, atol=1e-15)


def _gaps_after_one_second(*settings: dict[str, float]) -> np.ndarray:
    """Distances (N,) m between the positions after 1 s of the dense 400-walker crowd under two
    sets of ``sfm`` parameters."""
    runs = []
    for params in settings:
        world = _large_crowd(count_side=20, seed=12)
        for key, value in params.items():
            setattr(world.behaviors["sfm"].params, key, value)
        for _ in range(10):
            world.step()
        runs.append(world.state.pedestrians.position[0].copy())
    return np.linalg.norm(runs[0] - runs[1], axis=-1)


def test_the_social_cutoff_keeps_trajectories_close_to_no_cutoff() -> None:
    # docs/behaviors/sfm.md: at 8 m a pair's force is below 1e-3 of its value at contact for
    # walkers of 0.5 m/s. A dense crowd is chaotic, so the paths are compared over 1 s: most stay
    # within millimetres, all within centimetres.
    # force_tolerance 0: the cut-off alone.
    gap = _gaps_after_one_second(
        {"force_tolerance": 0.0, "social_cutoff": 8.0}, {"force_tolerance": 0.0, "social_cutoff": 1000.0}
    )
    assert np.percentile(gap, 95) < 0.01, np.percentile(gap, 95)
    assert gap.max() < 0.05, gap.max()
    assert gap.max() > 0.0  # the cut-off does drop something


def test_the_force_tolerance_stays_within_its_bound_of_the_exact_forces() -> None:
    # docs/behaviors/sfm.md, "The force tolerance": on 2,025 walkers with random velocities (and
    # two robots), each walker's social force differs from the exact one (tolerance 0) by at most
    # the bound of the pairs it may skip, and no other force changes.
    world = _large_crowd()
    st = world.state
    st.robots.velocity[0] = [(0.3, 0.2), (0.0, 0.4)]
    results = {}
    for tolerance in (0.0, 1e-4, 1e-3, 1e-2):
        world.behaviors["sfm"].params.force_tolerance = tolerance
        results[tolerance] = _decide(world)[1]
    position = st.pedestrians.position[0]
    others = np.concatenate([position, st.robots.position[0]])
    within = (((position[:, None] - others[None]) ** 2).sum(-1) <= 64.0).sum(1) - 1  # not itself
    exact = results[0.0]
    for tolerance in (1e-4, 1e-3, 1e-2):
        gap = np.linalg.norm(results[tolerance]["sfm/social"][0] - exact["sfm/social"][0], axis=-1)
        bound = skipped_pairs_bound(tolerance, within)
        assert np.all(gap <= bound * (1.0 + 1e-9)), (tolerance, np.max(gap / bound))
        assert gap.max() > 0.0, tolerance  # pairs were skipped
        for key in ("sfm/desired", "sfm/obstacle", "sfm/look_ahead"):
            np.testing.assert_array_equal(results[tolerance][key], exact[key])


def test_the_force_tolerance_keeps_trajectories_close_to_the_exact_ones() -> None:
    # The default tolerance (1e-3) against every pair within 8 m, over 1 s of the dense 400-walker
    # crowd with random velocities (measured: median 0.9 mm, 95 % 2.1 cm, all 4.3 cm): the order of
    # the 8 m cut-off's own effect (test above); a crowd is chaotic, longer runs drift further.
    gap = _gaps_after_one_second({"force_tolerance": 1e-3}, {"force_tolerance": 0.0})
    assert np.percentile(gap, 95) < 0.025, np.percentile(gap, 95)
    assert gap.max() < 0.05, gap.max()
    assert gap.max() > 0.0


# --- the look-ahead sector and the thread pool: the same numbers as the plain loops ------------


def test_sector_votes_equal_the_full_disc_votes_on_a_large_random_scene() -> None:
    # The look-ahead vote visits only the grid cells that meet its sector (0.3 rad either side of
    # e, look_ahead_range long). On two large random crowds (one with far outliers in the border
    # cells), directions at random angles and exactly along the axes and diagonals, and grids of
    # several cell sizes, every count equals the one over the whole disc and the all-pairs one.
    from pedsimkit.behaviors._sfm_kernel import look_ahead_votes
    from pedsimkit.core.neighbors import NeighborIndex

    # The third crowd walks mostly one way (a tenth against it), so that many cells hold no walker
    # that could vote and are skipped whole.
    rng = np.random.default_rng(5)
    n = 3000
    dense = np.concatenate([rng.uniform(0.0, 40.0, (n - 10, 2)), rng.uniform(-200.0, 200.0, (10, 2))])
    position = np.stack([rng.uniform(0.0, 150.0, (n, 2)), dense, rng.uniform(0.0, 60.0, (n, 2))])
    velocity = rng.normal(0.0, 0.8, (3, n, 2))
    velocity[2] = rng.normal(0.0, 0.15, (n, 2)) + np.array([0.8, 0.3])
    velocity[2, ::10] *= -1.0
    velocity[:, ::17] = 0.0  # standing: never votes
    angle = rng.uniform(-np.pi, np.pi, (3, n))
    direction = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    s = math.sqrt(0.5)
    exact = np.array([(1, 0), (0, 1), (-1, 0), (0, -1), (s, s), (-s, s), (-s, -s), (s, -s)], float)
    direction[:, ::3] = exact[rng.integers(0, 8, (3, len(range(0, n, 3))))]
    direction[:, ::29] = 0.0  # at the goal: no vote
    valid = rng.random((3, n)) < 0.95
    controlled = valid & (rng.random((3, n)) < 0.7)
    everyone = NeighborIndex.build(position, valid, min_cell=1e6)
    for min_cell in (0.0, 3.0, 25.0):
        index = NeighborIndex.build(position, valid, min_cell=min_cell)
        for look_range in (20.0, 7.5):
            votes = {}
            for name, ix, sector in (("sector", index, True), ("disc", index, False), ("all", everyone, False)):
                grid = (ix.origin, ix.cell, ix.dims, ix.cell_start, ix.cell_items)
                votes[name] = look_ahead_votes(
                    position, velocity, valid, direction, controlled, *grid, look_range, sector
                )
            np.testing.assert_array_equal(votes["sector"], votes["disc"])
            np.testing.assert_array_equal(votes["sector"], votes["all"])
            assert np.count_nonzero(votes["sector"]) > n // 5  # most controlled walkers see a voter


@pytest.mark.parametrize("tolerance", [0.0, 1e-3])
def test_the_result_does_not_depend_on_the_thread_pool(monkeypatch, tolerance: float) -> None:
    # Above 1024 walkers the kernel runs on numba's threads: the pairs in parallel into one table,
    # added in slot order, each walker decided on its own. Bit for bit the serial result.
    import pedsimkit.behaviors.sfm as sfm_module

    world = _large_crowd()
    world.behaviors["sfm"].params.force_tolerance = tolerance
    world.state.robots.velocity[0] = [(0.3, 0.2), (0.0, 0.4)]
    results = []
    for threshold in (10**9, 0):  # serial, then always parallel
        monkeypatch.setattr(sfm_module, "_PARALLEL_MIN_WALKERS", threshold)
        results.append(_decide(world))
    np.testing.assert_array_equal(results[0][0], results[1][0])
    for key in results[0][1]:
        np.testing.assert_array_equal(results[0][1][key], results[1][1][key])
    assert np.count_nonzero(results[0][1]["sfm/look_ahead"]) > 0
