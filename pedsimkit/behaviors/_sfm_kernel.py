"""numba kernels of the social force model (libpedsim's forces, restated in docs/behaviors/sfm.md).

One call of :func:`sfm_step` computes, for every controlled pedestrian of every environment and
from the pre-step state, libpedsim's four forces (desired, Moussaïd social force summed over the
neighbours, nearest obstacle, look-ahead) and the new velocity. Everything runs in one compiled
call because at the sizes of training (E = 64, N = 10) the Python overhead of a few numpy calls
would cost more than the forces.

Loops run over environments, then pedestrians, then neighbours in slot order, so the floating-
point sums of one environment do not depend on the other environments of the batch (padding
slots are skipped, never added as zeros): a batch equals its environments run one at a time, bit
for bit. fastmath is off for the same reason.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.neighbors import cell_span

__all__ = ["Settings", "sfm_step"]

FloatArray = NDArray[np.float64]

EPSILON = 1e-9
"""Lengths below this (m, or m/s) count as zero."""
MAX_EXPONENT = 30.0
"""exp() arguments are capped here so a pedestrian far inside an obstacle gets a large, finite push."""
COS_OPPOSITE = math.cos(2.5)
"""libpedsim's look-ahead: a neighbour walks "opposite" when its heading differs by more than 2.5 rad."""
COS_AHEAD = math.cos(0.3)
"""... and it is "ahead" when it sits within 0.3 rad of the desired direction."""


class Settings(NamedTuple):
    """The scalars of :func:`sfm_step`: ``SocialForceParams`` of the same names (the meaning is
    documented there and in docs/behaviors/sfm.md), the three derived from its options, and dt."""

    lambda_importance: float
    gamma: float
    n: float
    n_prime: float
    social_cutoff: float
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
def interaction_forces(
    position: NDArray[np.float64],
    velocity: NDArray[np.float64],
    valid: NDArray[np.bool_],
    radius: NDArray[np.float64],
    direction: NDArray[np.float64],
    controlled: NDArray[np.bool_],
    robot_position: NDArray[np.float64],
    robot_velocity: NDArray[np.float64],
    robot_present: NDArray[np.bool_],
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
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Social, obstacle and look-ahead forces (unscaled, m/s^2) of the controlled pedestrians.

    Args:
        position, velocity: (E, N, 2) m, m/s, world frame, pedestrians; valid: (E, N) bool.
        radius: (E, N) m.
        direction: (E, N, 2) unit desired direction e (zero at the goal).
        controlled: (E, N) bool, pedestrians to compute.
        robot_position, robot_velocity: (E, R, 2); robot_present: (E, R) bool, the robots that
            exert a social force (after the pedestrians, as neighbours N..N+R-1).
        grid_*: the step's neighbour index over the pedestrians at ``position``
            (:class:`pedsimkit.core.neighbors.NeighborIndex`: origin, cell, dims, cell_start,
            cell_items); only neighbours within max(social_cutoff, look_ahead_range) are visited.
        seg_a, seg_b: (E, S, 2) m, wall segments (polygon edges, then room walls).
        seg_valid: (E, S) bool.
        seg_group: (E, S) int64, polygon id of the segment, -1 for a room wall.
        circles: (E, C, 3) (x, y, r) m; circle_valid: (E, C) bool.
        settings: the scalars (this function reads the social, look-ahead and obstacle ones).

    Returns:
        social, obstacle, look_ahead: (E, N, 2) each; zero for uncontrolled slots.
    """
    lam, gamma, n, n_prime = settings.lambda_importance, settings.gamma, settings.n, settings.n_prime
    social_cut_sq, look_sq = settings.social_cutoff**2, settings.look_ahead_range**2
    sigma, obstacle_radius = settings.obstacle_sigma, settings.obstacle_radius
    reach = max(settings.social_cutoff, settings.look_ahead_range)
    num_envs, num_peds = position.shape[0], position.shape[1]
    num_robots = robot_position.shape[1]
    social = np.zeros((num_envs, num_peds, 2))
    obstacle = np.zeros((num_envs, num_peds, 2))
    look = np.zeros((num_envs, num_peds, 2))
    speed = np.sqrt(velocity[..., 0] ** 2 + velocity[..., 1] ** 2)
    robot_speed = np.sqrt(robot_velocity[..., 0] ** 2 + robot_velocity[..., 1] ** 2)
    near = np.empty(num_peds, np.int64)
    for e in range(num_envs):
        votes = np.zeros(num_peds, dtype=np.int64)
        x0, y0, size = grid_origin[e, 0], grid_origin[e, 1], grid_cell[e]
        nx, ny = grid_dims[e, 0], grid_dims[e, 1]
        # Each pair once: the social force is antisymmetric bit for bit (D_ji = -D_ij, the same B and
        # theta), so f_ji = -f_ij. Rows run in slot order and each row's neighbours j > i are sorted,
        # so every pedestrian sums its neighbours in slot order, exactly as the all-pairs loop did.
        for i in range(num_peds):
            if not valid[e, i]:
                continue
            ci = controlled[e, i]
            px, py = position[e, i, 0], position[e, i, 1]
            vx, vy = velocity[e, i, 0], velocity[e, i, 1]
            found = 0
            gx0, gx1, gy0, gy1 = cell_span(px, py, reach, x0, y0, size, nx, ny)
            for gy in range(gy0, gy1 + 1):
                for gx in range(gx0, gx1 + 1):
                    c = gy * nx + gx
                    for slot in range(grid_start[e, c], grid_start[e, c + 1]):
                        j = grid_items[e, slot]
                        if j <= i or not valid[e, j]:
                            continue
                        cj = controlled[e, j]
                        if not (ci or cj):
                            continue
                        dx, dy = position[e, j, 0] - px, position[e, j, 1] - py
                        dist_sq = dx * dx + dy * dy
                        if dist_sq <= social_cut_sq:
                            near[found] = j
                            found += 1
                        if dist_sq < look_sq:  # integer votes: their order does not matter
                            if ci:
                                ex, ey = direction[e, i, 0], direction[e, i, 1]
                                ovx, ovy = velocity[e, j, 0], velocity[e, j, 1]
                                votes[i] += _look_ahead_vote(dx, dy, dist_sq, ex, ey, ovx, ovy, speed[e, j])
                            if cj:
                                votes[j] += _look_ahead_vote(
                                    -dx, -dy, dist_sq, direction[e, j, 0], direction[e, j, 1], vx, vy, speed[e, i]
                                )
            for j in np.sort(near[:found]):
                dx, dy = position[e, j, 0] - px, position[e, j, 1] - py
                dvx, dvy = vx - velocity[e, j, 0], vy - velocity[e, j, 1]
                sx, sy = _social_pair(dx, dy, dx * dx + dy * dy, dvx, dvy, 1.0, lam, gamma, n, n_prime)
                if ci:
                    social[e, i, 0] += sx
                    social[e, i, 1] += sy
                if controlled[e, j]:
                    social[e, j, 0] -= sx
                    social[e, j, 1] -= sy
            if not ci:
                continue
            for k in range(num_robots):  # robots come after every pedestrian, in slot order
                if not robot_present[e, k]:
                    continue
                dx, dy = robot_position[e, k, 0] - px, robot_position[e, k, 1] - py
                dist_sq = dx * dx + dy * dy
                ovx, ovy = robot_velocity[e, k, 0], robot_velocity[e, k, 1]
                if dist_sq <= social_cut_sq:
                    sx, sy = _social_pair(dx, dy, dist_sq, vx - ovx, vy - ovy, 1.0, lam, gamma, n, n_prime)
                    social[e, i, 0] += sx
                    social[e, i, 1] += sy
                if dist_sq < look_sq:
                    votes[i] += _look_ahead_vote(
                        dx, dy, dist_sq, direction[e, i, 0], direction[e, i, 1], ovx, ovy, robot_speed[e, k]
                    )
        for i in range(num_peds):
            if not controlled[e, i]:
                continue
            px, py = position[e, i, 0], position[e, i, 1]
            ex, ey = direction[e, i, 0], direction[e, i, 1]
            # Look-ahead: step aside, to the right of e when most oncoming walkers are on the left.
            if votes[i] < 0:
                look[e, i, 0], look[e, i, 1] = 0.5 * ey, -0.5 * ex
            elif votes[i] > 0:
                look[e, i, 0], look[e, i, 1] = -0.5 * ey, 0.5 * ex
            dist, bx, by, found_obstacle = _nearest_obstacle(
                px, py, e, seg_a, seg_b, seg_valid, seg_group, circles, circle_valid
            )
            if found_obstacle:
                offset = radius[e, i] if obstacle_radius < 0.0 else obstacle_radius
                amount = math.exp(min(MAX_EXPONENT, -(dist - offset) / sigma))
                obstacle[e, i, 0], obstacle[e, i, 1] = amount * bx, amount * by
    return social, obstacle, look


@numba.njit(cache=True)
def sfm_step(
    position: NDArray[np.float64],
    velocity: NDArray[np.float64],
    goal: NDArray[np.float64],
    radius: NDArray[np.float64],
    max_speed: NDArray[np.float64],
    valid: NDArray[np.bool_],
    controlled: NDArray[np.bool_],
    robot_position: NDArray[np.float64],
    robot_velocity: NDArray[np.float64],
    robot_present: NDArray[np.bool_],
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
    settings: tuple[Any, ...],
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """One SFM decision for every controlled pedestrian; the arrays are the fields of ``WorldState``.

    Args:
        position, velocity, goal: (E, N, 2) pedestrians, m, m/s, world frame.
        radius, max_speed: (E, N) m, m/s.
        valid, controlled: (E, N) bool; ``controlled`` is a subset of ``valid``.
        robot_position, robot_velocity: (E, R, 2); robot_present: (E, R) bool.
        grid_*: the neighbour index over the pedestrians at ``position`` (``WorldState.neighbor_index``).
        seg_a, seg_b, seg_valid: (E, S, 2), (E, S, 2), (E, S): ``ObstacleState.segments()``, the
            polygon edges then the four room walls, m, world frame.
        seg_group: (E, S) polygon id of each edge, -1 for a wall (the nearest point is taken per
            polygon, as libpedsim does per obstacle).
        circles: (E, C, 3); circle_valid: (E, C).
        settings: a :class:`Settings` passed as ``tuple(settings)`` (numba's dispatcher types a
            NamedTuple field by field in Python, a plain tuple in C; it is named again here).

    Returns:
        new velocity, desired, social, obstacle, look-ahead force: (E, N, 2) each, m/s and m/s^2,
        the forces already multiplied by their factors; zero for uncontrolled slots.
    """
    named = Settings(*settings)
    pedsim = named.pedsim_integration
    tau, momentum, slowdown, dt = named.relaxation_time, named.momentum, named.slowdown_time, named.dt
    f_des, f_soc, f_obs = named.desired_factor, named.social_factor, named.obstacle_factor
    f_look = named.look_ahead_factor
    num_envs, num_peds = position.shape[0], position.shape[1]
    direction = np.zeros((num_envs, num_peds, 2))
    desired = np.zeros((num_envs, num_peds, 2))
    for e in range(num_envs):
        for i in range(num_peds):
            if not controlled[e, i]:
                continue
            gx, gy = goal[e, i, 0] - position[e, i, 0], goal[e, i, 1] - position[e, i, 1]
            dist = math.sqrt(gx * gx + gy * gy)
            if dist > EPSILON:
                direction[e, i, 0], direction[e, i, 1] = gx / dist, gy / dist
            # v0 = min(v_max, |g - p| / t_slow): a damped stop at the goal.
            v0 = min(max_speed[e, i], dist / slowdown)
            desired[e, i, 0], desired[e, i, 1] = v0 * direction[e, i, 0], v0 * direction[e, i, 1]
    robots_as_agents = named.robots_as_agents
    social, obstacle, look = interaction_forces(
        position,
        velocity,
        valid,
        radius,
        direction,
        controlled,
        robot_position,
        robot_velocity,
        robot_present & robots_as_agents,
        grid_origin,
        grid_cell,
        grid_dims,
        grid_start,
        grid_items,
        seg_a,
        seg_b,
        seg_valid,
        seg_group,
        circles,
        circle_valid,
        named,
    )
    new_velocity = np.zeros((num_envs, num_peds, 2))
    for e in range(num_envs):
        for i in range(num_peds):
            if not controlled[e, i]:
                continue
            for k in range(2):
                social[e, i, k] *= f_soc
                obstacle[e, i, k] *= f_obs
                look[e, i, k] *= f_look
                if pedsim:
                    # libpedsim: F_des = v_max e; v' = 0.5 v + h a.
                    desired[e, i, k] *= f_des
                    carried = momentum * velocity[e, i, k]
                else:
                    # Relaxation: F_des = (v0 e - v) / tau; v' = v + h a.
                    desired[e, i, k] = f_des * (desired[e, i, k] - velocity[e, i, k]) / tau
                    carried = velocity[e, i, k]
                accel = desired[e, i, k] + social[e, i, k] + obstacle[e, i, k] + look[e, i, k]
                new_velocity[e, i, k] = carried + dt * accel
            speed = math.sqrt(new_velocity[e, i, 0] ** 2 + new_velocity[e, i, 1] ** 2)
            if speed > max_speed[e, i]:
                new_velocity[e, i, 0] *= max_speed[e, i] / speed
                new_velocity[e, i, 1] *= max_speed[e, i] / speed
    return new_velocity, desired, social, obstacle, look
