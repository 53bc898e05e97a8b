"""Spatial structures of the ``orca`` behaviour, as numba kernels: who is near whom.

- :func:`agent_neighbors` -- the ``max_neighbors`` nearest candidates within ``neighbor_dist``,
  sorted by distance (ties by slot): the same set as RVO2's agent kd-tree, found on the world's
  neighbour index (:mod:`pedsimkit.core.neighbors`: a grid over the pedestrians, one over the
  robots), built once per step by the world and shared with every other pair search.
- :func:`build_obstacle_tree` -- RVO2 2.0.3's obstacle BSP tree, including the edges it splits, and
  :func:`obstacle_neighbors`, its query: the edges in range with the agent strictly on their right,
  in RVO2's order (the order decides which edges an earlier ORCA line already "covers").

Rewritten from RVO2's published structure (snape/RVO2, Apache-2.0) in pedsimkit's own code. Units: m.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from pedsimkit.core.neighbors import cell_span

__all__ = ["agent_neighbors", "build_obstacle_tree", "obstacle_neighbors", "robot_neighbors"]

RVO_EPSILON = 1e-5
"""RVO2's one tolerance: (almost) parallel lines in the programs, side tests in the obstacle tree."""


@numba.njit(cache=True)
def _det(ax: float, ay: float, bx: float, by: float) -> float:
    """2-D cross product a × b."""
    return ax * by - ay * bx


# --- neighbour queries ---------------------------------------------------------------------------


@numba.njit(cache=True)
def obstacle_neighbors(px, py, range_sq, tree, stack, out_idx, out_dist):
    """RVO2's obstacle query: edges within sqrt(range_sq) with the agent strictly on their right, in
    the order RVO2's BSP traversal and stable insertion sort give. Returns their count.

    ``tree`` is one environment's :class:`~pedsimkit.behaviors._orca_kernel.ObstacleTree` (M, ...).
    """
    opt, nxt = tree.points, tree.next_index
    node_obst, node_left, node_right = tree.node_obstacle, tree.node_left, tree.node_right
    count = 0
    if node_obst[0] < 0:
        return 0
    top = 0
    stack[0, 0], stack[0, 1] = 0, 0
    top = 1
    while top > 0:
        top -= 1
        node, phase = stack[top, 0], stack[top, 1]
        o1 = node_obst[node]
        o2 = nxt[o1]
        ax, ay = opt[o1, 0], opt[o1, 1]
        bx, by = opt[o2, 0], opt[o2, 1]
        left_of = _det(ax - px, ay - py, bx - ax, by - ay)
        near = node_left[node] if left_of >= 0.0 else node_right[node]
        far = node_right[node] if left_of >= 0.0 else node_left[node]
        if phase == 0:
            # Visit the near side first, then come back to this node.
            stack[top, 0], stack[top, 1] = node, 1
            top += 1
            if near >= 0:
                stack[top, 0], stack[top, 1] = near, 0
                top += 1
            continue
        if left_of * left_of / ((bx - ax) ** 2 + (by - ay) ** 2) >= range_sq:
            continue
        if left_of < 0.0:
            d = _dist_sq_point_segment(ax, ay, bx, by, px, py)
            if d < range_sq:
                k = count
                while k > 0 and d < out_dist[k - 1]:
                    out_dist[k] = out_dist[k - 1]
                    out_idx[k] = out_idx[k - 1]
                    k -= 1
                out_dist[k] = d
                out_idx[k] = o1
                count += 1
        if far >= 0:
            stack[top, 0], stack[top, 1] = far, 0
            top += 1
    return count


@numba.njit(cache=True)
def _dist_sq_point_segment(ax, ay, bx, by, cx, cy):
    """Squared distance from point c to segment a-b."""
    ex, ey = bx - ax, by - ay
    r = ((cx - ax) * ex + (cy - ay) * ey) / (ex * ex + ey * ey)
    if r < 0.0:
        return (cx - ax) ** 2 + (cy - ay) ** 2
    if r > 1.0:
        return (cx - bx) ** 2 + (cy - by) ** 2
    return (cx - ax - r * ex) ** 2 + (cy - ay - r * ey) ** 2


@numba.njit(cache=True)
def _insert_neighbor(j, d, count, k_max, out_idx, out_dist):
    """Put candidate ``j`` at squared distance ``d`` into the sorted list; returns the new count.

    The list is ordered by (distance, slot): the lowest slot wins a tie, so the neighbours and their
    order never depend on the grid's layout or the order cells are visited in.
    """
    if count < k_max:
        count += 1
    k = count - 1
    while k > 0 and (d < out_dist[k - 1] or (d == out_dist[k - 1] and j < out_idx[k - 1])):
        out_dist[k] = out_dist[k - 1]
        out_idx[k] = out_idx[k - 1]
        k -= 1
    out_dist[k] = d
    out_idx[k] = j
    return count


@numba.njit(cache=True)
def _admits(j, d, count, k_max, range_sq, out_idx):
    """Whether candidate ``j`` at ``d`` enters: closer than the range while the list has room, else
    before the last entry in (distance, slot) order."""
    if count < k_max:
        return d < range_sq
    return d < range_sq or (d == range_sq and j < out_idx[k_max - 1])


@numba.njit(cache=True)
def _beyond(gap_sq, count, k_max, range_sq):
    """Whether everything at squared distance >= ``gap_sq`` is out of reach (see :func:`_admits`)."""
    return gap_sq >= range_sq if count < k_max else gap_sq > range_sq


@numba.njit(cache=True)
def _visit_cell(c, offset, self_k, px, py, k_max, pos, grid, count, range_sq, out_idx, out_dist):
    """Offer the candidates of cell ``c`` (grid slot + ``offset`` = candidate slot); returns
    (count, range_sq)."""
    for s in range(grid.cell_start[c], grid.cell_start[c + 1]):
        local = grid.cell_items[s]
        if not grid.use[local]:
            continue
        j = local + offset
        if j == self_k:
            continue
        d = (pos[j, 0] - px) ** 2 + (pos[j, 1] - py) ** 2
        if not _admits(j, d, count, k_max, range_sq, out_idx):
            continue
        count = _insert_neighbor(j, d, count, k_max, out_idx, out_dist)
        if count == k_max:
            range_sq = out_dist[k_max - 1]
    return count, range_sq


@numba.njit(cache=True)
def _box_gap_sq(grid, gx, gy, px, py):
    """Squared distance from (px, py) to cell (gx, gy)'s box."""
    size = grid.cell
    bx0, by0 = grid.origin[0] + gx * size, grid.origin[1] + gy * size
    ddx = max(0.0, bx0 - px, px - bx0 - size)
    ddy = max(0.0, by0 - py, py - by0 - size)
    return ddx * ddx + ddy * ddy


@numba.njit(cache=True)
def agent_neighbors(self_k, px, py, range_sq, k_max, pos, grid, out_idx, out_dist):
    """The k_max nearest pedestrian candidates closer than sqrt(range_sq), sorted by distance
    (RVO2's set), ties by candidate slot; returns (count, range_sq), the range shrunk to the k-th
    distance once the list is full (:func:`robot_neighbors` goes on from there).

    ``pos`` (K, 2) m holds one environment's candidates; ``grid`` is that environment's
    :class:`~pedsimkit.behaviors._orca_kernel.Grid` view over the pedestrians (slot i = candidate
    i), searched in rings outwards; a ring stops the search once it lies wholly beyond the range.
    """
    count = 0
    if k_max <= 0:
        return 0, range_sq
    # The pedestrians: the hot path, written out in one loop (no helper calls per cell or candidate).
    x0, y0, cell = grid.origin[0], grid.origin[1], grid.cell
    nx, ny = grid.dims[0], grid.dims[1]
    cell_start, cell_items, use = grid.cell_start, grid.cell_items, grid.use
    cx = min(max(int((px - x0) / cell), 0), nx - 1)
    cy = min(max(int((py - y0) / cell), 0), ny - 1)
    for ring in range(max(nx, ny)):
        if ring >= 1:
            gap = ((ring - 1) * cell) ** 2
            if gap > range_sq or (gap == range_sq and count < k_max):  # _beyond
                break
        for gy in range(cy - ring, cy + ring + 1):
            if gy < 0 or gy >= ny:
                continue
            edge_row = gy == cy - ring or gy == cy + ring
            step = 1 if edge_row else 2 * ring
            for gx in range(cx - ring, cx + ring + 1, max(step, 1)):
                if gx < 0 or gx >= nx:
                    continue
                bx0, by0 = x0 + gx * cell, y0 + gy * cell
                ddx = max(0.0, bx0 - px, px - bx0 - cell)
                ddy = max(0.0, by0 - py, py - by0 - cell)
                box = ddx * ddx + ddy * ddy
                if box > range_sq or (box == range_sq and count < k_max):  # _beyond
                    continue
                c = gy * nx + gx
                for slot in range(cell_start[c], cell_start[c + 1]):
                    j = cell_items[slot]
                    if j == self_k or not use[j]:
                        continue
                    d = (pos[j, 0] - px) ** 2 + (pos[j, 1] - py) ** 2
                    if count < k_max:  # _admits, then _insert_neighbor
                        if d >= range_sq:
                            continue
                        count += 1
                    elif d > range_sq or (d == range_sq and j > out_idx[k_max - 1]):
                        continue
                    k = count - 1
                    while k > 0 and (d < out_dist[k - 1] or (d == out_dist[k - 1] and j < out_idx[k - 1])):
                        out_dist[k] = out_dist[k - 1]
                        out_idx[k] = out_idx[k - 1]
                        k -= 1
                    out_dist[k] = d
                    out_idx[k] = j
                    if count == k_max:
                        range_sq = out_dist[k_max - 1]
    return count, range_sq


@numba.njit(cache=True)
def robot_neighbors(self_k, px, py, range_sq, k_max, pos, robot_grid, offset, count, out_idx, out_dist):
    """:func:`agent_neighbors` continued over the robots: the list (``count`` entries, range
    ``range_sq``) takes the robot candidates (grid slot r = candidate ``offset`` + r) that belong in
    it; returns the new count. Robots are few, so only the cells their grid has within range."""
    if k_max <= 0:
        return count
    rx0, ry0, rcell = robot_grid.origin[0], robot_grid.origin[1], robot_grid.cell
    rnx, rny = robot_grid.dims[0], robot_grid.dims[1]
    reach = math.sqrt(range_sq)
    gx0, gx1, gy0, gy1 = cell_span(px, py, reach, rx0, ry0, rcell, rnx, rny)
    for gy in range(gy0, gy1 + 1):
        for gx in range(gx0, gx1 + 1):
            if _beyond(_box_gap_sq(robot_grid, gx, gy, px, py), count, k_max, range_sq):
                continue
            count, range_sq = _visit_cell(
                gy * rnx + gx, offset, self_k, px, py, k_max, pos, robot_grid, count, range_sq, out_idx, out_dist
            )
    return count


# --- the obstacle tree ---------------------------------------------------------------------------


@numba.njit(cache=True)
def _split_less(l1, r1, l2, r2):
    """RVO2's split quality: (max, min) of the two side sizes, compared lexicographically."""
    a, b = max(l1, r1), max(l2, r2)
    if a != b:
        return a < b
    return min(l1, r1) < min(l2, r2)


@numba.njit(cache=True)
def _side(opt, i1, i2, j):
    """RVO2's leftOf: > 0 when vertex j lies left of the line i1 -> i2."""
    return _det(opt[i1, 0] - opt[j, 0], opt[i1, 1] - opt[j, 1], opt[i2, 0] - opt[i1, 0], opt[i2, 1] - opt[i1, 1])


@numba.njit(cache=True)
def _best_split(ids, opt, nxt):
    """The edge of ``ids`` whose line splits the others most evenly; returns (position, left, right)."""
    n = ids.shape[0]
    best, min_l, min_r = 0, n, n
    for a in range(n):
        i1 = ids[a]
        i2 = nxt[i1]
        left = right = 0
        for b in range(n):
            if a == b:
                continue
            s1 = _side(opt, i1, i2, ids[b])
            s2 = _side(opt, i1, i2, nxt[ids[b]])
            if s1 >= -RVO_EPSILON and s2 >= -RVO_EPSILON:
                left += 1
            elif s1 <= RVO_EPSILON and s2 <= RVO_EPSILON:
                right += 1
            else:
                left += 1
                right += 1
            if not _split_less(left, right, min_l, min_r):
                break  # already no better than the best split
        if _split_less(left, right, min_l, min_r):
            best, min_l, min_r = a, left, right
    return best, min_l, min_r


@numba.njit(cache=True)
def build_obstacle_tree(opt, nxt, prv, udir, convex, count):
    """Build RVO2's obstacle BSP tree over edges 0..count-1, splitting edges that straddle a node's
    line exactly as RVO2 does (new vertices appended at ``count``..., convex, same direction).

    Args: vertex arrays with spare capacity (C, ...): opt (C, 2) m, nxt, prv (C,), udir (C, 2),
    convex (C,); modified in place.

    Returns:
        (count, node_obst, node_left, node_right): the vertex count after splitting and the tree
        (node 0 is the root; -1 marks no child), or count -1 when the capacity was too small.
    """
    cap = opt.shape[0]
    node_obst = np.full(cap, -1, np.int64)
    node_left = np.full(cap, -1, np.int64)
    node_right = np.full(cap, -1, np.int64)
    if count == 0:
        return 0, node_obst, node_left, node_right
    stack_ids = [np.arange(count)]
    stack_parent = [-1]
    n_nodes = 0
    while len(stack_ids) > 0:
        ids = stack_ids.pop()
        parent = stack_parent.pop()
        node = n_nodes
        n_nodes += 1
        if parent >= 0:
            if parent % 2 == 0:
                node_left[parent // 2] = node
            else:
                node_right[parent // 2] = node
        best, n_left, n_right = _best_split(ids, opt, nxt)
        i1 = ids[best]
        i2 = nxt[i1]
        left_ids = np.empty(n_left, np.int64)
        right_ids = np.empty(n_right, np.int64)
        lc = rc = 0
        for b in range(ids.shape[0]):
            if b == best:
                continue
            j1 = ids[b]
            j2 = nxt[j1]
            s1 = _side(opt, i1, i2, j1)
            s2 = _side(opt, i1, i2, j2)
            if s1 >= -RVO_EPSILON and s2 >= -RVO_EPSILON:
                left_ids[lc] = j1
                lc += 1
            elif s1 <= RVO_EPSILON and s2 <= RVO_EPSILON:
                right_ids[rc] = j1
                rc += 1
            else:
                if count >= cap:
                    return -1, node_obst, node_left, node_right
                # Split edge j at the node's line; the new vertex starts the far part.
                ix, iy = opt[i2, 0] - opt[i1, 0], opt[i2, 1] - opt[i1, 1]
                t = _det(ix, iy, opt[j1, 0] - opt[i1, 0], opt[j1, 1] - opt[i1, 1]) / _det(
                    ix, iy, opt[j1, 0] - opt[j2, 0], opt[j1, 1] - opt[j2, 1]
                )
                new = count
                count += 1
                opt[new, 0] = opt[j1, 0] + t * (opt[j2, 0] - opt[j1, 0])
                opt[new, 1] = opt[j1, 1] + t * (opt[j2, 1] - opt[j1, 1])
                prv[new], nxt[new] = j1, j2
                convex[new] = True
                udir[new, 0], udir[new, 1] = udir[j1, 0], udir[j1, 1]
                nxt[j1] = new
                prv[j2] = new
                if s1 > 0.0:
                    left_ids[lc], right_ids[rc] = j1, new
                else:
                    right_ids[rc], left_ids[lc] = j1, new
                lc += 1
                rc += 1
        node_obst[node] = i1
        # Depth first, left subtree before right (RVO2's recursion order, hence its split order).
        if rc > 0:
            stack_ids.append(right_ids)
            stack_parent.append(2 * node + 1)
        if lc > 0:
            stack_ids.append(left_ids)
            stack_parent.append(2 * node)
    return count, node_obst, node_left, node_right
