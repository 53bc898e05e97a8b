"""numba kernels of the neighbour index: a uniform grid (cell list) per environment.

The grid of an environment is laid out from its own members only (origin, cell size, cell count),
and every query visits cells in a fixed order, so the result for one environment never depends on
the other environments of a batch. Units: m.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "build_grids",
    "cell_span",
    "count_overlaps",
    "grid_layout",
    "members_within",
    "nearest_members",
    "pairs_within",
]

# numba ships no type information: every kernel below carries the same ignore.


@numba.njit(cache=True)  # type: ignore[untyped-decorator,unused-ignore]  # numba's njit is untyped where numba has no stubs
def grid_layout(
    pos: NDArray[np.float64], use: NDArray[np.bool_], min_cell: float = 0.0
) -> tuple[float, float, float, int, int]:
    """Origin (x0, y0) m, cell size m and (nx, ny) of a grid over the rows of ``pos`` (K, 2) where ``use``.

    About two members per cell and at most 4 K + 4 cells; at least 1 mm (and ``min_cell`` m) a cell.
    """
    count = 0
    x0, y0, x1, y1 = np.inf, np.inf, -np.inf, -np.inf
    for j in range(pos.shape[0]):
        if use[j]:
            count += 1
            x0, x1 = min(x0, pos[j, 0]), max(x1, pos[j, 0])
            y0, y1 = min(y0, pos[j, 1]), max(y1, pos[j, 1])
    if count == 0:
        return 0.0, 0.0, 1.0, 1, 1
    w, h = max(x1 - x0, 1e-6), max(y1 - y0, 1e-6)
    cell = max(math.sqrt(w * h * 2.0 / count), max(w, h) / 256.0, 1e-3, min_cell)
    limit = 4 * count + 4
    nx, ny = int(w / cell) + 1, int(h / cell) + 1
    while nx * ny > limit:
        cell *= 1.1
        nx, ny = int(w / cell) + 1, int(h / cell) + 1
    return x0, y0, cell, nx, ny


@numba.njit(cache=True)  # type: ignore[untyped-decorator,unused-ignore]  # numba's njit is untyped where numba has no stubs
def build_grids(
    pos: NDArray[np.float64],
    use: NDArray[np.bool_],
    origin: NDArray[np.float64],
    cell: NDArray[np.float64],
    dims: NDArray[np.int64],
    cell_start: NDArray[np.int64],
    cell_items: NDArray[np.int64],
    min_cell: float = 0.0,
) -> None:
    """Lay out a uniform grid per environment and counting-sort its members into it.

    Args: pos (E, K, 2) m; use (E, K) the members; min_cell m, the smallest cell side. Written:
    origin (E, 2) m, cell (E,) m, dims (E, 2) cells (nx, ny), cell_start (E, 4 K + 5) (start of
    each cell's run in cell_items, then the end), cell_items (E, K) (member indices, ascending
    within a cell; the tail is unused).
    """
    cells = np.empty(pos.shape[1], np.int64)
    for e in range(pos.shape[0]):
        x0, y0, size, nx, ny = grid_layout(pos[e], use[e], min_cell)
        origin[e, 0], origin[e, 1], cell[e], dims[e, 0], dims[e, 1] = x0, y0, size, nx, ny
        cell_start[e, :] = 0
        for j in range(pos.shape[1]):
            if not use[e, j]:
                cells[j] = -1
                continue
            gx = min(max(int((pos[e, j, 0] - x0) / size), 0), nx - 1)
            gy = min(max(int((pos[e, j, 1] - y0) / size), 0), ny - 1)
            cells[j] = gy * nx + gx
            cell_start[e, cells[j] + 1] += 1
        for c in range(nx * ny):
            cell_start[e, c + 1] += cell_start[e, c]
        fill = cell_start[e, : nx * ny].copy()
        for j in range(pos.shape[1]):
            if cells[j] >= 0:
                cell_items[e, fill[cells[j]]] = j
                fill[cells[j]] += 1


@numba.njit(cache=True)  # type: ignore[untyped-decorator,unused-ignore]  # numba's njit is untyped where numba has no stubs
def cell_span(
    px: float, py: float, reach: float, x0: float, y0: float, size: float, nx: int, ny: int
) -> tuple[int, int, int, int]:
    """Cells (gx0, gx1, gy0, gy1), inclusive, that hold every member within ``reach`` of (px, py).

    Members outside the grid's box sit in its border cells, so the span is clamped, never empty.
    The reach is widened by 1e-7 m so that rounding never drops a member at exactly ``reach``.
    """
    reach += 1e-7
    gx0 = min(max(math.floor((px - reach - x0) / size), 0), nx - 1)
    gx1 = min(max(math.floor((px + reach - x0) / size), 0), nx - 1)
    gy0 = min(max(math.floor((py - reach - y0) / size), 0), ny - 1)
    gy1 = min(max(math.floor((py + reach - y0) / size), 0), ny - 1)
    return gx0, gx1, gy0, gy1


@numba.njit(cache=True)  # type: ignore[untyped-decorator,unused-ignore]  # numba's njit is untyped where numba has no stubs
def count_overlaps(
    origin: NDArray[np.float64],
    cell: NDArray[np.float64],
    dims: NDArray[np.int64],
    cell_start: NDArray[np.int64],
    cell_items: NDArray[np.int64],
    built_position: NDArray[np.float64],
    position: NDArray[np.float64],
    radius: NDArray[np.float64],
    valid: NDArray[np.bool_],
    margin: NDArray[np.float64],
) -> NDArray[np.int64]:
    """Overlapping pairs (i < j) of valid discs per environment, at ``position``.

    The grid was built at ``built_position`` (E, N, 2); ``margin`` (E,) m bounds how far any member
    has moved since, so a pair that overlaps now was closer than r_i + r_j + 2 margin then.
    position: (E, N, 2) m; radius: (E, N) m; valid: (E, N). Returns (E,) int64.
    """
    num_envs, count = valid.shape
    out = np.zeros(num_envs, np.int64)
    for e in range(num_envs):
        max_radius = 0.0
        for i in range(count):
            if valid[e, i]:
                max_radius = max(max_radius, radius[e, i])
        x0, y0, size, nx, ny = origin[e, 0], origin[e, 1], cell[e], dims[e, 0], dims[e, 1]
        for i in range(count):
            if not valid[e, i]:
                continue
            xi, yi, ri = position[e, i, 0], position[e, i, 1], radius[e, i]
            reach = ri + max_radius + 2.0 * margin[e]
            bx, by = built_position[e, i, 0], built_position[e, i, 1]
            gx0, gx1, gy0, gy1 = cell_span(bx, by, reach, x0, y0, size, nx, ny)
            for gy in range(gy0, gy1 + 1):
                for gx in range(gx0, gx1 + 1):
                    c = gy * nx + gx
                    for slot in range(cell_start[e, c], cell_start[e, c + 1]):
                        j = cell_items[e, slot]
                        if j <= i or not valid[e, j]:
                            continue
                        both = ri + radius[e, j]
                        dx = position[e, j, 0] - xi
                        dy = position[e, j, 1] - yi
                        if dx * dx + dy * dy < both * both:
                            out[e] += 1
    return out


@numba.njit(cache=True)  # type: ignore[untyped-decorator,unused-ignore]  # numba's njit is untyped where numba has no stubs
def pairs_within(
    origin: NDArray[np.float64],
    cell: NDArray[np.float64],
    dims: NDArray[np.int64],
    cell_start: NDArray[np.int64],
    cell_items: NDArray[np.int64],
    position: NDArray[np.float64],
    use: NDArray[np.bool_],
    distance: NDArray[np.float64],
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Every pair (i < j) of ``use`` members closer than ``distance`` (E,) m, at the grid's positions.

    Returns (env, i, j) int64 arrays sorted by environment, then i, then j.
    """
    num_envs, count = use.shape
    buffer = np.empty(count, np.int64)
    total = 0
    env_out = np.empty(0, np.int64)
    i_out = np.empty(0, np.int64)
    j_out = np.empty(0, np.int64)
    for sweep in range(2):  # count, then fill
        if sweep == 1:
            env_out = np.empty(total, np.int64)
            i_out = np.empty(total, np.int64)
            j_out = np.empty(total, np.int64)
            total = 0
        for e in range(num_envs):
            x0, y0, size, nx, ny = origin[e, 0], origin[e, 1], cell[e], dims[e, 0], dims[e, 1]
            reach = distance[e]
            for i in range(count):
                if not use[e, i]:
                    continue
                xi, yi = position[e, i, 0], position[e, i, 1]
                gx0, gx1, gy0, gy1 = cell_span(xi, yi, reach, x0, y0, size, nx, ny)
                found = 0
                for gy in range(gy0, gy1 + 1):
                    for gx in range(gx0, gx1 + 1):
                        c = gy * nx + gx
                        for slot in range(cell_start[e, c], cell_start[e, c + 1]):
                            j = cell_items[e, slot]
                            if j <= i or not use[e, j]:
                                continue
                            dx, dy = position[e, j, 0] - xi, position[e, j, 1] - yi
                            if dx * dx + dy * dy < reach * reach:
                                buffer[found] = j
                                found += 1
                if sweep == 1:
                    row = np.sort(buffer[:found])
                    for k in range(found):
                        env_out[total + k], i_out[total + k], j_out[total + k] = e, i, row[k]
                total += found
    return env_out, i_out, j_out


@numba.njit(cache=True)  # type: ignore[untyped-decorator,unused-ignore]  # numba's njit is untyped where numba has no stubs
def nearest_members(
    origin: NDArray[np.float64],
    cell: NDArray[np.float64],
    dims: NDArray[np.int64],
    cell_start: NDArray[np.int64],
    cell_items: NDArray[np.int64],
    built_position: NDArray[np.float64],
    position: NDArray[np.float64],
    radius: NDArray[np.float64],
    valid: NDArray[np.bool_],
    margin: NDArray[np.float64],
    query: NDArray[np.float64],
    query_radius: NDArray[np.float64],
    query_mask: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Nearest valid member of each query disc by surface distance, at ``position``; ties: lowest slot.

    The grid was built at ``built_position`` (E, N, 2); ``margin`` (E,) m bounds how far any member
    moved since. Rings of cells around the query's cell are searched outwards until a ring lies
    wholly beyond the best gap found. query: (E, Q, 2) m; query_radius, query_mask: (E, Q).
    Returns distance (E, Q) (inf: none) and slot (E, Q) int64 (-1: none).
    """
    num_envs, num_queries = query_mask.shape
    best = np.full((num_envs, num_queries), np.inf)
    which = np.full((num_envs, num_queries), -1, np.int64)
    for e in range(num_envs):
        max_radius = 0.0
        for i in range(valid.shape[1]):
            if valid[e, i]:
                max_radius = max(max_radius, radius[e, i])
        x0, y0, size, nx, ny = origin[e, 0], origin[e, 1], cell[e], dims[e, 0], dims[e, 1]
        for q in range(num_queries):
            if not query_mask[e, q]:
                continue
            qx, qy, qr = query[e, q, 0], query[e, q, 1], query_radius[e, q]
            # A member's gap is at least (its built distance) - margin - qr - max_radius.
            slack = margin[e] + qr + max_radius + 1e-9  # and rounding at cell borders
            cx = min(max(math.floor((qx - x0) / size), 0), nx - 1)
            cy = min(max(math.floor((qy - y0) / size), 0), ny - 1)
            gap_best, slot_best = np.inf, -1
            for ring in range(max(nx, ny)):
                if ring >= 1 and (ring - 1) * size - slack > gap_best:
                    break
                for gy in range(cy - ring, cy + ring + 1):
                    if gy < 0 or gy >= ny:
                        continue
                    edge_row = gy == cy - ring or gy == cy + ring
                    step = 1 if edge_row else max(2 * ring, 1)
                    for gx in range(cx - ring, cx + ring + 1, step):
                        if gx < 0 or gx >= nx:
                            continue
                        bx0, by0 = x0 + gx * size, y0 + gy * size
                        ddx = max(0.0, bx0 - qx, qx - bx0 - size)
                        ddy = max(0.0, by0 - qy, qy - by0 - size)
                        if math.sqrt(ddx * ddx + ddy * ddy) - slack > gap_best:
                            continue
                        c = gy * nx + gx
                        for s in range(cell_start[e, c], cell_start[e, c + 1]):
                            j = cell_items[e, s]
                            if not valid[e, j]:
                                continue
                            dx, dy = qx - position[e, j, 0], qy - position[e, j, 1]
                            gap = math.sqrt(dx * dx + dy * dy) - qr - radius[e, j]
                            if gap < gap_best or (gap == gap_best and j < slot_best):
                                gap_best, slot_best = gap, j
            best[e, q], which[e, q] = gap_best, slot_best
    return best, which


@numba.njit(cache=True)  # type: ignore[untyped-decorator,unused-ignore]  # numba's njit is untyped where numba has no stubs
def members_within(
    origin: NDArray[np.float64],
    cell: NDArray[np.float64],
    dims: NDArray[np.int64],
    cell_start: NDArray[np.int64],
    cell_items: NDArray[np.int64],
    position: NDArray[np.float64],
    use: NDArray[np.bool_],
    query: NDArray[np.float64],
    reach: NDArray[np.float64],
    query_mask: NDArray[np.bool_],
) -> NDArray[np.int64]:
    """The ``use`` members closer than ``reach`` (E, Q) m to each query point (E, Q, 2) m.

    Returns (E, Q, M) int64: each query's slots ascending, padded with -1 (M = the largest count).
    """
    num_envs, num_queries = query_mask.shape
    counts = np.zeros((num_envs, num_queries), np.int64)
    out = np.full((num_envs, num_queries, 0), -1, np.int64)
    for sweep in range(2):  # count, then fill
        if sweep == 1:
            out = np.full((num_envs, num_queries, max(counts.max(), 0) if counts.size else 0), -1, np.int64)
        for e in range(num_envs):
            x0, y0, size, nx, ny = origin[e, 0], origin[e, 1], cell[e], dims[e, 0], dims[e, 1]
            for q in range(num_queries):
                if not query_mask[e, q]:
                    continue
                qx, qy, d = query[e, q, 0], query[e, q, 1], reach[e, q]
                gx0, gx1, gy0, gy1 = cell_span(qx, qy, d, x0, y0, size, nx, ny)
                found = 0
                for gy in range(gy0, gy1 + 1):
                    for gx in range(gx0, gx1 + 1):
                        c = gy * nx + gx
                        for s in range(cell_start[e, c], cell_start[e, c + 1]):
                            j = cell_items[e, s]
                            if not use[e, j]:
                                continue
                            dx, dy = position[e, j, 0] - qx, position[e, j, 1] - qy
                            if dx * dx + dy * dy < d * d:
                                if sweep == 1:
                                    out[e, q, found] = j
                                found += 1
                if sweep == 0:
                    counts[e, q] = found
                else:
                    out[e, q, :found] = np.sort(out[e, q, :found])
    return out
