"""numba kernels of the social force model (libpedsim's forces, restated in docs/behaviors/sfm.md).

One call of :func:`sfm_step` computes, for every controlled pedestrian of every environment and
from the pre-step state, libpedsim's four forces (desired, Moussaïd social force summed over the
neighbours, nearest obstacle, look-ahead) and the new velocity. Everything runs in compiled code
because at the sizes of training (E = 64, N = 10) the Python overhead of a few numpy calls would
cost more than the forces.

Each pedestrian (a "walker") is decided on its own from the pre-step state and writes only its own
rows, so walkers can run on numba's thread pool in blocks. A walker finds its neighbours in the
step's grid (``WorldState.neighbor_index()``): the social pass visits the cells within the social
cut-off (8 m), the look-ahead vote only the cells that meet its narrow sector (0.3 rad either side
of the desired direction, 20 m long) instead of the whole 20 m disc. Both skip whole cells that
cannot matter, from each cell's bounding boxes of its members' positions, velocities and headings:
a cell without a walker that could vote, and (with ``force_tolerance`` > 0) one whose pairs are all
negligible; the pairs themselves are skipped one by one by the same rule, so the cells change
nothing but the cost. A social row i (its partners j > i) also passes over the cells whose largest
member slot is at most i, without their box test. A walker sums its social terms in neighbour
slot order (pedestrians, then robots), so the sums are those of the all-pairs loop and do not
depend on the other environments of the batch, the grid or the thread count, bit for bit (padding
slots are skipped, never added as zeros). fastmath is off for the same reason.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.neighbors import cell_span

__all__ = ["Settings", "look_ahead_votes", "sfm_step"]

FloatArray = NDArray[np.float64]

EPSILON = 1e-9
"""Lengths below this (m, or m/s) count as zero."""
MAX_EXPONENT = 30.0
"""exp() arguments are capped here so a pedestrian far inside an obstacle gets a large, finite push."""
COS_OPPOSITE = math.cos(2.5)
"""libpedsim's look-ahead: a neighbour walks "opposite" when its heading differs by more than 2.5 rad."""
COS_AHEAD = math.cos(0.3)
"""... and it is "ahead" when it sits within 0.3 rad of the desired direction."""
TAN_AHEAD = math.tan(0.3)
"""Half-width over length of the triangle that holds the look-ahead sector."""
BOX_MARGIN = 1e-9
"""Relative margin of the per-cell bounds (social reach, heading), far above their rounding (about
1e-15), so that a cell is skipped only when every pair in it would be skipped one by one."""
BOX_FIELDS = 13
"""Numbers per grid cell in the kernels' ``boxes`` (:func:`_cell_boxes`)."""
SMALL_ROW = 32
"""Rows of at most this many social partners are sorted in place (insertion sort, no allocation)."""
SECTOR_PAD = 1e-6
"""m: the sector's cells are found for a triangle this much wider, so that rounding (about 1e-14 m
here) never drops a voter."""


class Settings(NamedTuple):
    """The scalars of :func:`sfm_step`: ``SocialForceParams`` of the same names (the meaning is
    documented there and in docs/behaviors/sfm.md), the three derived from its options, and dt."""

    lambda_importance: float
    gamma: float
    n: float
    n_prime: float
    social_cutoff: float
    force_reach: float
    """ln(1 / force_tolerance): a pair with |d| > force_reach * B is negligible; inf: tolerance 0."""
    look_ahead_range: float
    obstacle_sigma: float
    obstacle_radius: float
    """m; < 0: each pedestrian's own radius (``obstacle_radius=None``)."""
    pedsim_integration: bool
    """``integration == "pedsim"`` (else relaxation)."""
    relaxation_time: float
    momentum: float
    slowdown_time: float
    dt: float
    """s, the time step."""
    desired_factor: float
    social_factor: float
    obstacle_factor: float
    look_ahead_factor: float
    robots_as_agents: bool
    """``robot_mode == "agent"``."""


@numba.njit(cache=True)
def _social_pair(
    dx: float,
    dy: float,
    dist_sq: float,
    dvx: float,
    dvy: float,
    tie: float,
    lam: float,
    gamma: float,
    n: float,
    n_prime: float,
) -> tuple[float, float]:
    """Moussaïd et al. (2009) force on pedestrian i from neighbour j, libpedsim's form.

    ``(dx, dy)`` = p_j - p_i, ``(dvx, dvy)`` = v_i - v_j; ``tie`` (+1 or -1) picks the direction
    of e for coincident positions, so that both of a coincident pair are pushed apart.
    """
    dist = math.sqrt(dist_sq)
    if dist < EPSILON:
        ex, ey = tie, 0.0
    else:
        inv_dist = 1.0 / dist
        ex, ey = dx * inv_dist, dy * inv_dist
    # D = lambda (v_i - v_j) + e_ij; interaction direction t = D / |D|; B = gamma |D|.
    ix = lam * dvx + ex
    iy = lam * dvy + ey
    length = math.sqrt(ix * ix + iy * iy)
    if length < EPSILON:
        # B -> 0: exp(-|d| / B) -> 0, the limit of the force is zero.
        return 0.0, 0.0
    inv_length = 1.0 / length
    tx, ty = ix * inv_length, iy * inv_length
    b = gamma * length
    # theta: signed angle from t to e, in (-pi, pi]; K = sign(theta).
    theta = math.atan2(tx * ey - ty * ex, tx * ex + ty * ey)
    k = 0.0 if theta == 0.0 else (1.0 if theta > 0.0 else -1.0)
    base = -dist / b
    bt = b * theta
    velocity_amount = -math.exp(base - n_prime * n_prime * bt * bt)
    angle_amount = -k * math.exp(base - n * n * bt * bt)
    # f = velocity_amount * t + angle_amount * t_perp, t_perp = (-t_y, t_x) the left normal.
    return velocity_amount * tx - angle_amount * ty, velocity_amount * ty + angle_amount * tx


@numba.njit(cache=True)
def _negligible(
    dx: float, dy: float, dist_sq: float, dvx: float, dvy: float, lam: float, gamma: float, reach: float
) -> bool:
    """True when the pair's force bound sqrt(2) exp(-|d| / B) is below force_tolerance times its
    largest value sqrt(2), i.e. |d| > B ln(1 / force_tolerance) (``reach``); B as in
    :func:`_social_pair`, computed the same way. Never for coincident walkers."""
    dist = math.sqrt(dist_sq)
    if dist < EPSILON:
        return False
    inv_dist = 1.0 / dist
    ix = lam * dvx + dx * inv_dist
    iy = lam * dvy + dy * inv_dist
    return dist > gamma * math.sqrt(ix * ix + iy * iy) * reach


@numba.njit(cache=True)
def _cell_boxes(
    position: NDArray[np.float64],
    velocity: NDArray[np.float64],
    speed: NDArray[np.float64],
    valid: NDArray[np.bool_],
    grid_start: NDArray[np.int64],
    grid_items: NDArray[np.int64],
    env: int,
    boxes: NDArray[np.float64],
) -> None:
    """Bounding boxes of environment ``env``'s grid cells over their valid members, written to
    ``boxes`` (E, C, BOX_FIELDS) as (xmin, xmax, ymin, ymax) of the positions, of the velocities
    and of the unit headings v/|v| of the moving ones (min > max: none), then the largest member
    slot (-1: none), which lets a row's search pass over cells that hold no partner j > i."""
    for c in range(grid_start.shape[1] - 1):
        box = boxes[env, c]
        for k in range(0, 12, 2):
            box[k], box[k + 1] = math.inf, -math.inf
        box[12] = -1.0
        for slot in range(grid_start[env, c], grid_start[env, c + 1]):
            j = grid_items[env, slot]
            if not valid[env, j]:
                continue
            box[12] = max(box[12], float(j))
            values = (position[env, j, 0], position[env, j, 1], velocity[env, j, 0], velocity[env, j, 1])
            for k in range(4):
                box[2 * k] = min(box[2 * k], values[k])
                box[2 * k + 1] = max(box[2 * k + 1], values[k])
            if speed[env, j] >= EPSILON:
                ux, uy = velocity[env, j, 0] / speed[env, j], velocity[env, j, 1] / speed[env, j]
                box[8], box[9] = min(box[8], ux), max(box[9], ux)
                box[10], box[11] = min(box[10], uy), max(box[11], uy)


@numba.njit(cache=True)
def _cell_out_of_reach(
    box: NDArray[np.float64], px: float, py: float, vx: float, vy: float, lam: float, gamma: float, reach: float
) -> bool:
    """True when every pair of walker i (at p, velocity v) with a member of the cell (``box`` as
    in :func:`_cell_boxes`) is negligible: the nearest point of the members' box is farther than
    B's largest value over the cell, gamma (lam max|v - v_j| + 1), times ``reach``."""
    if box[0] > box[1]:
        return True
    gap_x = max(box[0] - px, px - box[1], 0.0)
    gap_y = max(box[2] - py, py - box[3], 0.0)
    wx = max(abs(vx - box[4]), abs(vx - box[5]))
    wy = max(abs(vy - box[6]), abs(vy - box[7]))
    largest = gamma * (lam * math.sqrt(wx * wx + wy * wy) + 1.0) * reach * (1.0 + BOX_MARGIN)
    return bool(gap_x * gap_x + gap_y * gap_y > largest * largest)


@numba.njit(cache=True)
def _cell_has_no_voter(box: NDArray[np.float64], ex: float, ey: float) -> bool:
    """True when no member of the cell can walk against e (heading difference > 2.5 rad): the
    smallest e . u over the box of the movers' headings u is at least cos(2.5)."""
    if box[8] > box[9]:
        return True
    lowest = min(ex * box[8], ex * box[9]) + min(ey * box[10], ey * box[11])
    return bool(lowest >= COS_OPPOSITE + BOX_MARGIN)


@numba.njit(cache=True)
def _look_ahead_vote(
    dx: float, dy: float, dist_sq: float, ex: float, ey: float, ovx: float, ovy: float, speed: float
) -> int:
    """libpedsim's look-ahead vote of one neighbour at d = p_j - p_i: -1 (left), +1 (right) or 0.

    A neighbour votes when it walks roughly against the desired direction e (heading difference
    > 2.5 rad) and sits within 0.3 rad of e; the caller checks the range. Written with dot and
    cross products instead of libpedsim's atan2 differences; a standing neighbour never votes.
    """
    if speed < EPSILON or dist_sq < EPSILON * EPSILON:
        return 0
    # Opposite: cos(angle(e, v_j)) < cos(2.5).
    if ex * ovx + ey * ovy >= COS_OPPOSITE * speed:
        return 0
    # Ahead: cos(angle(e, d)) > cos(0.3).
    if ex * dx + ey * dy <= COS_AHEAD * math.sqrt(dist_sq):
        return 0
    side = ex * dy - ey * dx
    if side > 0.0:
        return -1  # on the left of e
    if side < 0.0:
        return 1
    return 0


@numba.njit(cache=True)
def _solid_side(
    px: float,
    py: float,
    e: int,
    group: int,
    seg_a: NDArray[np.float64],
    seg_b: NDArray[np.float64],
    seg_valid: NDArray[np.bool_],
    seg_group: NDArray[np.int64],
) -> bool:
    """True when p is inside polygon ``group`` (>= 0) or outside the room walls (``group`` -1).

    Polygons and the room are stored counter-clockwise: the inside is left of every edge.
    """
    left_of_all = True
    for s in range(seg_a.shape[1]):
        if not seg_valid[e, s] or seg_group[e, s] != group:
            continue
        ax, ay = seg_a[e, s, 0], seg_a[e, s, 1]
        cross = (seg_b[e, s, 0] - ax) * (py - ay) - (seg_b[e, s, 1] - ay) * (px - ax)
        if cross < 0.0:
            left_of_all = False
            break
    return left_of_all if group >= 0 else not left_of_all


@numba.njit(cache=True)
def _nearest_obstacle(
    px: float,
    py: float,
    e: int,
    seg_a: NDArray[np.float64],
    seg_b: NDArray[np.float64],
    seg_valid: NDArray[np.bool_],
    seg_group: NDArray[np.int64],
    circles: NDArray[np.float64],
    circle_valid: NDArray[np.bool_],
) -> tuple[float, float, float, bool]:
    """Signed distance (m) to the nearest obstacle surface and the unit push direction (x, y).

    Segments: the closest point q (projection clamped to the ends); the push is along p - q, and
    reversed with a negative distance when p is on the solid side. Circles: the push is along
    p - c and the distance |p - c| - r. ``found`` is False when the environment has no obstacle.
    """
    best, bx, by, found, best_s = math.inf, 0.0, 0.0, False, -1
    for s in range(seg_a.shape[1]):
        if not seg_valid[e, s]:
            continue
        ax, ay = seg_a[e, s, 0], seg_a[e, s, 1]
        sx, sy = seg_b[e, s, 0] - ax, seg_b[e, s, 1] - ay
        length_sq = sx * sx + sy * sy
        t = 0.0 if length_sq < EPSILON else ((px - ax) * sx + (py - ay) * sy) / length_sq
        t = min(1.0, max(0.0, t))
        qx, qy = px - (ax + t * sx), py - (ay + t * sy)
        dist = math.sqrt(qx * qx + qy * qy)
        if dist < best:
            best, found, best_s = dist, True, s
            bx, by = qx, qy
    if best_s >= 0:
        if best > EPSILON:
            bx, by = bx / best, by / best
            if _solid_side(px, py, e, seg_group[e, best_s], seg_a, seg_b, seg_valid, seg_group):
                best, bx, by = -best, -bx, -by
        else:
            # On the segment itself: push along its normal towards the free side (right of a
            # polygon edge, left of a room wall).
            sx, sy = seg_b[e, best_s, 0] - seg_a[e, best_s, 0], seg_b[e, best_s, 1] - seg_a[e, best_s, 1]
            length = max(math.sqrt(sx * sx + sy * sy), EPSILON)
            side = 1.0 if seg_group[e, best_s] >= 0 else -1.0
            bx, by = side * sy / length, -side * sx / length
    for c in range(circles.shape[1]):
        if not circle_valid[e, c]:
            continue
        cx, cy = px - circles[e, c, 0], py - circles[e, c, 1]
        centre_dist = math.sqrt(cx * cx + cy * cy)
        dist = centre_dist - circles[e, c, 2]
        if dist < best:
            best, found = dist, True
            bx, by = (cx / centre_dist, cy / centre_dist) if centre_dist > EPSILON else (1.0, 0.0)
    return best, bx, by, found


@numba.njit(cache=True)
def _edge_span(
    x1: float, y1: float, x2: float, y2: float, lo: float, hi: float, xmin: float, xmax: float
) -> tuple[float, float]:
    """Widen (xmin, xmax) by where edge (x1, y1)-(x2, y2) crosses the lines y = lo and y = hi."""
    for line in (lo, hi):
        if math.isfinite(line) and (y1 - line) * (y2 - line) < 0.0:
            x = x1 + (line - y1) * (x2 - x1) / (y2 - y1)
            xmin, xmax = min(xmin, x), max(xmax, x)
    return xmin, xmax


@numba.njit(cache=True)
def _triangle_strip_span(
    ax: float, ay: float, bx: float, by: float, cx: float, cy: float, lo: float, hi: float
) -> tuple[float, float]:
    """x range of triangle abc within the strip lo <= y <= hi (either bound may be infinite).

    The triangle is convex, so its part in the strip spans from the leftmost to the rightmost of
    its corners inside the strip and its edges' crossings of the strip's lines; min > max: empty.
    """
    xmin, xmax = math.inf, -math.inf
    if lo <= ay <= hi:
        xmin, xmax = min(xmin, ax), max(xmax, ax)
    if lo <= by <= hi:
        xmin, xmax = min(xmin, bx), max(xmax, bx)
    if lo <= cy <= hi:
        xmin, xmax = min(xmin, cx), max(xmax, cx)
    xmin, xmax = _edge_span(ax, ay, bx, by, lo, hi, xmin, xmax)
    xmin, xmax = _edge_span(bx, by, cx, cy, lo, hi, xmin, xmax)
    return _edge_span(cx, cy, ax, ay, lo, hi, xmin, xmax)


@numba.njit(cache=True)
def _pedestrian_votes(
    e: int,
    i: int,
    ex: float,
    ey: float,
    position: NDArray[np.float64],
    velocity: NDArray[np.float64],
    speed: NDArray[np.float64],
    valid: NDArray[np.bool_],
    look_range: float,
    grid_origin: NDArray[np.float64],
    grid_cell: NDArray[np.float64],
    grid_dims: NDArray[np.int64],
    grid_start: NDArray[np.int64],
    grid_items: NDArray[np.int64],
    boxes: NDArray[np.float64],
    sector: bool,
) -> int:
    """Sum of the look-ahead votes of the valid pedestrians j != i on pedestrian i (direction e).

    ``sector``: visit only the grid cells that meet the triangle p, p + range (e ± tan(0.3) n)
    (n the normal of e), which holds every point within 0.3 rad of e and closer than the range
    (its projection on e is below the range, its side offset below tan(0.3) times that), and of
    them only those whose movers' headings (``boxes``, :func:`_cell_boxes`) leave room for one
    walking against e; else every cell of the disc of that radius. The vote is an integer sum, so
    both give the same count.
    """
    if look_range <= 0.0 or (ex == 0.0 and ey == 0.0):
        return 0
    px, py = position[e, i, 0], position[e, i, 1]
    look_sq = look_range * look_range
    x0, y0, size = grid_origin[e, 0], grid_origin[e, 1], grid_cell[e]
    nx, ny = grid_dims[e, 0], grid_dims[e, 1]
    if sector:
        half = look_range * TAN_AHEAD
        bx, by = px + look_range * ex - half * ey, py + look_range * ey + half * ex
        cx, cy = px + look_range * ex + half * ey, py + look_range * ey - half * ex
        gy0 = min(max(math.floor((min(py, by, cy) - SECTOR_PAD - y0) / size), 0), ny - 1)
        gy1 = min(max(math.floor((max(py, by, cy) + SECTOR_PAD - y0) / size), 0), ny - 1)
    else:
        gx0, gx1, gy0, gy1 = cell_span(px, py, look_range, x0, y0, size, nx, ny)
    votes = 0
    for gy in range(gy0, gy1 + 1):
        if sector:
            # The row's strip, padded against rounding; border rows also hold what lies beyond.
            lo = -math.inf if gy == 0 else y0 + gy * size - SECTOR_PAD
            hi = math.inf if gy == ny - 1 else y0 + (gy + 1) * size + SECTOR_PAD
            xlo, xhi = _triangle_strip_span(px, py, bx, by, cx, cy, lo, hi)
            if xlo > xhi:
                continue
            gx0 = min(max(math.floor((xlo - SECTOR_PAD - x0) / size), 0), nx - 1)
            gx1 = min(max(math.floor((xhi + SECTOR_PAD - x0) / size), 0), nx - 1)
        for c in range(gy * nx + gx0, gy * nx + gx1 + 1):
            if sector and _cell_has_no_voter(boxes[e, c], ex, ey):
                continue
            for slot in range(grid_start[e, c], grid_start[e, c + 1]):
                j = grid_items[e, slot]
                if j == i or not valid[e, j]:
                    continue
                dx, dy = position[e, j, 0] - px, position[e, j, 1] - py
                dist_sq = dx * dx + dy * dy
                if dist_sq < look_sq:
                    ovx, ovy = velocity[e, j, 0], velocity[e, j, 1]
                    votes += _look_ahead_vote(dx, dy, dist_sq, ex, ey, ovx, ovy, speed[e, j])
    return votes


@numba.njit(cache=True)
def _upper_neighbours(
    e: int,
    i: int,
    position: NDArray[np.float64],
    velocity: NDArray[np.float64],
    valid: NDArray[np.bool_],
    controlled: NDArray[np.bool_],
    settings: Settings,
    grid_origin: NDArray[np.float64],
    grid_cell: NDArray[np.float64],
    grid_dims: NDArray[np.int64],
    grid_start: NDArray[np.int64],
    grid_items: NDArray[np.int64],
    boxes: NDArray[np.float64],
    near: NDArray[np.int64],
) -> int:
    """Writes to ``near`` (unsorted) and counts the slots j > i of the valid pedestrians within the
    social cut-off of pedestrian i, where i or j is controlled and the pair is not negligible
    (:func:`_negligible`; whole cells at once when :func:`_cell_out_of_reach`): the pairs of row i."""
    cutoff, reach = settings.social_cutoff, settings.force_reach
    lam, gamma = settings.lambda_importance, settings.gamma
    bounded = reach < math.inf
    cut_sq = cutoff * cutoff
    ci = controlled[e, i]
    px, py = position[e, i, 0], position[e, i, 1]
    vx, vy = velocity[e, i, 0], velocity[e, i, 1]
    x0, y0, size = grid_origin[e, 0], grid_origin[e, 1], grid_cell[e]
    nx, ny = grid_dims[e, 0], grid_dims[e, 1]
    gx0, gx1, gy0, gy1 = cell_span(px, py, cutoff, x0, y0, size, nx, ny)
    found = 0
    for gy in range(gy0, gy1 + 1):
        for c in range(gy * nx + gx0, gy * nx + gx1 + 1):
            if boxes[e, c, 12] <= i:
                continue  # no valid member j > i: the cell's pairs belong to other rows
            if bounded and _cell_out_of_reach(boxes[e, c], px, py, vx, vy, lam, gamma, reach):
                continue
            for slot in range(grid_start[e, c], grid_start[e, c + 1]):
                j = grid_items[e, slot]
                if j <= i or not valid[e, j] or not (ci or controlled[e, j]):
                    continue
                dx, dy = position[e, j, 0] - px, position[e, j, 1] - py
                dist_sq = dx * dx + dy * dy
                if dist_sq > cut_sq:
                    continue
                if bounded and _negligible(
                    dx, dy, dist_sq, vx - velocity[e, j, 0], vy - velocity[e, j, 1], lam, gamma, reach
                ):
                    continue
                near[found] = j
                found += 1
    return found


@numba.njit(cache=True)
def _row_pairs(
    e: int,
    i: int,
    position: NDArray[np.float64],
    velocity: NDArray[np.float64],
    valid: NDArray[np.bool_],
    controlled: NDArray[np.bool_],
    settings: Settings,
    grid_origin: NDArray[np.float64],
    grid_cell: NDArray[np.float64],
    grid_dims: NDArray[np.int64],
    grid_start: NDArray[np.int64],
    grid_items: NDArray[np.int64],
    boxes: NDArray[np.float64],
    near: NDArray[np.int64],
    pair_j: NDArray[np.int64],
    pair_force: NDArray[np.float64],
) -> int:
    """Row i of the social pairs: its partners j > i ascending in ``pair_j`` and the unscaled force
    f_ij on i in ``pair_force`` (K, 2); returns K. ``near`` (N,) is scratch."""
    found = _upper_neighbours(
        e, i, position, velocity, valid, controlled, settings,
        grid_origin, grid_cell, grid_dims, grid_start, grid_items, boxes, near,
    )  # fmt: skip
    if found <= SMALL_ROW:  # ascending, as np.sort gives it (the slots are distinct), without its copy
        for k in range(found):
            j, m = near[k], k
            while m > 0 and pair_j[m - 1] > j:
                pair_j[m] = pair_j[m - 1]
                m -= 1
            pair_j[m] = j
    else:
        pair_j[:found] = np.sort(near[:found])
    lam, gamma, n, n_prime = settings.lambda_importance, settings.gamma, settings.n, settings.n_prime
    px, py = position[e, i, 0], position[e, i, 1]
    vx, vy = velocity[e, i, 0], velocity[e, i, 1]
    for k in range(found):
        j = pair_j[k]
        dx, dy = position[e, j, 0] - px, position[e, j, 1] - py
        dvx, dvy = vx - velocity[e, j, 0], vy - velocity[e, j, 1]
        fx, fy = _social_pair(dx, dy, dx * dx + dy * dy, dvx, dvy, 1.0, lam, gamma, n, n_prime)
        pair_force[k, 0], pair_force[k, 1] = fx, fy
    return found


@numba.njit(cache=True)
def _add_row(
    e: int,
    i: int,
    count: int,
    pair_j: NDArray[np.int64],
    pair_force: NDArray[np.float64],
    controlled: NDArray[np.bool_],
    social: NDArray[np.float64],
) -> None:
    """Adds row i's pairs: f_ij to i, f_ji = -f_ij to j (bit for bit: D_ji = -D_ij, the same B and
    theta). Rows added in ascending i give every pedestrian its terms in slot order."""
    ci = controlled[e, i]
    for k in range(count):
        j = pair_j[k]
        if ci:
            social[e, i, 0] += pair_force[k, 0]
            social[e, i, 1] += pair_force[k, 1]
        if controlled[e, j]:
            social[e, j, 0] -= pair_force[k, 0]
            social[e, j, 1] -= pair_force[k, 1]


@numba.njit(cache=True)
def _decide(
    e: int,
    i: int,
    position: NDArray[np.float64],
    velocity: NDArray[np.float64],
    goal: NDArray[np.float64],
    radius: NDArray[np.float64],
    max_speed: NDArray[np.float64],
    valid: NDArray[np.bool_],
    speed: NDArray[np.float64],
    robot_position: NDArray[np.float64],
    robot_velocity: NDArray[np.float64],
    robot_speed: NDArray[np.float64],
    robot_on: NDArray[np.bool_],
    grid_origin: NDArray[np.float64],
    grid_cell: NDArray[np.float64],
    grid_dims: NDArray[np.int64],
    grid_start: NDArray[np.int64],
    grid_items: NDArray[np.int64],
    seg_a: NDArray[np.float64],
    seg_b: NDArray[np.float64],
    seg_valid: NDArray[np.bool_],
    seg_group: NDArray[np.int64],
    circles: NDArray[np.float64],
    circle_valid: NDArray[np.bool_],
    settings: Settings,
    boxes: NDArray[np.float64],
    social: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:
    """Pedestrian i's forces and new velocity, written to ``out[:, e, i]`` (new velocity, desired,
    social, obstacle, look-ahead), given ``social`` (E, N, 2), the pedestrians' summed social
    terms, and the grid cells' ``boxes`` (:func:`_cell_boxes`). Reads only the pre-step state, so
    walkers can run in any order."""
    px, py = position[e, i, 0], position[e, i, 1]
    vx, vy = velocity[e, i, 0], velocity[e, i, 1]
    gx, gy = goal[e, i, 0] - px, goal[e, i, 1] - py
    dist = math.sqrt(gx * gx + gy * gy)
    ex, ey = (gx / dist, gy / dist) if dist > EPSILON else (0.0, 0.0)
    # v0 = min(v_max, |g - p| / t_slow): a damped stop at the goal.
    v0 = min(max_speed[e, i], dist / settings.slowdown_time)
    desired_x, desired_y = v0 * ex, v0 * ey

    social_x, social_y = social[e, i, 0], social[e, i, 1]
    votes = _pedestrian_votes(
        e, i, ex, ey, position, velocity, speed, valid, settings.look_ahead_range,
        grid_origin, grid_cell, grid_dims, grid_start, grid_items, boxes, True,
    )  # fmt: skip
    social_cut_sq, look_sq = settings.social_cutoff**2, settings.look_ahead_range**2
    lam, gamma, n, n_prime = settings.lambda_importance, settings.gamma, settings.n, settings.n_prime
    reach = settings.force_reach
    for k in range(robot_position.shape[1]):  # robots come after every pedestrian, in slot order
        if not robot_on[e, k]:
            continue
        dx, dy = robot_position[e, k, 0] - px, robot_position[e, k, 1] - py
        dist_sq = dx * dx + dy * dy
        ovx, ovy = robot_velocity[e, k, 0], robot_velocity[e, k, 1]
        if dist_sq <= social_cut_sq and not (
            reach < math.inf and _negligible(dx, dy, dist_sq, vx - ovx, vy - ovy, lam, gamma, reach)
        ):
            sx, sy = _social_pair(dx, dy, dist_sq, vx - ovx, vy - ovy, 1.0, lam, gamma, n, n_prime)
            social_x += sx
            social_y += sy
        if dist_sq < look_sq:
            votes += _look_ahead_vote(dx, dy, dist_sq, ex, ey, ovx, ovy, robot_speed[e, k])
    # Look-ahead: step aside, to the right of e when most oncoming walkers are on the left.
    look_x, look_y = 0.0, 0.0
    if votes < 0:
        look_x, look_y = 0.5 * ey, -0.5 * ex
    elif votes > 0:
        look_x, look_y = -0.5 * ey, 0.5 * ex
    obstacle_x, obstacle_y = 0.0, 0.0
    gap, bx, by, found = _nearest_obstacle(px, py, e, seg_a, seg_b, seg_valid, seg_group, circles, circle_valid)
    if found:
        offset = radius[e, i] if settings.obstacle_radius < 0.0 else settings.obstacle_radius
        amount = math.exp(min(MAX_EXPONENT, -(gap - offset) / settings.obstacle_sigma))
        obstacle_x, obstacle_y = amount * bx, amount * by

    forces = (
        (desired_x, social_x, obstacle_x, look_x, vx),
        (desired_y, social_y, obstacle_y, look_y, vy),
    )
    for axis in range(2):
        desired_k, social_k, obstacle_k, look_k, v_k = forces[axis]
        social_k *= settings.social_factor
        obstacle_k *= settings.obstacle_factor
        look_k *= settings.look_ahead_factor
        if settings.pedsim_integration:
            # libpedsim: F_des = v_max e; v' = 0.5 v + h a.
            desired_k *= settings.desired_factor
            carried = settings.momentum * v_k
        else:
            # Relaxation: F_des = (v0 e - v) / tau; v' = v + h a.
            desired_k = settings.desired_factor * (desired_k - v_k) / settings.relaxation_time
            carried = v_k
        accel = desired_k + social_k + obstacle_k + look_k
        out[0, e, i, axis] = carried + settings.dt * accel
        out[1, e, i, axis] = desired_k
        out[2, e, i, axis] = social_k
        out[3, e, i, axis] = obstacle_k
        out[4, e, i, axis] = look_k
    new_speed = math.sqrt(out[0, e, i, 0] ** 2 + out[0, e, i, 1] ** 2)
    if new_speed > max_speed[e, i]:
        out[0, e, i, 0] *= max_speed[e, i] / new_speed
        out[0, e, i, 1] *= max_speed[e, i] / new_speed


@numba.njit(cache=True)
def _decide_block(
    first: int,
    last: int,
    walker_env: NDArray[np.int64],
    walker_ped: NDArray[np.int64],
    arrays: tuple[Any, ...],
    settings: Settings,
    boxes: NDArray[np.float64],
    social: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:
    """:func:`_decide` for walkers ``first`` .. ``last - 1`` of the list (walker_env, walker_ped)."""
    (position, velocity, goal, radius, max_speed, valid, speed, robot_position, robot_velocity, robot_speed,
     robot_on, grid_origin, grid_cell, grid_dims, grid_start, grid_items, seg_a, seg_b, seg_valid, seg_group,
     circles, circle_valid) = arrays  # fmt: skip
    for w in range(first, last):
        _decide(
            walker_env[w], walker_ped[w], position, velocity, goal, radius, max_speed, valid, speed,
            robot_position, robot_velocity, robot_speed, robot_on, grid_origin, grid_cell, grid_dims,
            grid_start, grid_items, seg_a, seg_b, seg_valid, seg_group, circles, circle_valid, settings, boxes, social,
            out,
        )  # fmt: skip


@numba.njit(cache=True)
def _speeds(velocity: NDArray[np.float64]) -> NDArray[np.float64]:
    """|v| of (E, K, 2) velocities: (E, K)."""
    return np.sqrt(velocity[..., 0] ** 2 + velocity[..., 1] ** 2)


@numba.njit(cache=True)
def _step_serial(
    walker_env: NDArray[np.int64],
    walker_ped: NDArray[np.int64],
    row_ped: NDArray[np.int64],
    env_rows: NDArray[np.int64],
    controlled: NDArray[np.bool_],
    arrays: tuple[Any, ...],
    settings: tuple[Any, ...],
    out: NDArray[np.float64],
) -> None:
    """Every walker on this thread; ``settings`` is a :class:`Settings` as a plain tuple.

    The social pairs are evaluated once each, row by row (pedestrian ``row_ped[r]``, rows
    ``env_rows[e]`` .. ``env_rows[e + 1] - 1`` of environment e, ascending), and added at once.
    """
    named = Settings(*settings)
    position, velocity, valid, speed = arrays[0], arrays[1], arrays[5], arrays[6]
    grid_origin, grid_cell, grid_dims, grid_start, grid_items = arrays[11:16]
    count = position.shape[1]
    near, pair_j, pair_force = np.empty(count, np.int64), np.empty(count, np.int64), np.empty((count, 2))
    boxes = np.empty((grid_start.shape[0], grid_start.shape[1] - 1, BOX_FIELDS))
    social = np.zeros(position.shape)
    for e in range(env_rows.shape[0] - 1):
        _cell_boxes(position, velocity, speed, valid, grid_start, grid_items, e, boxes)
        for r in range(env_rows[e], env_rows[e + 1]):
            i = row_ped[r]
            found = _row_pairs(
                e, i, position, velocity, valid, controlled, named,
                grid_origin, grid_cell, grid_dims, grid_start, grid_items, boxes, near, pair_j, pair_force,
            )  # fmt: skip
            _add_row(e, i, found, pair_j, pair_force, controlled, social)
    _decide_block(0, walker_env.shape[0], walker_env, walker_ped, arrays, named, boxes, social, out)


@numba.njit(cache=True, parallel=True)
def _step_parallel(
    walker_env: NDArray[np.int64],
    walker_ped: NDArray[np.int64],
    row_ped: NDArray[np.int64],
    env_rows: NDArray[np.int64],
    controlled: NDArray[np.bool_],
    arrays: tuple[Any, ...],
    settings: tuple[Any, ...],
    out: NDArray[np.float64],
    chunks: int,
) -> None:
    """:func:`_step_serial` on numba's thread pool, in ``chunks`` contiguous blocks per pass.

    The pairs (the costly part) are evaluated in parallel into one table, rows in a fixed place;
    the table is then added environment by environment in the serial order, and the walkers are
    decided in parallel, each writing its own rows: the result equals the serial one bit for bit.
    Compiled only when first used (large crowds): parallel compilation is the slow part of the warm-up.
    """
    named = Settings(*settings)
    position, velocity, valid, speed = arrays[0], arrays[1], arrays[5], arrays[6]
    grid_origin, grid_cell, grid_dims, grid_start, grid_items = arrays[11:16]
    num_envs, count = position.shape[0], position.shape[1]
    boxes = np.empty((grid_start.shape[0], grid_start.shape[1] - 1, BOX_FIELDS))
    for e in numba.prange(num_envs):
        _cell_boxes(position, velocity, speed, valid, grid_start, grid_items, e, boxes)
    rows = row_ped.shape[0]
    row_env = np.empty(rows, np.int64)
    for e in range(num_envs):
        row_env[env_rows[e] : env_rows[e + 1]] = e
    row_chunks = max(1, min(rows, chunks))
    row_start = np.zeros(rows + 1, np.int64)
    for c in numba.prange(row_chunks):
        near = np.empty(count, np.int64)
        for r in range(c * rows // row_chunks, (c + 1) * rows // row_chunks):
            row_start[r + 1] = _upper_neighbours(
                row_env[r], row_ped[r], position, velocity, valid, controlled, named,
                grid_origin, grid_cell, grid_dims, grid_start, grid_items, boxes, near,
            )  # fmt: skip
    for r in range(rows):
        row_start[r + 1] += row_start[r]
    pair_j = np.empty(row_start[rows], np.int64)
    pair_force = np.empty((row_start[rows], 2))
    for c in numba.prange(row_chunks):
        near = np.empty(count, np.int64)
        for r in range(c * rows // row_chunks, (c + 1) * rows // row_chunks):
            a, b = row_start[r], row_start[r + 1]
            _row_pairs(
                row_env[r], row_ped[r], position, velocity, valid, controlled, named,
                grid_origin, grid_cell, grid_dims, grid_start, grid_items, boxes, near, pair_j[a:b],
                pair_force[a:b],
            )  # fmt: skip
    social = np.zeros(position.shape)
    for e in numba.prange(num_envs):
        for r in range(env_rows[e], env_rows[e + 1]):
            a, b = row_start[r], row_start[r + 1]
            _add_row(e, row_ped[r], b - a, pair_j[a:b], pair_force[a:b], controlled, social)
    walkers = walker_env.shape[0]
    walker_chunks = max(1, min(walkers, chunks))
    for c in numba.prange(walker_chunks):
        first, last = c * walkers // walker_chunks, (c + 1) * walkers // walker_chunks
        _decide_block(first, last, walker_env, walker_ped, arrays, named, boxes, social, out)


def sfm_step(
    position: FloatArray,
    velocity: FloatArray,
    goal: FloatArray,
    radius: FloatArray,
    max_speed: FloatArray,
    valid: NDArray[np.bool_],
    controlled: NDArray[np.bool_],
    robot_position: FloatArray,
    robot_velocity: FloatArray,
    robot_present: NDArray[np.bool_],
    grid_origin: FloatArray,
    grid_cell: FloatArray,
    grid_dims: NDArray[np.int64],
    grid_start: NDArray[np.int64],
    grid_items: NDArray[np.int64],
    seg_a: FloatArray,
    seg_b: FloatArray,
    seg_valid: NDArray[np.bool_],
    seg_group: NDArray[np.int64],
    circles: FloatArray,
    circle_valid: NDArray[np.bool_],
    settings: Settings,
    threads: int = 1,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """One SFM decision for every controlled pedestrian; the arrays are the fields of ``WorldState``
    (C-contiguous, float64 / bool / int64 as annotated).

    Args:
        position, velocity, goal: (E, N, 2) pedestrians, m, m/s, world frame.
        radius, max_speed: (E, N) m, m/s.
        valid, controlled: (E, N) bool; ``controlled`` is a subset of ``valid``.
        robot_position, robot_velocity: (E, R, 2); robot_present: (E, R) bool, the robots that
            exert the social and look-ahead terms when ``settings.robots_as_agents``.
        grid_*: the neighbour index over the pedestrians at ``position``
            (``WorldState.neighbor_index()``: origin (E, 2), cell (E,), dims (E, 2), cell_start,
            cell_items); the social pass visits the cells within ``social_cutoff``, the look-ahead
            vote those meeting its sector (0.3 rad either side of e, ``look_ahead_range`` long).
        seg_a, seg_b, seg_valid: (E, S, 2), (E, S, 2), (E, S): ``ObstacleState.segments()``, the
            polygon edges then the four room walls, m, world frame.
        seg_group: (E, S) polygon id of each edge, -1 for a wall (the nearest point is taken per
            polygon, as libpedsim does per obstacle).
        circles: (E, C, 3); circle_valid: (E, C).
        settings: the scalars.
        threads: 1 runs on this thread; more runs on numba's thread pool, 4 blocks of walkers per
            thread (the result is the same bit for bit).

    Returns:
        new velocity, desired, social, obstacle, look-ahead force: (E, N, 2) each, m/s and m/s^2,
        the forces already multiplied by their factors; zero for uncontrolled slots.
    """
    walker_env, walker_ped = (np.ascontiguousarray(w, dtype=np.int64) for w in np.nonzero(controlled))
    # The rows of the social pairs: every valid pedestrian (one that no strategy here drives still
    # pushes its controlled neighbours), by environment, then slot.
    row_env, row_ped = (np.ascontiguousarray(w, dtype=np.int64) for w in np.nonzero(valid))
    env_rows = np.searchsorted(row_env, np.arange(valid.shape[0] + 1)).astype(np.int64)
    robot_on = np.ascontiguousarray(robot_present & bool(settings.robots_as_agents))
    arrays = (
        position, velocity, goal, radius, max_speed, valid, _speeds(velocity),
        robot_position, robot_velocity, _speeds(robot_velocity), robot_on,
        grid_origin, grid_cell, grid_dims, grid_start, grid_items,
        seg_a, seg_b, seg_valid, seg_group, circles, circle_valid,
    )  # fmt: skip
    out = np.zeros((5, *position.shape))
    # numba's dispatcher types a NamedTuple argument field by field in Python, a plain tuple in C.
    if threads > 1:
        _step_parallel(walker_env, walker_ped, row_ped, env_rows, controlled, arrays, tuple(settings), out, 4 * threads)
    else:
        _step_serial(walker_env, walker_ped, row_ped, env_rows, controlled, arrays, tuple(settings), out)
    return out[0], out[1], out[2], out[3], out[4]


@numba.njit(cache=True)
def look_ahead_votes(
    position: NDArray[np.float64],
    velocity: NDArray[np.float64],
    valid: NDArray[np.bool_],
    direction: NDArray[np.float64],
    controlled: NDArray[np.bool_],
    grid_origin: NDArray[np.float64],
    grid_cell: NDArray[np.float64],
    grid_dims: NDArray[np.int64],
    grid_start: NDArray[np.int64],
    grid_items: NDArray[np.int64],
    look_range: float,
    sector: bool,
) -> NDArray[np.int64]:
    """The pedestrians' look-ahead vote sums (E, N) int64 for the ``controlled`` (E, N), each with
    its unit direction e (E, N, 2); ``sector`` picks the traversal (the step uses the sector and
    skips the cells without an oncoming mover; the full disc of every cell is the reference it is
    tested against). Robots not included."""
    speed = _speeds(velocity)
    votes = np.zeros(valid.shape, np.int64)
    boxes = np.empty((grid_start.shape[0], grid_start.shape[1] - 1, BOX_FIELDS))
    for e in range(valid.shape[0]):
        _cell_boxes(position, velocity, speed, valid, grid_start, grid_items, e, boxes)
        for i in range(valid.shape[1]):
            if controlled[e, i]:
                votes[e, i] = _pedestrian_votes(
                    e, i, direction[e, i, 0], direction[e, i, 1], position, velocity, speed, valid, look_range,
                    grid_origin, grid_cell, grid_dims, grid_start, grid_items, boxes, sector,
                )  # fmt: skip
    return votes
