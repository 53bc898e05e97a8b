"""Small batched geometry helpers shared by the world, the scenarios and the plug-ins.

All functions broadcast over leading axes; the last axis of a point is (x, y) in metres.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from pedsimkit.core.state import WorldState

__all__ = [
    "EPSILON",
    "circle_polygon",
    "cross2",
    "inside_convex_polygons",
    "is_convex_polygon",
    "point_segment_distance",
    "polygon_signed_area",
    "preferred_velocity",
    "rotate",
    "wrap_angle",
]

FloatArray = NDArray[np.float64]

EPSILON = 1e-9
"""Tolerance below which lengths and areas count as zero."""


def cross2(a: FloatArray, b: FloatArray) -> FloatArray:
    """2-D cross product a_x b_y - a_y b_x over the last axis."""
    result: FloatArray = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return result


def wrap_angle(angle: FloatArray | float) -> FloatArray:
    """Wrap angles (rad) to [-pi, pi)."""
    wrapped: FloatArray = (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi
    return wrapped


def rotate(vectors: FloatArray, angle: FloatArray) -> FloatArray:
    """Rotate (..., 2) vectors counter-clockwise by ``angle`` (...,) rad."""
    c, s = np.cos(angle), np.sin(angle)
    x, y = vectors[..., 0], vectors[..., 1]
    out: FloatArray = np.stack([c * x - s * y, s * x + c * y], axis=-1)
    return out


def point_segment_distance(points: FloatArray, starts: FloatArray, ends: FloatArray) -> FloatArray:
    """Euclidean distance from points to segments, broadcast over leading axes.

    Args:
        points: (..., 2) m.
        starts: (..., 2) m, segment start.
        ends: (..., 2) m, segment end.

    Returns:
        (...) m.
    """
    seg = ends - starts
    length_sq = np.sum(seg * seg, axis=-1)
    t = np.sum((points - starts) * seg, axis=-1) / np.maximum(length_sq, EPSILON)
    t = np.clip(t, 0.0, 1.0)
    closest = starts + t[..., None] * seg
    dist: FloatArray = np.linalg.norm(points - closest, axis=-1)
    return dist


def inside_convex_polygons(
    points: FloatArray,
    starts: FloatArray,
    ends: FloatArray,
    polygon_id: NDArray[np.int64],
    valid: NDArray[np.bool_],
) -> NDArray[np.bool_]:
    """Whether each point lies inside (or on the outline of) any of the convex polygons.

    A point is inside a counter-clockwise convex polygon when it is left of, or on, every edge.
    Broadcasts over leading axes ``...`` (e.g. environments).

    Args:
        points: (..., P, 2) m.
        starts, ends: (..., V, 2) m, the polygons' edges, counter-clockwise.
        polygon_id: (..., V) int, the polygon of each edge (-1 padding).
        valid: (..., V) bool, the edges that exist.

    Returns:
        (..., P) bool.
    """
    rel = points[..., :, None, :] - starts[..., None, :, :]  # (..., P, V, 2)
    edges = np.broadcast_to((ends - starts)[..., None, :, :], rel.shape)
    outside_edge = (cross2(edges, rel) < 0.0) & valid[..., None, :]  # (..., P, V)
    inside = np.zeros(points.shape[:-1], bool)
    polygon_count = int(polygon_id.max()) + 1 if polygon_id.size else 0
    for k in range(polygon_count):  # a few polygons per scene: the loop is over shapes, not agents
        member = ((polygon_id == k) & valid)[..., None, :]  # (..., 1, V)
        inside |= member.any(axis=-1) & ~np.any(outside_edge & member, axis=-1)
    return inside


def polygon_signed_area(vertices: FloatArray) -> float:
    """Signed area (m^2) of a polygon (K, 2): positive when counter-clockwise."""
    nxt = np.roll(vertices, -1, axis=0)
    return float(0.5 * np.sum(cross2(vertices, nxt)))


def is_convex_polygon(vertices: FloatArray) -> bool:
    """True when the (K, 2) polygon (K >= 3, either orientation) is strictly convex.

    Collinear vertices are allowed; a reflex vertex or a self-intersecting outline is not.
    """
    edges = np.roll(vertices, -1, axis=0) - vertices
    turns = cross2(edges, np.roll(edges, -1, axis=0))
    significant = turns[np.abs(turns) > EPSILON]
    if significant.size == 0:
        return False
    if not (np.all(significant > 0) or np.all(significant < 0)):
        return False
    # A convex outline turns by exactly one full circle; a star-shaped self-intersection turns more.
    headings = np.arctan2(edges[:, 1], edges[:, 0])
    total_turn = np.sum(np.abs(wrap_angle(np.roll(headings, -1) - headings)))
    return bool(abs(total_turn - 2.0 * np.pi) < 1e-6)


def circle_polygon(center: FloatArray, radius: float, sides: int) -> FloatArray:
    """Counter-clockwise regular polygon (sides, 2) circumscribing a circle (m)."""
    circumradius = radius / np.cos(np.pi / sides)
    angles = 2.0 * np.pi * np.arange(sides) / sides
    polygon: FloatArray = np.asarray(center, dtype=np.float64) + circumradius * np.stack(
        [np.cos(angles), np.sin(angles)], axis=-1
    )
    return polygon


def preferred_velocity(world: WorldState, slow_down: bool = True) -> FloatArray:
    """Velocity toward the goal at max speed, slowed so as not to overshoot in one step (RVO2 examples).

    Shared by the built-in strategies and the ``orca`` robot policy; plug-ins may use it too.

    Returns:
        (E, N, 2) float64, m/s, world frame; zero for padding slots and pedestrians at their goal.
    """
    p = world.pedestrians
    to_goal = p.goal - p.position
    dist = np.linalg.norm(to_goal, axis=-1)
    speed = p.max_speed
    if slow_down:
        speed = np.minimum(speed, dist / world.dt)
    velocity: FloatArray = to_goal * (speed / np.maximum(dist, 1e-12))[..., None]
    velocity[~p.valid] = 0.0
    return velocity
