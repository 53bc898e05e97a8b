"""Distance to a goal around static obstacles, on a grid (the look-ahead expert's cost-to-go).

A straight-line cost-to-go traps a short-horizon planner in front of an obstacle between it and
its goal; the shortest free path does not. The field is Dijkstra's algorithm on an 8-connected grid
(which overestimates a straight distance by at most 8.2 %): cells where a robot of the given radius
would overlap an obstacle are impassable, cells within a margin of that cost more per metre, so
paths keep their distance where they can and the field stays finite next to an obstacle.
"""

from __future__ import annotations

import heapq

import numba
import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.geometry import inside_convex_polygons, point_segment_distance

__all__ = ["NavigationField", "geodesic_distance", "obstacle_clearance"]

SQRT2 = float(np.sqrt(2.0))


@numba.njit(cache=True)
def geodesic_distance(weight: NDArray[np.float64], goal_row: int, goal_col: int, cell: float) -> NDArray[np.float64]:
    """(H, W) m: weighted length of the shortest 8-connected path from each cell to the goal cell;
    a move into a cell costs its length (m) times that cell's ``weight`` (``inf``: impassable)."""
    rows, cols = weight.shape
    distance = np.full((rows, cols), np.inf)
    distance[goal_row, goal_col] = 0.0
    queue = [(0.0, goal_row * cols + goal_col)]
    while queue:
        d, flat = heapq.heappop(queue)
        row, col = flat // cols, flat % cols
        if d > distance[row, col]:
            continue
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                if dr == 0 and dc == 0:
                    continue
                r, c = row + dr, col + dc
                if r < 0 or c < 0 or r >= rows or c >= cols or not np.isfinite(weight[r, c]):
                    continue
                nd = d + weight[r, c] * cell * (1.4142135623730951 if dr != 0 and dc != 0 else 1.0)
                if nd < distance[r, c]:
                    distance[r, c] = nd
                    heapq.heappush(queue, (nd, r * cols + c))
    return distance


def obstacle_clearance(
    centres: NDArray[np.float64],
    circles: NDArray[np.float64],
    starts: NDArray[np.float64],
    ends: NDArray[np.float64],
    polygon_id: NDArray[np.int64],
    bounds: NDArray[np.float64] | None,
) -> NDArray[np.float64]:
    """(H, W) m: distance from each cell centre to the nearest circle, polygon edge or wall; -1
    inside a polygon. A robot of radius r centred there overlaps an obstacle where it is below r,
    so one clearance serves every robot radius and margin.

    Args:
        centres: (H, W, 2) m, world frame.
        circles: (C, 3) (x, y, radius) m, valid ones only.
        starts, ends: (V, 2) m, the valid polygon edges (counter-clockwise, obstacle on the left).
        polygon_id: (V,) polygon of each edge.
        bounds: (x_min, y_min, x_max, y_max) m of the walled room, or None without walls.
    """
    clearance = np.full(centres.shape[:2], np.inf)
    for x, y, r in circles:
        clearance = np.minimum(clearance, np.hypot(centres[..., 0] - x, centres[..., 1] - y) - r)
    if len(starts):
        edges = point_segment_distance(centres[:, :, None, :], starts, ends).min(axis=-1)
        flat = centres.reshape(-1, 2)
        inside = inside_convex_polygons(flat, starts, ends, polygon_id, np.ones(len(starts), bool))
        clearance = np.minimum(clearance, np.where(inside.reshape(centres.shape[:2]), -1.0, edges))
    if bounds is not None:
        x, y = centres[..., 0], centres[..., 1]
        walls = np.minimum.reduce([x - bounds[0], y - bounds[1], bounds[2] - x, bounds[3] - y])
        clearance = np.minimum(clearance, walls)
    return clearance


class NavigationField:
    """Shortest free-path distances (m) to one goal, with the direction to follow, on a grid."""

    def __init__(
        self,
        goal: NDArray[np.float64],
        origin: NDArray[np.float64],
        weight: NDArray[np.float64],
        cell: float,
    ) -> None:
        """``origin``: (2,) m, world position of cell (0, 0)'s centre; ``weight``: (H, W), the cost
        per metre of entering each cell (1 free, more near obstacles, ``inf`` blocked)."""
        self.origin, self.cell = origin, cell
        rows, cols = weight.shape
        goal_cell = np.clip(np.round((goal - origin) / cell).astype(np.int64), 0, [cols - 1, rows - 1])
        self.distance = geodesic_distance(weight, int(goal_cell[1]), int(goal_cell[0]), cell)

    def lookup(self, points: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """At ``points`` (..., 2) m: the weighted distance to the goal (m; ``inf`` in a blocked cell) and the
        unit direction (..., 2) toward the free neighbour cell nearest to the goal."""
        rows, cols = self.distance.shape
        col_row = np.round((points - self.origin) / self.cell).astype(np.int64)
        col = np.clip(col_row[..., 0], 0, cols - 1)
        row = np.clip(col_row[..., 1], 0, rows - 1)
        here = self.distance[row, col]
        best = np.full(here.shape, np.inf)
        direction = np.zeros((*here.shape, 2))
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if dr == 0 and dc == 0:
                    continue
                r, c = np.clip(row + dr, 0, rows - 1), np.clip(col + dc, 0, cols - 1)
                value = self.distance[r, c] + self.cell * (SQRT2 if dr and dc else 1.0)
                better = value < best
                best = np.where(better, value, best)
                direction[better] = np.array([dc, dr], float) / (SQRT2 if dr and dc else 1.0)
        return here, direction
