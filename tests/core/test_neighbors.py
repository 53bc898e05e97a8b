"""The neighbour index against brute force on large random scenes: pairs, disc queries, overlap
counts after a move, and the world's cached index."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pedsimkit.core import PedestrianSpec, RobotSpec, Scene, World, WorldConfig
from pedsimkit.core.neighbors import NeighborIndex


def _crowd(rng: np.random.Generator, envs: int = 3, count: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    """(E, N, 2) positions: a dense cluster, a sparse field and far outliers; (E, N) members with holes."""
    pos = np.concatenate(
        [
            rng.normal(0.0, 4.0, (envs, count // 2, 2)),
            rng.uniform(-60.0, 60.0, (envs, count // 2 - 2, 2)),
            np.broadcast_to([[-900.0, 5.0], [1e4, -3e3]], (envs, 2, 2)),
        ],
        axis=1,
    )
    members = rng.random(pos.shape[:2]) < 0.9
    members[-1] = False  # an environment without anyone
    return pos, members


def _brute_pairs(pos: np.ndarray, use: np.ndarray, distance: np.ndarray | float) -> np.ndarray:
    """(P, 3) rows (env, i, j), i < j, sorted: every pair closer than ``distance`` (per environment)."""
    rows = []
    for e in range(pos.shape[0]):
        reach = np.broadcast_to(distance, (pos.shape[0],))[e]
        idx = np.flatnonzero(use[e])
        p = pos[e, idx]
        d2 = np.sum((p[:, None] - p[None]) ** 2, axis=-1)
        a, b = np.nonzero(np.triu(d2 < reach**2, k=1))  # row-major: sorted by i, then j
        rows.append(np.stack([np.full(len(a), e), idx[a], idx[b]], axis=1))
    return np.concatenate(rows)


@pytest.mark.parametrize("distance", [0.6, 2.5, 8.0])
def test_pairs_within_equal_brute_force(distance: float) -> None:
    pos, members = _crowd(np.random.default_rng(1))
    index = NeighborIndex.build(pos, members)
    got = np.stack(index.pairs_within(distance), axis=1)
    assert len(got) > 1000
    assert np.array_equal(got, _brute_pairs(pos, members, distance))  # same pairs, once each, same order


def test_pairs_within_respect_a_mask_and_per_environment_distances() -> None:
    rng = np.random.default_rng(2)
    pos, members = _crowd(rng, envs=2, count=1000)
    mask = rng.random(members.shape) < 0.5
    index = NeighborIndex.build(pos, members)
    got = np.stack(index.pairs_within(np.array([1.0, 3.0]), mask=mask), axis=1)
    assert np.array_equal(got, _brute_pairs(pos, members & mask, np.array([1.0, 3.0])))


def test_within_equals_brute_force_also_outside_the_grid() -> None:
    rng = np.random.default_rng(3)
    pos, members = _crowd(rng, envs=1, count=4000)
    index = NeighborIndex.build(pos, members)
    for point in [(0.0, 0.0), (59.0, -59.0), (-2000.0, 0.0), (3.3, 1e4)]:
        for distance in (0.5, 6.0, 1500.0):
            got = index.within(0, np.array(point), distance)
            near = np.sum((pos[0] - np.array(point)) ** 2, axis=-1) < distance**2
            assert np.array_equal(got, np.flatnonzero(near & members[0]))


def test_overlap_count_after_a_move_equals_brute_force() -> None:
    rng = np.random.default_rng(4)
    pos, members = _crowd(rng)
    index = NeighborIndex.build(pos, members)
    moved = pos + rng.uniform(-0.4, 0.4, pos.shape) * (rng.random(pos.shape[:2]) < 0.3)[..., None]
    radius = rng.uniform(0.2, 0.4, members.shape)
    valid = members & (rng.random(members.shape) < 0.95)
    got = index.count_overlaps(moved, radius, valid)
    for e in range(pos.shape[0]):
        idx = np.flatnonzero(valid[e])
        d2 = np.sum((moved[e, idx][:, None] - moved[e, idx][None]) ** 2, axis=-1)
        reach = radius[e, idx][:, None] + radius[e, idx][None]
        assert got[e] == np.count_nonzero(np.triu(d2 < reach**2, k=1))
    assert got[:2].min() > 100  # the dense cluster overlaps: the test is not vacuous


def test_one_cell_index_is_the_all_pairs_reference() -> None:
    pos, members = _crowd(np.random.default_rng(5), envs=1, count=800)
    one_cell = NeighborIndex.build(pos, members, min_cell=1e6)
    assert tuple(one_cell.dims[0]) == (1, 1)
    a = one_cell.pairs_within(3.0)
    b = NeighborIndex.build(pos, members).pairs_within(3.0)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_world_builds_one_index_per_step_and_rebuilds_after_an_edit() -> None:
    peds = [PedestrianSpec((float(x), float(y)), (float(-x), float(-y)), "orca") for x in range(-5, 6) for y in (-2, 2)]
    world = World([Scene(pedestrians=peds)], WorldConfig(dt=0.1), seed=0)
    st = world.state
    first = st.neighbor_index()
    assert st.neighbor_index() is first  # cached while nothing moved
    world.step()
    second = st.neighbor_index()
    assert second is not first and np.array_equal(second.position, st.pedestrians.position)
    st.pedestrians.position[0, 0] += 0.5  # an in-place edit is noticed, not served stale
    assert st.neighbor_index() is not second


def test_world_overlap_counts_equal_brute_force_while_crowds_cross() -> None:
    # Two blocks walk straight through each other (no avoidance): overlaps come and go.
    rng = np.random.default_rng(6)
    peds = []
    for side in (-1.0, 1.0):
        for x in np.arange(0.0, 6.0, 0.8):
            for y in np.arange(0.0, 9.0, 0.8):
                start = (side * (4.0 + x) + rng.uniform(-0.05, 0.05), y)
                peds.append(
                    PedestrianSpec(
                        start,
                        (-side * 20.0, y + side),
                        "constant-velocity",
                        max_speed=1.2,
                        velocity=(-side * rng.uniform(0.8, 1.2), side * 0.1),
                    )
                )
    world = World([Scene(pedestrians=peds)], WorldConfig(dt=0.1), seed=0)
    seen = 0
    for _ in range(80):
        events = world.step()
        p = world.state.pedestrians
        d2 = np.sum((p.position[0][:, None] - p.position[0][None]) ** 2, axis=-1)
        reach = p.radius[0][:, None] + p.radius[0][None]
        both = p.valid[0][:, None] & p.valid[0][None]
        assert events.pedestrian_collisions[0] == np.count_nonzero(np.triu((d2 < reach**2) & both, k=1))
        seen += int(events.pedestrian_collisions[0])
    assert seen > 50


def _brute_nearest(
    query: np.ndarray,
    query_radius: np.ndarray,
    query_mask: np.ndarray,
    position: np.ndarray,
    radius: np.ndarray,
    valid: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The loop the index replaces: every valid member of every query, the lowest slot on a tie."""
    best = np.full(query_mask.shape, np.inf)
    which = np.full(query_mask.shape, -1)
    for e, q in zip(*np.nonzero(query_mask), strict=True):
        for i in np.flatnonzero(valid[e]):
            dx, dy = query[e, q] - position[e, i]
            gap = math.sqrt(dx * dx + dy * dy) - query_radius[e, q] - radius[e, i]
            if gap < best[e, q]:
                best[e, q], which[e, q] = gap, i
    return best, which


def test_nearest_after_a_move_equals_brute_force() -> None:
    rng = np.random.default_rng(7)
    pos, members = _crowd(rng, envs=3, count=1500)
    pos[:, 10] = pos[:, 11]  # two members on one spot: a tie, the lower slot wins
    index = NeighborIndex.build(pos, members)
    moved = pos + rng.uniform(-0.4, 0.4, pos.shape) * (rng.random(pos.shape[:2]) < 0.3)[..., None]
    radius = rng.uniform(0.2, 0.4, members.shape)
    valid = members & (rng.random(members.shape) < 0.95)
    # Queries inside the crowd, in the sparse field, far outside the grid, on the tied pair.
    query = np.concatenate(
        [rng.normal(0.0, 4.0, (3, 6, 2)), rng.uniform(-70, 70, (3, 6, 2)), np.broadcast_to([[5e3, -5e3]], (3, 1, 2))],
        axis=1,
    )
    query[:, 0] = moved[:, 10] + 1e-3
    query_radius = rng.uniform(0.1, 0.5, query.shape[:2])
    query_mask = rng.random(query.shape[:2]) < 0.9
    got = index.nearest(query, query_radius, query_mask, moved, radius, valid)
    expected = _brute_nearest(query, query_radius, query_mask, moved, radius, valid)
    np.testing.assert_array_equal(got[0], expected[0])  # the same floats, not merely close
    np.testing.assert_array_equal(got[1], expected[1])
    assert np.isinf(got[0][-1]).all() and (got[1][-1] == -1).all()  # the empty environment
    assert np.isfinite(got[0][:2][query_mask[:2]]).all()


def test_world_index_covers_the_robots_present_and_follows_them() -> None:
    peds = [PedestrianSpec((float(x), 0.0), (float(x), 9.0), "orca") for x in range(-5, 6)]
    robots = [RobotSpec((-3.0, 5.0), (3.0, 5.0)), RobotSpec((3.0, 5.0), (-3.0, 5.0))]
    world = World([Scene(pedestrians=peds, robots=robots)], WorldConfig(dt=0.1, kinematics="holonomic"), seed=0)
    st = world.state
    index = st.neighbor_index()
    assert np.array_equal(index.robots.members, st.robots.present)
    assert np.array_equal(index.robots.within(0, np.array([-3.0, 5.5]), 1.0), [0])
    world.step(np.array([[[0.5, 0.0], [0.0, 0.0]]]))
    moved = st.neighbor_index()
    assert moved is not index and np.array_equal(moved.robots.position, st.robots.position)
    world.park_robots(np.array([[False, True]]))
    assert np.array_equal(st.neighbor_index().robots.members, [[True, False]])  # parked: not in the index
    view = st.view(robots=dataclasses.replace(st.robots, radius=st.robots.radius + 0.1))
    assert view.neighbor_index() is st.neighbor_index()  # a view with other radii shares the index
