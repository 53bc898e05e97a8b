"""numba kernels of the ``orca`` behaviour: RVO2 2.0.3's ORCA, in float64, for many agents at once.

The algorithm is RVO2's (van den Berg, Guy, Snape, Lin, Manocha; snape/RVO2, Apache-2.0), rewritten
in pedsimkit's own code from its published structure. :func:`solve_agents` (serial or on numba's
thread pool) runs, per agent:
obstacle neighbours and agent neighbours (:mod:`pedsimkit.behaviors._orca_spatial`), obstacle ORCA
lines, agent ORCA lines, the 2-D linear program and, only when it is infeasible, the fallback
program -- RVO2's ``computeNeighbors`` + ``computeNewVelocity``.

What the kernel is given is a handful of named structures (NamedTuples of arrays, read by name in
the numba code), built by the behaviour (:mod:`pedsimkit.behaviors.orca`) and nowhere else:

- :class:`Agents` -- who is solved: (A,) environment and candidate slots, max speeds, preferred
  velocities (pedestrians, or robots for the ORCA robot policy);
- :class:`Candidates` -- who is avoided: positions, velocities, radii and avoidance shares of the
  pedestrians, then the robots;
- :class:`Grid` -- one of the world's neighbour-index grids (:mod:`pedsimkit.core.neighbors`) and
  which of its members count: one over the pedestrians, one over the robots (agent neighbours);
- :class:`ObstacleTree` -- RVO2's obstacle vertices and BSP tree (obstacle neighbours and lines);
- :class:`Settings` -- RVO2's scalar parameters and dt, by name;
- and :func:`solve_agents` returns a :class:`Solution` (new velocities, line counts).

Each environment's part is taken once per run of its agents as views without the E axis
(:func:`_environment`). At the numba boundary the structures travel as plain tuples and are named
again inside: numba's dispatcher types a NamedTuple argument field by field in Python (about
0.5 µs per array, ~15 µs per call for 24 arrays, measured), a plain tuple in C.

Vectors are passed as scalar pairs ``(x, y)`` to keep the inner loops allocation-free. A line is a
point and a unit direction; velocity v satisfies it when det(direction, point - v) <= 0, i.e. v lies
on the left of the directed line. Units: m, s, m/s, world frame.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from pedsimkit.behaviors import _orca_spatial as spatial
from pedsimkit.behaviors._orca_spatial import RVO_EPSILON, _det

__all__ = ["Agents", "Candidates", "Grid", "ObstacleTree", "Settings", "Solution", "solve_agents"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

_TINY = 1e-12
"""Below this length a vector has no direction (coincident points); only a fallback applies."""


# --- what the kernel is given ----------------------------------------------------------------------
# One NamedTuple per kind of input; the behaviour builds them by name and the numba code reads them
# by name. Arrays are C-contiguous; inside the kernel each environment sees views without the E axis.


class Agents(NamedTuple):
    """The A agents to solve, and what is read of them only."""

    env: IntArray
    """(A,) int64: environment of agent a (agents of one environment are contiguous)."""
    slot: IntArray
    """(A,) int64: its candidate slot (pedestrian i is slot i, robot r is slot N + r)."""
    max_speed: FloatArray
    """(A,) float64, m/s: radius of the speed disc of the linear programs."""
    preferred: FloatArray
    """(A, 2) float64, m/s, world frame: preferred velocities."""


class Candidates(NamedTuple):
    """Everyone an agent may avoid: K = N + R slots, the N pedestrian slots first (pedestrian i is
    candidate i), then the robots (robot r is candidate N + r); the grids say who counts."""

    position: FloatArray
    """(E, K, 2) float64, m, world frame."""
    velocity: FloatArray
    """(E, K, 2) float64, m/s, world frame."""
    radius: FloatArray
    """(E, K) float64, m."""
    share: FloatArray
    """(E, K) float64: share of the avoidance an agent takes toward each (RVO2: 1/2; robots per mode)."""


class Grid(NamedTuple):
    """A uniform grid per environment over slots of one kind (a ``PointGrid`` of the world's
    neighbour index: pedestrians, or robots), and the members an agent may see."""

    origin: FloatArray
    """(E, 2) float64, m, world frame: corner of cell (0, 0)."""
    cell: FloatArray
    """(E,) float64, m: cell size."""
    dims: IntArray
    """(E, 2) int64: cells along x and y."""
    cell_start: IntArray
    """(E, C + 1) int64: candidates of cell c are ``cell_items[cell_start[c]:cell_start[c + 1]]``."""
    cell_items: IntArray
    """(E, S) int64: the grid's own slots (S = N or R), cell by cell."""
    use: BoolArray
    """(E, S) bool: the slots that are candidates (valid pedestrians; robots present and seen),
    a subset of the grid's members. Robot slot r is candidate N + r."""


class ObstacleTree(NamedTuple):
    """RVO2's obstacle vertices after the tree split edges, and the BSP tree, per environment
    (M = largest vertex count of the batch, padded; :func:`_orca_spatial.build_obstacle_tree`)."""

    points: FloatArray
    """(E, M, 2) float64, m, world frame: vertices."""
    next_index: IntArray
    """(E, M) int64: next vertex of the polygon (the edge i -> next_index[i])."""
    prev_index: IntArray
    """(E, M) int64: previous vertex."""
    direction: FloatArray
    """(E, M, 2) float64: unit direction of edge i -> next_index[i]."""
    convex: BoolArray
    """(E, M) bool: RVO2's convexity of each vertex."""
    node_obstacle: IntArray
    """(E, M) int64: edge of each tree node; node 0 is the root, -1 in node 0 means no obstacles."""
    node_left: IntArray
    """(E, M) int64: left child node, -1 none."""
    node_right: IntArray
    """(E, M) int64: right child node, -1 none."""


class Settings(NamedTuple):
    """RVO2's agent parameters (``OrcaParams``) and the time step."""

    neighbor_dist: float
    """m: candidates farther away are not neighbours."""
    max_neighbors: int
    """How many of the nearest neighbours get a line."""
    time_horizon: float
    """s: velocities stay collision-free against agents this long."""
    time_horizon_obst: float
    """s: the same against obstacles."""
    dt: float
    """s: time step (the horizon of agents that already overlap)."""


class Solution(NamedTuple):
    """What :func:`solve_agents` returns, row a for agent a."""

    velocity: FloatArray
    """(A, 2) float64, m/s, world frame: the new velocity."""
    num_lines: IntArray
    """(A,) int64: ORCA lines used (obstacle and agent lines), RVO2's ``getAgentNumORCALines``."""
    num_obstacle_lines: IntArray
    """(A,) int64: of which obstacle lines."""


# --- small vector helpers ------------------------------------------------------------------------


@numba.njit(cache=True)
def _unit(x: float, y: float, fx: float, fy: float) -> tuple[float, float]:
    """(x, y) normalised; the fallback (fx, fy) when it has no length (a case RVO2 turns into NaN)."""
    n = math.sqrt(x * x + y * y)
    if n < _TINY:
        return fx, fy
    return x / n, y / n


# --- the three linear programs -------------------------------------------------------------------


@numba.njit(cache=True)
def _lp1(dirs, pts, no, radius, ox, oy, direction_opt):
    """1-D program on line ``no``: the best point of it inside the speed disc and lines 0..no-1.

    Returns (feasible, x, y). With ``direction_opt`` the extreme point along (ox, oy) is taken,
    otherwise the point closest to (ox, oy).
    """
    dx, dy = dirs[no, 0], dirs[no, 1]
    px, py = pts[no, 0], pts[no, 1]
    dot = px * dx + py * dy
    discriminant = dot * dot + radius * radius - (px * px + py * py)
    if discriminant < 0.0:
        # The speed disc lies entirely outside line ``no``.
        return False, 0.0, 0.0
    root = math.sqrt(discriminant)
    t_left = -dot - root
    t_right = -dot + root
    for i in range(no):
        denominator = _det(dx, dy, dirs[i, 0], dirs[i, 1])
        numerator = _det(dirs[i, 0], dirs[i, 1], px - pts[i, 0], py - pts[i, 1])
        if abs(denominator) <= RVO_EPSILON:
            # (Almost) parallel: infeasible if line i excludes line ``no``, else no bound.
            if numerator < 0.0:
                return False, 0.0, 0.0
            continue
        t = numerator / denominator
        if denominator >= 0.0:
            t_right = min(t_right, t)  # line i bounds line ``no`` on the right
        else:
            t_left = max(t_left, t)  # line i bounds line ``no`` on the left
        if t_left > t_right:
            return False, 0.0, 0.0
    if direction_opt:
        t = t_right if ox * dx + oy * dy > 0.0 else t_left
    else:
        t = dx * (ox - px) + dy * (oy - py)
        t = min(max(t, t_left), t_right)
    return True, px + t * dx, py + t * dy


@numba.njit(cache=True)
def _lp2(dirs, pts, n, radius, ox, oy, direction_opt):
    """2-D program: closest point to (ox, oy) (or extreme along it) satisfying lines 0..n-1 in the disc.

    Returns (fail, x, y): ``fail`` is n on success, else the first line that made it infeasible,
    with (x, y) the result just before that line.
    """
    if direction_opt:
        rx, ry = ox * radius, oy * radius  # (ox, oy) is a unit vector here
    elif ox * ox + oy * oy > radius * radius:
        ux, uy = _unit(ox, oy, 0.0, 0.0)
        rx, ry = ux * radius, uy * radius
    else:
        rx, ry = ox, oy
    for i in range(n):
        if _det(dirs[i, 0], dirs[i, 1], pts[i, 0] - rx, pts[i, 1] - ry) > 0.0:
            ok, nx, ny = _lp1(dirs, pts, i, radius, ox, oy, direction_opt)
            if not ok:
                return i, rx, ry
            rx, ry = nx, ny
    return n, rx, ry


@numba.njit(cache=True)
def _lp3(dirs, pts, n, n_obstacle, begin, radius, rx, ry, proj_dirs, proj_pts):
    """Fallback when the 2-D program fails at line ``begin``: obstacle lines stay hard, and the largest
    violation of the agent lines is minimised. Returns the new (x, y)."""
    distance = 0.0
    for i in range(begin, n):
        dix, diy = dirs[i, 0], dirs[i, 1]
        if _det(dix, diy, pts[i, 0] - rx, pts[i, 1] - ry) <= distance:
            continue
        m = n_obstacle
        proj_dirs[:m] = dirs[:m]
        proj_pts[:m] = pts[:m]
        for j in range(n_obstacle, i):
            determinant = _det(dix, diy, dirs[j, 0], dirs[j, 1])
            if abs(determinant) <= RVO_EPSILON:
                if dix * dirs[j, 0] + diy * dirs[j, 1] > 0.0:
                    continue  # parallel, same direction: the bisector is undefined and not needed
                qx = 0.5 * (pts[i, 0] + pts[j, 0])  # antiparallel: the mid line
                qy = 0.5 * (pts[i, 1] + pts[j, 1])
            else:
                s = _det(dirs[j, 0], dirs[j, 1], pts[i, 0] - pts[j, 0], pts[i, 1] - pts[j, 1]) / determinant
                qx = pts[i, 0] + s * dix
                qy = pts[i, 1] + s * diy
            bx, by = _unit(dirs[j, 0] - dix, dirs[j, 1] - diy, -diy, dix)
            proj_pts[m, 0], proj_pts[m, 1] = qx, qy
            proj_dirs[m, 0], proj_dirs[m, 1] = bx, by
            m += 1
        fail, nx, ny = _lp2(proj_dirs, proj_pts, m, radius, -diy, dix, True)
        if fail >= m:
            # RVO2: failure here is floating-point noise only; the previous result is kept.
            rx, ry = nx, ny
        distance = _det(dix, diy, pts[i, 0] - rx, pts[i, 1] - ry)
    return rx, ry


# --- ORCA lines ----------------------------------------------------------------------------------


@numba.njit(cache=True)
def _agent_line(rel_x, rel_y, rv_x, rv_y, combined_radius, inv_tau, inv_dt, fallback_sign):
    """ORCA half-plane of one neighbour, before the responsibility factor.

    Args: relative position p_j - p_i and velocity v_i - v_j; r_i + r_j; 1/time_horizon; 1/dt;
    ``fallback_sign`` picks a separation direction for exactly coincident agents.

    Returns (dir_x, dir_y, u_x, u_y): the line direction and the smallest change u of the relative
    velocity that leaves the velocity obstacle.
    """
    dist_sq = rel_x * rel_x + rel_y * rel_y
    r_sq = combined_radius * combined_radius
    if dist_sq > r_sq:
        # No collision: w runs from the cut-off centre to the relative velocity.
        wx = rv_x - inv_tau * rel_x
        wy = rv_y - inv_tau * rel_y
        w_sq = wx * wx + wy * wy
        dot1 = wx * rel_x + wy * rel_y
        if dot1 < 0.0 and dot1 * dot1 > r_sq * w_sq:
            # Project on the cut-off circle.
            w_len = math.sqrt(w_sq)
            ux, uy = wx / w_len, wy / w_len
            return uy, -ux, (combined_radius * inv_tau - w_len) * ux, (combined_radius * inv_tau - w_len) * uy
        leg = math.sqrt(dist_sq - r_sq)
        if _det(rel_x, rel_y, wx, wy) > 0.0:
            # Project on the left leg.
            dx = (rel_x * leg - rel_y * combined_radius) / dist_sq
            dy = (rel_x * combined_radius + rel_y * leg) / dist_sq
        else:
            # Project on the right leg.
            dx = -(rel_x * leg + rel_y * combined_radius) / dist_sq
            dy = -(-rel_x * combined_radius + rel_y * leg) / dist_sq
        dot2 = rv_x * dx + rv_y * dy
        return dx, dy, dot2 * dx - rv_x, dot2 * dy - rv_y
    # Collision: project on the cut-off circle of one time step.
    wx = rv_x - inv_dt * rel_x
    wy = rv_y - inv_dt * rel_y
    w_len = math.sqrt(wx * wx + wy * wy)
    ux, uy = _unit(wx, wy, -fallback_sign, 0.0)
    return uy, -ux, (combined_radius * inv_dt - w_len) * ux, (combined_radius * inv_dt - w_len) * uy


@numba.njit(cache=True)
def _push(dirs, pts, n, dx, dy, px, py):
    """Append line (point, direction) at index n; return n + 1."""
    dirs[n, 0], dirs[n, 1] = dx, dy
    pts[n, 0], pts[n, 1] = px, py
    return n + 1


@numba.njit(cache=True)
def _obstacle_legs(o1, o2, r1x, r1y, r2x, r2y, s, dist_sq_line, radius, convex, udir):
    """Legs of an edge's velocity obstacle (tangents to the radius discs at its vertices).

    Returns (usable, o1, o2, left_x, left_y, right_x, right_y); when the edge is seen obliquely both
    legs come from one vertex and o1 == o2. ``usable`` is False for an oblique non-convex vertex.
    """
    r_sq = radius * radius
    d1 = r1x * r1x + r1y * r1y
    d2 = r2x * r2x + r2y * r2y
    if s < 0.0 and dist_sq_line <= r_sq:
        # Seen obliquely: the left vertex defines the velocity obstacle.
        if not convex[o1]:
            return False, o1, o2, 0.0, 0.0, 0.0, 0.0
        leg = math.sqrt(d1 - r_sq)
        return (
            True,
            o1,
            o1,
            (r1x * leg - r1y * radius) / d1,
            (r1x * radius + r1y * leg) / d1,
            (r1x * leg + r1y * radius) / d1,
            (-r1x * radius + r1y * leg) / d1,
        )
    if s > 1.0 and dist_sq_line <= r_sq:
        # Seen obliquely: the right vertex defines the velocity obstacle.
        if not convex[o2]:
            return False, o1, o2, 0.0, 0.0, 0.0, 0.0
        leg = math.sqrt(d2 - r_sq)
        return (
            True,
            o2,
            o2,
            (r2x * leg - r2y * radius) / d2,
            (r2x * radius + r2y * leg) / d2,
            (r2x * leg + r2y * radius) / d2,
            (-r2x * radius + r2y * leg) / d2,
        )
    # Usual situation; at a non-convex vertex the leg extends the cut-off line.
    if convex[o1]:
        leg = math.sqrt(d1 - r_sq)
        lx, ly = (r1x * leg - r1y * radius) / d1, (r1x * radius + r1y * leg) / d1
    else:
        lx, ly = -udir[o1, 0], -udir[o1, 1]
    if convex[o2]:
        leg = math.sqrt(d2 - r_sq)
        rx, ry = (r2x * leg + r2y * radius) / d2, (-r2x * radius + r2y * leg) / d2
    else:
        rx, ry = udir[o1, 0], udir[o1, 1]
    return True, o1, o2, lx, ly, rx, ry


@numba.njit(cache=True)
def _obstacle_collision_line(o1, o2, r1x, r1y, r2x, r2y, s, dist_sq_line, radius, convex, udir):
    """The agent disc already touches edge o1 -> o2: RVO2's line through velocity 0.

    Returns (case, dir_x, dir_y): case 0 no collision, 1 collision with a line, 2 collision that
    adds no line (a non-convex vertex, or one the neighbouring edge handles).
    """
    r_sq = radius * radius
    if s < 0.0 and r1x * r1x + r1y * r1y <= r_sq:
        if not convex[o1]:
            return 2, 0.0, 0.0
        dx, dy = _unit(-r1y, r1x, -udir[o1, 0], -udir[o1, 1])
        return 1, dx, dy
    if s > 1.0 and r2x * r2x + r2y * r2y <= r_sq:
        if not (convex[o2] and _det(r2x, r2y, udir[o2, 0], udir[o2, 1]) >= 0.0):
            return 2, 0.0, 0.0
        dx, dy = _unit(-r2y, r2x, -udir[o1, 0], -udir[o1, 1])
        return 1, dx, dy
    if 0.0 <= s < 1.0 and dist_sq_line <= r_sq:  # RVO2: s >= 0 && s < 1
        return 1, -udir[o1, 0], -udir[o1, 1]
    return 0, 0.0, 0.0


@numba.njit(cache=True)
def _add_obstacle_line(tree, o1, px, py, vx, vy, radius, inv_tau, dirs, pts, n):
    """Append the ORCA line of obstacle edge o1 -> next[o1] of ``tree`` (one environment's
    :class:`ObstacleTree`) for an agent at p with velocity v.

    The obstacle takes no share of the avoidance (no 1/2 factor). Returns the new line count.
    """
    opt, prv, udir, convex = tree.points, tree.prev_index, tree.direction, tree.convex
    o2 = tree.next_index[o1]
    r1x, r1y = opt[o1, 0] - px, opt[o1, 1] - py
    r2x, r2y = opt[o2, 0] - px, opt[o2, 1] - py
    # Skip an edge whose cut-off points an earlier obstacle line already covers.
    for j in range(n):
        c1 = _det(inv_tau * r1x - pts[j, 0], inv_tau * r1y - pts[j, 1], dirs[j, 0], dirs[j, 1])
        c2 = _det(inv_tau * r2x - pts[j, 0], inv_tau * r2y - pts[j, 1], dirs[j, 0], dirs[j, 1])
        if c1 - inv_tau * radius >= -RVO_EPSILON and c2 - inv_tau * radius >= -RVO_EPSILON:
            return n
    ex, ey = opt[o2, 0] - opt[o1, 0], opt[o2, 1] - opt[o1, 1]
    s = (-r1x * ex - r1y * ey) / (ex * ex + ey * ey)
    dist_sq_line = (-r1x - s * ex) ** 2 + (-r1y - s * ey) ** 2
    case, cdx, cdy = _obstacle_collision_line(o1, o2, r1x, r1y, r2x, r2y, s, dist_sq_line, radius, convex, udir)
    if case == 1:
        return _push(dirs, pts, n, cdx, cdy, 0.0, 0.0)
    if case == 2:
        return n
    usable, o1, o2, lx, ly, rx, ry = _obstacle_legs(o1, o2, r1x, r1y, r2x, r2y, s, dist_sq_line, radius, convex, udir)
    if not usable:
        return n
    # A leg never points into the neighbouring edge at a convex vertex: that edge's direction is
    # taken instead and marked "foreign" (projecting on it adds no line).
    nb = prv[o1]
    left_foreign = convex[o1] and _det(lx, ly, -udir[nb, 0], -udir[nb, 1]) >= 0.0
    if left_foreign:
        lx, ly = -udir[nb, 0], -udir[nb, 1]
    right_foreign = convex[o2] and _det(rx, ry, udir[o2, 0], udir[o2, 1]) <= 0.0
    if right_foreign:
        rx, ry = udir[o2, 0], udir[o2, 1]
    return _project_on_obstacle_vo(
        tree, o1, o2, px, py, vx, vy, radius, inv_tau, lx, ly, rx, ry, left_foreign, right_foreign, dirs, pts, n
    )


@numba.njit(cache=True)
def _project_on_obstacle_vo(
    tree, o1, o2, px, py, vx, vy, radius, inv_tau, lx, ly, rx, ry, left_foreign, right_foreign, dirs, pts, n
):
    """Project the current velocity on the nearest part of the edge's truncated velocity obstacle
    (left or right cut-off circle, cut-off segment, left or right leg) and append that line."""
    opt, udir = tree.points, tree.direction
    lcx, lcy = inv_tau * (opt[o1, 0] - px), inv_tau * (opt[o1, 1] - py)
    rcx, rcy = inv_tau * (opt[o2, 0] - px), inv_tau * (opt[o2, 1] - py)
    cvx, cvy = rcx - lcx, rcy - lcy
    same = o1 == o2
    t = 0.5 if same else ((vx - lcx) * cvx + (vy - lcy) * cvy) / (cvx * cvx + cvy * cvy)
    t_left = (vx - lcx) * lx + (vy - lcy) * ly
    t_right = (vx - rcx) * rx + (vy - rcy) * ry
    shift = radius * inv_tau
    if (t < 0.0 and t_left < 0.0) or (same and t_left < 0.0 and t_right < 0.0):
        # Left cut-off circle.
        ux, uy = _unit(vx - lcx, vy - lcy, -udir[o1, 1], udir[o1, 0])
        return _push(dirs, pts, n, uy, -ux, lcx + shift * ux, lcy + shift * uy)
    if t > 1.0 and t_right < 0.0:
        # Right cut-off circle.
        ux, uy = _unit(vx - rcx, vy - rcy, -udir[o1, 1], udir[o1, 0])
        return _push(dirs, pts, n, uy, -ux, rcx + shift * ux, rcy + shift * uy)
    inf = np.inf
    d_cut = inf if (t < 0.0 or t > 1.0 or same) else (vx - lcx - t * cvx) ** 2 + (vy - lcy - t * cvy) ** 2
    d_left = inf if t_left < 0.0 else (vx - lcx - t_left * lx) ** 2 + (vy - lcy - t_left * ly) ** 2
    d_right = inf if t_right < 0.0 else (vx - rcx - t_right * rx) ** 2 + (vy - rcy - t_right * ry) ** 2
    if d_cut <= d_left and d_cut <= d_right:
        # Cut-off segment.
        dx, dy = -udir[o1, 0], -udir[o1, 1]
        return _push(dirs, pts, n, dx, dy, lcx - shift * dy, lcy + shift * dx)
    if d_left <= d_right:
        if left_foreign:
            return n
        return _push(dirs, pts, n, lx, ly, lcx - shift * ly, lcy + shift * lx)
    if right_foreign:
        return n
    return _push(dirs, pts, n, -rx, -ry, rcx + shift * ry, rcy - shift * rx)


# --- one agent, then all agents ------------------------------------------------------------------


class _Scratch(NamedTuple):
    """Work arrays of one thread, reused for every agent it solves (L = M + max_neighbors + 1 lines)."""

    stack: IntArray  # (2 M + 2, 2) obstacle-tree traversal: node, phase
    obstacle_idx: IntArray  # (M + 1,) obstacle neighbours, nearest first
    obstacle_dist: FloatArray  # (M + 1,) their squared distances, m^2
    agent_idx: IntArray  # (max_neighbors + 1,) agent neighbours (candidate slots), nearest first
    agent_dist: FloatArray  # (max_neighbors + 1,) their squared distances, m^2
    dirs: FloatArray  # (L, 2) ORCA line directions
    pts: FloatArray  # (L, 2) ORCA line points, m/s
    proj_dirs: FloatArray  # (L, 2) lines of the fallback program
    proj_pts: FloatArray  # (L, 2)


@numba.njit(cache=True)
def _scratch(max_vertices, max_neighbors):
    max_lines = max_vertices + max_neighbors + 1
    return _Scratch(
        stack=np.empty((2 * max_vertices + 2, 2), np.int64),
        obstacle_idx=np.empty(max_vertices + 1, np.int64),
        obstacle_dist=np.empty(max_vertices + 1),
        agent_idx=np.empty(max_neighbors + 1, np.int64),
        agent_dist=np.empty(max_neighbors + 1),
        dirs=np.empty((max_lines, 2)),
        pts=np.empty((max_lines, 2)),
        proj_dirs=np.empty((max_lines, 2)),
        proj_pts=np.empty((max_lines, 2)),
    )


@numba.njit(cache=True)
def _grid_view(e, grid):
    """Environment ``e``'s view of a :class:`Grid`: every array without its leading E axis."""
    return Grid(
        origin=grid.origin[e],
        cell=grid.cell[e],
        dims=grid.dims[e],
        cell_start=grid.cell_start[e],
        cell_items=grid.cell_items[e],
        use=grid.use[e],
    )


@numba.njit(cache=True)
def _environment(e, candidates, grid, robot_grid, obstacles):
    """Environment ``e``'s views of the batch structures: every array without its leading E axis."""
    return (
        Candidates(
            position=candidates.position[e],
            velocity=candidates.velocity[e],
            radius=candidates.radius[e],
            share=candidates.share[e],
        ),
        _grid_view(e, grid),
        _grid_view(e, robot_grid),
        ObstacleTree(
            points=obstacles.points[e],
            next_index=obstacles.next_index[e],
            prev_index=obstacles.prev_index[e],
            direction=obstacles.direction[e],
            convex=obstacles.convex[e],
            node_obstacle=obstacles.node_obstacle[e],
            node_left=obstacles.node_left[e],
            node_right=obstacles.node_right[e],
        ),
    )


@numba.njit(cache=True)
def _solve_env(lo, hi, agents, candidates, grid, robot_grid, tree, settings, scratch, solution):
    """Agents lo..hi-1, all of one environment, given that environment's views (:func:`_environment`).

    Writes rows lo..hi-1 of ``solution``.
    """
    inv_tau, tau_obst, inv_dt = 1.0 / settings.time_horizon, settings.time_horizon_obst, 1.0 / settings.dt
    neighbor_dist_sq, max_neighbors = settings.neighbor_dist * settings.neighbor_dist, settings.max_neighbors
    dirs, pts = scratch.dirs, scratch.pts
    pos, vel, radius, share = candidates.position, candidates.velocity, candidates.radius, candidates.share
    has_obstacles = tree.node_obstacle[0] >= 0
    # Robots only where the environment's robot grid has members (most crowds have none or few).
    has_robots = robot_grid.cell_start[robot_grid.dims[0] * robot_grid.dims[1]] > 0
    n_ped = grid.use.shape[0]
    for a in range(lo, hi):
        i = agents.slot[a]
        px, py, vx, vy = pos[i, 0], pos[i, 1], vel[i, 0], vel[i, 1]
        r, vmax = radius[i], agents.max_speed[a]
        # Obstacle lines first (the hard constraints of the fallback program).
        n = 0
        if has_obstacles:
            range_sq = (tau_obst * vmax + r) ** 2
            n_on = spatial.obstacle_neighbors(
                px, py, range_sq, tree, scratch.stack, scratch.obstacle_idx, scratch.obstacle_dist
            )
            for k in range(n_on):
                n = _add_obstacle_line(tree, scratch.obstacle_idx[k], px, py, vx, vy, r, 1.0 / tau_obst, dirs, pts, n)
        n_obstacle = n
        # Then one line per agent neighbour, nearest first; each takes its share of the correction.
        n_an, reach_sq = spatial.agent_neighbors(
            i, px, py, neighbor_dist_sq, max_neighbors, pos, grid, scratch.agent_idx, scratch.agent_dist
        )
        if has_robots:
            n_an = spatial.robot_neighbors(
                i, px, py, reach_sq, max_neighbors, pos, robot_grid, n_ped, n_an, scratch.agent_idx, scratch.agent_dist
            )
        for k in range(n_an):
            j = scratch.agent_idx[k]
            dx, dy, ux, uy = _agent_line(
                pos[j, 0] - px,
                pos[j, 1] - py,
                vx - vel[j, 0],
                vy - vel[j, 1],
                r + radius[j],
                inv_tau,
                inv_dt,
                1.0 if i < j else -1.0,
            )
            n = _push(dirs, pts, n, dx, dy, vx + share[j] * ux, vy + share[j] * uy)
        fail, rx, ry = _lp2(dirs, pts, n, vmax, agents.preferred[a, 0], agents.preferred[a, 1], False)
        if fail < n:
            rx, ry = _lp3(dirs, pts, n, n_obstacle, fail, vmax, rx, ry, scratch.proj_dirs, scratch.proj_pts)
        solution.velocity[a, 0], solution.velocity[a, 1] = rx, ry
        solution.num_lines[a], solution.num_obstacle_lines[a] = n, n_obstacle


@numba.njit(cache=True)
def _solve_block(lo, hi, agents, candidates, grid, robot_grid, obstacles, settings, solution):
    """Agents lo..hi-1 with one scratch buffer, in runs of one environment (the per-environment
    views are taken once per run, not per agent)."""
    scratch = _scratch(obstacles.points.shape[1], settings.max_neighbors)
    a = lo
    while a < hi:
        e = agents.env[a]
        end = a + 1
        while end < hi and agents.env[end] == e:
            end += 1
        env_candidates, env_grid, env_robot_grid, env_tree = _environment(e, candidates, grid, robot_grid, obstacles)
        _solve_env(a, end, agents, env_candidates, env_grid, env_robot_grid, env_tree, settings, scratch, solution)
        a = end


@numba.njit(cache=True)
def _solve_serial(agents, candidates, grid, robot_grid, obstacles, settings, solution):
    """:func:`solve_agents` on this thread; the arguments are the structures as plain tuples."""
    agents = Agents(*agents)
    _solve_block(
        0,
        agents.env.shape[0],
        agents,
        Candidates(*candidates),
        Grid(*grid),
        Grid(*robot_grid),
        ObstacleTree(*obstacles),
        Settings(*settings),
        Solution(*solution),
    )


@numba.njit(cache=True, parallel=True)
def _solve_parallel(agents, candidates, grid, robot_grid, obstacles, settings, solution, chunks):
    """:func:`solve_agents` on the thread pool, the agents split into ``chunks`` contiguous blocks.

    Every agent is solved independently, so the result equals the serial one bit for bit. Compiled
    only when first used (large crowds): parallel compilation is the slow part of the warm-up.
    """
    agents = Agents(*agents)
    candidates, grid, robot_grid = Candidates(*candidates), Grid(*grid), Grid(*robot_grid)
    obstacles, settings, solution = ObstacleTree(*obstacles), Settings(*settings), Solution(*solution)
    count = agents.env.shape[0]
    chunks = max(1, min(count, chunks))
    for c in numba.prange(chunks):
        _solve_block(
            c * count // chunks,
            (c + 1) * count // chunks,
            agents,
            candidates,
            grid,
            robot_grid,
            obstacles,
            settings,
            solution,
        )


def solve_agents(
    agents: Agents,
    candidates: Candidates,
    grid: Grid,
    robot_grid: Grid,
    obstacles: ObstacleTree,
    settings: Settings,
    threads: int = 1,
) -> Solution:
    """ORCA's new velocity for agents a = 0..A-1, candidate ``agents.slot[a]`` of environment
    ``agents.env[a]``, from the pre-step state.

    Args:
        agents, candidates, obstacles: the batch, see the structures' docstrings.
        grid, robot_grid: the neighbour index's pedestrian and robot grids, with the members that
            count as candidates.
        settings: RVO2's agent parameters and the time step.
        threads: 1 runs on this thread; more runs on numba's thread pool, 4 blocks per thread (the
            result is the same bit for bit).

    Returns:
        The solution, (A, ...) arrays.
    """
    count = agents.env.shape[0]
    solution = Solution(np.zeros((count, 2)), np.zeros(count, np.int64), np.zeros(count, np.int64))
    # numba's dispatcher types a NamedTuple argument field by field in Python (about 0.5 µs per
    # array, measured), a plain tuple in C: the kernels take tuples and name them again inside.
    packed = (
        tuple(agents),
        tuple(candidates),
        tuple(grid),
        tuple(robot_grid),
        tuple(obstacles),
        tuple(settings),
        tuple(solution),
    )
    if threads > 1:
        _solve_parallel(*packed, 4 * threads)
    else:
        _solve_serial(*packed)
    return solution
