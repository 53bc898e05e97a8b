"""The neighbour index: one uniform grid (cell list) per environment over the pedestrians.

The world builds it once per step, from the positions every strategy reads (the pre-step state),
and every per-step pair search uses it: the strategies' neighbour searches (``sfm``, any
third-party strategy), and the world's own pedestrian-overlap count after the step (queried with
the distance anyone moved as a margin). Get it with :meth:`WorldState.neighbor_index`; it is
rebuilt only when the pedestrians' positions or membership changed.

The grid of each environment covers the pedestrian slots that exist (``PedestrianState.exists``,
present or scheduled for later), with about two of them per cell; a query filters by whatever
mask it needs (usually ``valid``). Cost: building O(N) per environment, a query within distance
d visits about (2 d / cell + 1)² cells. See docs/plugins.md ("The neighbour index").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core import _grid
from pedsimkit.core._grid import build_grids, cell_span

__all__ = ["NeighborIndex", "build_grids", "cell_span"]
"""``build_grids`` and ``cell_span`` are the numba grid kernels, for plug-ins' own numba code."""

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class NeighborIndex:
    """A uniform grid per environment over pedestrian slots ``members``.

    Attributes:
        position: (E, N, 2) float64, m, world frame: the positions it was built from (a copy).
        members: (E, N) bool: the slots in the grid.
        origin: (E, 2) float64, m: lower-left corner of each environment's grid.
        cell: (E,) float64, m: cell side.
        dims: (E, 2) int64: cells along x and y (nx, ny); cell (gx, gy) has number gy * nx + gx.
        cell_start: (E, 4 N + 5) int64: members of cell c are ``cell_items[e, cell_start[e, c]:cell_start[e, c + 1]]``.
        cell_items: (E, N) int64: pedestrian slots, grouped by cell, ascending within a cell.

    numba kernels may take these arrays directly (``pedsimkit.core._grid.cell_span`` gives the cells
    to visit for a query disc); Python code uses :meth:`pairs_within`, :meth:`within` and
    :meth:`count_overlaps`.
    """

    position: FloatArray
    members: BoolArray
    origin: FloatArray
    cell: FloatArray
    dims: IntArray
    cell_start: IntArray
    cell_items: IntArray

    @classmethod
    def build(cls, position: FloatArray, members: BoolArray, min_cell: float = 0.0) -> NeighborIndex:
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
        return cls(pos, use, origin, cell, dims, cell_start, cell_items)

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
