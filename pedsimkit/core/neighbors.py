"""The neighbour index: one uniform grid (cell list) per environment over the pedestrians, and one
over the robots.

The world builds it once per step, from the positions every strategy reads (the pre-step state),
and every per-step pair search uses it: the strategies' neighbour searches (``orca`` over
pedestrians and robots, ``sfm``, any third-party strategy), the robot policies that search the crowd
(the ORCA robot), the world's own checks after the step (pedestrian overlaps, each robot's nearest
pedestrian; queried with the distance anyone moved as a margin) and the sensors that look at the
pedestrians near a robot. Get it with :meth:`WorldState.neighbor_index`; it is rebuilt only when
the pedestrians' or robots' positions or membership changed.

The pedestrian grid of each environment covers the pedestrian slots that exist
(``PedestrianState.exists``, present or scheduled for later), with about two of them per cell; the
robot grid (:attr:`NeighborIndex.robots`) covers the robots present. A query filters by whatever
mask it needs (usually ``valid``). Cost: building O(N + R) per environment, a query within distance
d visits about (2 d / cell + 1)² cells. See docs/plugins.md ("The neighbour index").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core import _grid
from pedsimkit.core._grid import build_grids, cell_span

__all__ = ["NeighborIndex", "PointGrid", "build_grids", "cell_span"]
"""``build_grids`` and ``cell_span`` are the numba grid kernels, for plug-ins' own numba code."""

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class PointGrid:
    """A uniform grid per environment over the point slots ``members`` (pedestrians, or robots).

    Attributes:
        position: (E, N, 2) float64, m, world frame: the positions it was built from (a copy).
        members: (E, N) bool: the slots in the grid.
        origin: (E, 2) float64, m: lower-left corner of each environment's grid.
        cell: (E,) float64, m: cell side.
        dims: (E, 2) int64: cells along x and y (nx, ny); cell (gx, gy) has number gy * nx + gx.
        cell_start: (E, 4 N + 5) int64: members of cell c are ``cell_items[e, cell_start[e, c]:cell_start[e, c + 1]]``.
        cell_items: (E, N) int64: slots, grouped by cell, ascending within a cell.

    numba kernels may take these arrays directly (``pedsimkit.core._grid.cell_span`` gives the cells
    to visit for a query disc); Python code uses :meth:`pairs_within`, :meth:`within`,
    :meth:`within_each`, :meth:`nearest` and :meth:`count_overlaps`.
    """

    position: FloatArray
    members: BoolArray
    origin: FloatArray
    cell: FloatArray
    dims: IntArray
    cell_start: IntArray
    cell_items: IntArray

    @classmethod
    def build(cls, position: FloatArray, members: BoolArray, min_cell: float = 0.0) -> PointGrid:
        """Grid the ``members`` (E, N) bool of ``position`` (E, N, 2) m.

        ``min_cell`` (m) forces cells at least that large; one wider than the scene puts everyone
        in one cell, which turns every query into the all-pairs loop (the tests' reference).
        """
        pos = np.ascontiguousarray(position, dtype=np.float64).copy()
        use = np.ascontiguousarray(members, dtype=np.bool_).copy()
        if pos.ndim != 3 or pos.shape[2] != 2 or use.shape != pos.shape[:2]:
            raise ValueError(f"position must be (E, N, 2) and members (E, N), got {pos.shape} and {use.shape}")
        e, n = use.shape
        origin = np.zeros((e, 2))
        cell = np.ones(e)
        dims = np.ones((e, 2), np.int64)
        cell_start = np.zeros((e, 4 * n + 5), np.int64)
        cell_items = np.zeros((e, n), np.int64)
        _grid.build_grids(pos, use, origin, cell, dims, cell_start, cell_items, float(min_cell))
        return PointGrid(pos, use, origin, cell, dims, cell_start, cell_items)

    def matches(self, position: FloatArray, members: BoolArray) -> bool:
        """True when built from exactly these positions (E, N, 2) and members (E, N)."""
        return bool(
            position.shape == self.position.shape
            and np.array_equal(members, self.members)
            and np.array_equal(position, self.position)
        )

    def _grid(self) -> tuple[FloatArray, FloatArray, IntArray, IntArray, IntArray]:
        return self.origin, self.cell, self.dims, self.cell_start, self.cell_items

    def pairs_within(
        self, distance: float | FloatArray, mask: BoolArray | None = None
    ) -> tuple[IntArray, IntArray, IntArray]:
        """Pairs (i < j) of members (and of ``mask`` (E, N), if given) closer than ``distance`` m.

        ``distance`` is one value or one per environment (E,); positions are the index's own.

        Returns:
            (env, i, j): (P,) int64 each, sorted by environment, then i, then j.
        """
        use = self.members if mask is None else self.members & np.asarray(mask, dtype=bool)
        reach = np.broadcast_to(np.asarray(distance, dtype=np.float64), (self.members.shape[0],)).copy()
        env, i, j = _grid.pairs_within(*self._grid(), self.position, np.ascontiguousarray(use), reach)
        return env, i, j

    def within(self, env: int, point: FloatArray, distance: float, mask: BoolArray | None = None) -> IntArray:
        """Members of environment ``env`` (and of ``mask`` (N,)) closer than ``distance`` m to ``point`` (2,) m.

        Returns: their slots, ascending (int64).
        """
        x0, y0 = self.origin[env]
        size = float(self.cell[env])
        nx, ny = (int(v) for v in self.dims[env])
        gx0, gx1, gy0, gy1 = _grid.cell_span(float(point[0]), float(point[1]), distance, x0, y0, size, nx, ny)
        gx = np.arange(gx0, gx1 + 1)
        cells = (np.arange(gy0, gy1 + 1)[:, None] * nx + gx[None, :]).ravel()
        starts, ends = self.cell_start[env, cells], self.cell_start[env, cells + 1]
        slots = np.concatenate([self.cell_items[env, s:t] for s, t in zip(starts, ends, strict=True)])
        near = np.sum((self.position[env, slots] - np.asarray(point)) ** 2, axis=-1) < distance**2
        chosen = slots[near]
        if mask is not None:
            chosen = chosen[np.asarray(mask, dtype=bool)[chosen]]
        result: IntArray = np.sort(chosen).astype(np.int64)
        return result

    def within_each(
        self,
        query: FloatArray,
        distance: float | FloatArray,
        query_mask: BoolArray | None = None,
        mask: BoolArray | None = None,
    ) -> IntArray:
        """Members (and of ``mask`` (E, N)) closer than ``distance`` m to each query point, all at once.

        Args:
            query: (E, Q, 2) m, world frame, e.g. the robots' positions.
            distance: m, one value or (E, Q).
            query_mask: (E, Q) the queries to answer (default all); the others get no slots.
            mask: (E, N) which members count (default all).

        Returns:
            (E, Q, M) int64: each query's slots, ascending, padded with -1 (M = the largest count).
        """
        points = np.ascontiguousarray(query, dtype=np.float64)
        shape = points.shape[:2]
        use = self.members if mask is None else self.members & np.asarray(mask, dtype=bool)
        asked = np.ones(shape, bool) if query_mask is None else np.asarray(query_mask, dtype=bool)
        reach = np.ascontiguousarray(np.broadcast_to(np.asarray(distance, dtype=np.float64), shape))
        slots: IntArray = _grid.members_within(
            *self._grid(), self.position, np.ascontiguousarray(use), points, reach, np.ascontiguousarray(asked)
        )
        return slots

    def count_overlaps(self, position: FloatArray, radius: FloatArray, valid: BoolArray) -> IntArray:
        """Overlapping pairs of ``valid`` (E, N) discs per environment at ``position`` (E, N, 2) m.

        ``position`` may differ from the index's positions (the world counts after the step with
        the grid of the step's start): the query widens by the largest distance a member moved.
        ``radius``: (E, N) m. Returns (E,) int64, each pair once.
        """
        moved = np.linalg.norm(np.asarray(position) - self.position, axis=-1)
        margin = np.max(np.where(self.members, moved, 0.0), axis=1, initial=0.0)
        if np.any(valid & ~self.members):
            raise ValueError("count_overlaps: a valid pedestrian is not in the index (rebuild it)")
        counts: IntArray = _grid.count_overlaps(
            *self._grid(),
            self.position,
            np.ascontiguousarray(position, dtype=np.float64),
            np.ascontiguousarray(radius, dtype=np.float64),
            np.ascontiguousarray(valid, dtype=np.bool_),
            margin,
        )
        return counts

    def nearest(
        self,
        query: FloatArray,
        query_radius: FloatArray,
        query_mask: BoolArray,
        position: FloatArray,
        radius: FloatArray,
        valid: BoolArray,
    ) -> tuple[FloatArray, IntArray]:
        """Nearest ``valid`` member of every query disc, by surface-to-surface distance.

        ``position`` (E, N, 2) m may differ from the index's positions (the world asks after the
        step with the grid of the step's start): the search widens by the largest distance a member
        moved. Distances are ``sqrt(dx² + dy²) - query_radius - radius`` at ``position``, as a loop
        over every member computes them, and the lowest slot wins a tie.

        Args:
            query: (E, Q, 2) m; query_radius: (E, Q) m; query_mask: (E, Q) the queries to answer.
            position: (E, N, 2) m; radius: (E, N) m; valid: (E, N), a subset of the members.

        Returns:
            distance (E, Q) float64 m (inf where none: no valid member, or the query is masked) and
            slot (E, Q) int64 (-1 where none).
        """
        moved = np.linalg.norm(np.asarray(position) - self.position, axis=-1)
        margin = np.max(np.where(self.members, moved, 0.0), axis=1, initial=0.0)
        if np.any(valid & ~self.members):
            raise ValueError("nearest: a valid member is not in the index (rebuild it)")
        distance, slot = _grid.nearest_members(
            *self._grid(),
            self.position,
            np.ascontiguousarray(position, dtype=np.float64),
            np.ascontiguousarray(radius, dtype=np.float64),
            np.ascontiguousarray(valid, dtype=np.bool_),
            margin,
            np.ascontiguousarray(query, dtype=np.float64),
            np.ascontiguousarray(query_radius, dtype=np.float64),
            np.ascontiguousarray(query_mask, dtype=np.bool_),
        )
        return distance, slot


@dataclass(frozen=True)
class NeighborIndex(PointGrid):
    """The world's neighbour index: the grid over pedestrian slots (this object's own
    :class:`PointGrid` attributes and queries) and :attr:`robots`, the grid over robot slots.

    Attributes:
        robots: the :class:`PointGrid` over the robots, (E, R) slots; members: the robots present.
    """

    robots: PointGrid

    @classmethod
    def build(
        cls,
        position: FloatArray,
        members: BoolArray,
        min_cell: float = 0.0,
        robot_position: FloatArray | None = None,
        robot_members: BoolArray | None = None,
    ) -> NeighborIndex:
        """Grid the pedestrian ``members`` (E, N) bool of ``position`` (E, N, 2) m and the robot
        ``robot_members`` (E, R) of ``robot_position`` (E, R, 2) m (none when not given).

        ``min_cell`` (m) forces pedestrian cells at least that large; one wider than the scene puts
        everyone in one cell, which turns every query into the all-pairs loop (the tests' reference).
        """
        peds = PointGrid.build(position, members, min_cell)
        num_envs = peds.members.shape[0]
        if robot_position is None:
            robot_position = np.zeros((num_envs, 0, 2))
        if robot_members is None:
            robot_members = np.zeros(np.shape(robot_position)[:2], bool)
        robots = PointGrid.build(robot_position, robot_members)
        if robots.members.shape[0] != num_envs:
            raise ValueError(f"robots cover {robots.members.shape[0]} environments, pedestrians {num_envs}")
        return cls(
            peds.position, peds.members, peds.origin, peds.cell, peds.dims, peds.cell_start, peds.cell_items, robots
        )
