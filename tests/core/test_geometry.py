"""The shared geometry helpers against independent computations."""

import numpy as np
from matplotlib.path import Path

from pedsimkit.core.geometry import circle_polygon, inside_convex_polygons
from pedsimkit.policies._navigation_field import obstacle_clearance


def _polygon_edges(polygons: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    starts = np.concatenate(polygons)
    ends = np.concatenate([np.roll(p, -1, axis=0) for p in polygons])
    ids = np.concatenate([np.full(len(p), k) for k, p in enumerate(polygons)])
    return starts, ends, ids


def test_inside_convex_polygons_agrees_with_matplotlib_on_random_points():
    rng = np.random.default_rng(3)
    polygons = [circle_polygon(rng.uniform(-3, 3, 2), rng.uniform(0.3, 1.5), int(rng.integers(3, 9))) for _ in range(5)]
    starts, ends, ids = _polygon_edges(polygons)
    points = rng.uniform(-4, 4, (2000, 2))
    expected = np.zeros(len(points), bool)
    for polygon in polygons:
        expected |= Path(polygon).contains_points(points)
    got = inside_convex_polygons(points, starts, ends, ids, np.ones(len(starts), bool))
    assert got.sum() > 100  # the random points hit the polygons often enough to test something
    assert np.array_equal(got, expected)


def test_inside_convex_polygons_batches_and_ignores_padding():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    starts, ends, ids = _polygon_edges([square])
    # Two environments: the second has the square's edges marked invalid (padding, id -1).
    starts2 = np.stack([starts, starts])
    ends2 = np.stack([ends, ends])
    ids2 = np.stack([ids, np.full_like(ids, -1)])
    valid = np.stack([np.ones(4, bool), np.zeros(4, bool)])
    points = np.array([[[0.5, 0.5], [1.5, 0.5], [1.0, 0.5]]] * 2)  # inside, outside, on an edge
    got = inside_convex_polygons(points, starts2, ends2, ids2, valid)
    assert got.tolist() == [[True, False, True], [False, False, False]]


def test_obstacle_clearance_is_the_distance_to_the_nearest_obstacle():
    square = np.array([[2.0, 2.0], [3.0, 2.0], [3.0, 3.0], [2.0, 3.0]])
    starts, ends, ids = _polygon_edges([square])
    circles = np.array([[6.0, 6.0, 0.5]])
    xs = np.linspace(0.05, 9.95, 100)
    centres = np.stack(np.meshgrid(xs, xs, indexing="xy"), axis=-1)
    clearance = obstacle_clearance(centres, circles, starts, ends, ids, np.array([0.0, 0.0, 10.0, 10.0]))
    # Brute force: densely sampled obstacle outlines and the walls.
    t = np.linspace(0.0, 1.0, 400, endpoint=False)[:, None]
    outline = np.concatenate([s + t * (e - s) for s, e in zip(starts, ends, strict=True)])
    angle = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    ring = circles[0, :2] + 0.5 * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    flat = centres.reshape(-1, 2)
    to_square = np.linalg.norm(flat[:, None] - outline[None], axis=-1).min(axis=1)
    inside = Path(square).contains_points(flat)
    to_square = np.where(inside, -1.0, to_square)
    to_circle = np.linalg.norm(flat[:, None] - ring[None], axis=-1).min(axis=1)
    to_circle = np.where(np.linalg.norm(flat - circles[0, :2], axis=1) < 0.5, -1.0, to_circle)
    walls = np.minimum.reduce([flat[:, 0], flat[:, 1], 10 - flat[:, 0], 10 - flat[:, 1]])
    expected = np.minimum.reduce([to_square, np.maximum(to_circle, -1.0), walls]).reshape(clearance.shape)
    outside = expected > 0
    assert np.allclose(clearance[outside], expected[outside], atol=0.005)
    assert np.all(clearance[~outside & (expected == -1.0)] <= 0.0)
