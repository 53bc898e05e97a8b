"""``lookahead-unicycle``: an expert that picks one of the paper's 28 (v, w) actions by rolling
each out against constant-velocity predictions of everyone around (perfect sensing).

Why it exists: cloning ``orca-unicycle`` into a discrete policy caps the student at what ORCA does
through the nearest of the 28 actions (81 % of demonstration episodes, docs/training.md). This
expert chooses *among* those actions, so its labels are exactly the student's action set, and it
plans for the unicycle it drives instead of tracking a holonomic velocity. It is the dynamic-window
idea (Fox, Burgard and Thrun 1997) on the paper's fixed action set:

1. every action is held for ``horizon`` seconds, an exact unicycle arc, sampled every
   ``sample_dt`` seconds;
2. pedestrians and the other robots move on at their current velocity;
3. at each sample the gaps (m, between discs, walls and obstacle edges) to the movers and to the
   static world are taken; a sample closer than ``collision_margin`` collides;
4. with ``switch_time`` > 0 a rollout is a plan of two actions: the first held for
   ``switch_time`` seconds, then each of the 28 for the rest of the horizon (28 x 28 plans, 28
   times the work), so the expert can see a way round that no single arc takes (turn, then go
   straight);
5. a plan's cost (s) is its time to the goal — the rollout's own up to the sample that reaches
   it, else the horizon plus the time to turn toward and drive the shortest free path from the
   rollout's end at full speed (a Dijkstra field around the obstacles, :mod:`._navigation_field`)
   — plus ``clearance_weight`` x the summed shortfall of the gaps below ``comfort_distance``
   (movers) and ``static_comfort`` (obstacles), plus ``collision_cost`` for a collision (up to
   twice that the sooner it comes); an action costs what its cheapest plan does, and the
   cheapest action wins, ties going to the lower index.

The rollouts and their clearances are batched over environments x robots x actions x samples. The
shortest-path fields are per robot: each is built once per goal and obstacle set (cached), and a
step looks each robot's up once for its 28 rollout ends (a Python loop over the robots of
obstacle scenes, a few dozen per batch: cheap next to the rollouts).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from pedsimkit.core.geometry import point_segment_distance, wrap_angle
from pedsimkit.core.params import PluginParams
from pedsimkit.core.policy import ActionSpec, Policy, PolicySpec
from pedsimkit.core.state import WorldState
from pedsimkit.envs.actions import DISCRETE_ACTIONS
from pedsimkit.policies._navigation_field import NavigationField, obstacle_clearance

__all__ = ["LookaheadParams", "LookaheadUnicycle", "rollout_clearance", "two_action_plans", "unicycle_arcs"]


class LookaheadParams(PluginParams):
    horizon: float = Field(3.0, gt=0, description="how long each action is held in the rollout, s")
    sample_dt: float = Field(0.1, gt=0, description="time between rollout samples, s")
    clearance_weight: float = Field(
        10.0, ge=0, description="seconds of penalty per metre of clearance below comfort, per second of rollout"
    )
    comfort_distance: float = Field(0.5, ge=0, description="gap to movers below which a sample is penalised, m")
    static_comfort: float = Field(0.1, ge=0, description="gap to obstacles and walls below which it is, m")
    collision_cost: float = Field(20.0, ge=0, description="seconds of penalty of a collision at the horizon's end")
    grid_cell: float = Field(
        0.1, ge=0, description="cell of the shortest-path field around static obstacles, m (0: straight line)"
    )
    blocked_cost: float = Field(10.0, ge=0, description="seconds added for a rollout ending in a blocked cell")
    collision_margin: float = Field(0.05, ge=0, description="a rollout sample closer than this collides, m")
    field_margin: float = Field(0.15, ge=0, description="the shortest path avoids passing closer than this, m")
    margin_weight: float = Field(4.0, ge=1, description="cost per metre within field_margin of an obstacle")
    goal_tolerance: float = Field(0.2, gt=0, description="a rollout sample this close to the goal reaches it, m")
    switch_time: float = Field(
        0.0,
        ge=0,
        description="0: each action is held for the whole horizon; > 0: it is held this long (s), then every "
        "one of the 28 is tried for the rest, and an action costs what its best continuation does",
    )


def unicycle_arcs(
    position: NDArray[np.float64],
    heading: NDArray[np.float64],
    actions: NDArray[np.float64],
    times: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Poses of robots holding each action, on the exact unicycle arc.

    Args:
        position: (E, R, 2) m, world frame.
        heading: (E, R) rad, world frame.
        actions: (A, 2) (v m/s, w rad/s).
        times: (K,) s after now.

    Returns:
        (positions (E, R, A, K, 2) m, headings (E, R, A, K) rad), world frame.
    """
    v = actions[:, 0][:, None]  # (A, 1)
    w = actions[:, 1][:, None]
    t = times[None, :]  # (1, K)
    turn = w * t  # (A, K)
    straight = np.abs(w) < 1e-9
    # Local frame (x forward): the arc, or the straight line where w = 0.
    safe_w = np.where(straight, 1.0, w)
    local_x = np.where(straight, v * t, v / safe_w * np.sin(turn))
    local_y = np.where(straight, 0.0, v / safe_w * (1.0 - np.cos(turn)))
    cos_h, sin_h = np.cos(heading)[..., None, None], np.sin(heading)[..., None, None]  # (E, R, 1, 1)
    x = position[..., 0][..., None, None] + cos_h * local_x - sin_h * local_y
    y = position[..., 1][..., None, None] + sin_h * local_x + cos_h * local_y
    return np.stack([x, y], axis=-1), heading[..., None, None] + turn


def two_action_plans(
    poses: NDArray[np.float64], headings: NDArray[np.float64], switch: int, times: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Plans of two actions: each of the A first actions up to sample ``switch``, then each of the A
    actions from there on.

    Args:
        poses: (E, R, A, K, 2) m, world frame: every action held for all K samples
            (:func:`unicycle_arcs` of ``DISCRETE_ACTIONS`` at ``times``).
        headings: (E, R, A, K) rad, world frame.
        switch: 0 < switch < K, the samples of the first action.
        times: (K,) s after now, evenly spaced from one step on.

    Returns:
        (positions (E, R, A * A, K, 2) m, headings (E, R, A * A, K) rad), plan ``A i + j``
        holding action i, then action j.
    """
    e_count, r_count, a_count, k_count = headings.shape
    start = poses[:, :, :, switch - 1].reshape(e_count, r_count * a_count, 2)  # the pose at the switch
    start_heading = headings[:, :, :, switch - 1].reshape(e_count, r_count * a_count)
    later, later_heading = unicycle_arcs(start, start_heading, DISCRETE_ACTIONS, times[: k_count - switch])
    later = later.reshape(e_count, r_count, a_count, a_count, k_count - switch, 2)
    later_heading = later_heading.reshape(e_count, r_count, a_count, a_count, k_count - switch)
    first = np.broadcast_to(poses[:, :, :, None, :switch], (e_count, r_count, a_count, a_count, switch, 2))
    first_heading = np.broadcast_to(headings[:, :, :, None, :switch], (e_count, r_count, a_count, a_count, switch))
    plan = np.concatenate([first, later], axis=-2).reshape(e_count, r_count, a_count * a_count, k_count, 2)
    plan_heading = np.concatenate([first_heading, later_heading], axis=-1)
    return plan, plan_heading.reshape(e_count, r_count, a_count * a_count, k_count)


def rollout_clearance(
    world: WorldState, poses: NDArray[np.float64], times: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Smallest gaps (m) from each rollout sample of each robot to the movers (pedestrians and the
    other robots, moving on at constant velocity) and to the static world (circles, obstacle edges,
    the room walls).

    Args:
        world: the current state.
        poses: (E, R, A, K, 2) m, world frame, sample k at ``times[k]``.
        times: (K,) s after now.

    Returns:
        (movers, static): (E, R, A, K) m each; negative where the robot's disc overlaps something
        (``inf``: nothing of that kind around).
    """
    p, r, o = world.pedestrians, world.robots, world.obstacles
    e_count, r_count = r.position.shape[:2]
    radius = r.radius[..., None, None]  # (E, R, 1, 1)
    gap = np.full(poses.shape[:-1], np.inf)
    static = np.full(poses.shape[:-1], np.inf)
    # Pedestrians and the other robots, predicted at constant velocity.
    movers = [(p.position, p.velocity, p.radius, p.valid, False)]
    if r_count > 1:
        movers.append((r.position, r.velocity, r.radius, r.present, True))
    for position, velocity, mover_radius, mask, are_robots in movers:
        if position.shape[1] == 0:
            continue
        future = position[:, None, :, :] + velocity[:, None, :, :] * times[None, :, None, None]  # (E, K, M, 2)
        delta = poses[:, :, :, :, None, :] - future[:, None, None]  # (E, R, A, K, M, 2)
        distance = np.linalg.norm(delta, axis=-1) - mover_radius[:, None, None, None, :] - radius[..., None]
        seen = mask[:, None, None, None, :]
        if are_robots:  # not oneself
            seen = seen & ~np.eye(r_count, dtype=bool)[None, :, None, None, :]
        gap = np.minimum(gap, np.where(seen, distance, np.inf).min(axis=-1))
    if o.circles.shape[1]:
        delta = poses[..., None, :] - o.circles[:, None, None, None, :, :2]  # (E, R, A, K, C, 2)
        distance = np.linalg.norm(delta, axis=-1) - o.circles[:, None, None, None, :, 2] - radius[..., None]
        static = np.minimum(static, np.where(o.circle_valid[:, None, None, None, :], distance, np.inf).min(axis=-1))
    if o.vertices.shape[1]:
        env = np.arange(e_count)[:, None]
        starts = o.vertices[:, None, None, None]  # (E, 1, 1, 1, V, 2)
        ends = o.vertices[env, o.next_index][:, None, None, None]
        distance = point_segment_distance(poses[..., None, :], starts, ends) - radius[..., None]
        static = np.minimum(static, np.where(o.vertex_valid[:, None, None, None, :], distance, np.inf).min(axis=-1))
    bounds = o.bounds[:, None, None, None, :]  # (E, 1, 1, 1, 4): NaN where there are no walls
    walls = (
        np.stack(
            [
                poses[..., 0] - bounds[..., 0],
                poses[..., 1] - bounds[..., 1],
                bounds[..., 2] - poses[..., 0],
                bounds[..., 3] - poses[..., 1],
            ],
            axis=-1,
        ).min(axis=-1)
        - radius
    )
    static = np.where(o.has_bounds[:, None, None, None], np.minimum(static, walls), static)
    return gap, static


class LookaheadUnicycle(Policy[LookaheadParams]):
    """Picks one of the 28 discrete actions by a short rollout of each (perfect sensing)."""

    name = "lookahead-unicycle"
    description = "expert: rolls out each of the paper's 28 actions against constant-velocity predictions"
    kinematics = "unicycle"
    uses_world_state = True

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(params)
        self._max_speed = float(DISCRETE_ACTIONS[:, 0].max())
        self._max_turn = float(DISCRETE_ACTIONS[:, 1].max())
        self._cache: dict[int, tuple[bytes, dict[int, NavigationField]]] = {}

    def spec(self) -> PolicySpec:
        """The paper's 28 (v, w) commands, chosen from the world state."""
        low = (float(DISCRETE_ACTIONS[:, 0].min()), float(DISCRETE_ACTIONS[:, 1].min()))
        high = (float(DISCRETE_ACTIONS[:, 0].max()), float(DISCRETE_ACTIONS[:, 1].max()))
        return PolicySpec("unicycle", reads_world=True, actions=ActionSpec(low, high), variant=self.name)

    def choose(self, world: WorldState) -> NDArray[np.int64]:
        """(E, R) index into ``DISCRETE_ACTIONS`` of the best-scoring action of every robot."""
        return np.argmin(self.action_costs(world), axis=-1)

    def action_costs(self, world: WorldState) -> NDArray[np.float64]:
        """(E, R, 28) s: the cost of each of ``DISCRETE_ACTIONS`` for every robot (lower is better):
        time to the goal plus the clearance and collision penalties (the module docstring's steps 4 and 5).
        Rows of robots that are not present hold finite but meaningless values."""
        p = self.params
        r = world.robots
        steps = max(1, round(p.horizon / p.sample_dt))
        times = p.sample_dt * np.arange(1, steps + 1, dtype=np.float64)
        poses, headings = unicycle_arcs(r.position, r.heading, DISCRETE_ACTIONS, times)  # (E, R, A, K, ...)
        switch = min(round(p.switch_time / p.sample_dt), steps)
        movers, static = rollout_clearance(world, poses, times)  # (E, R, A, K) each
        if switch == 0 or switch == steps:
            return self._plan_costs(world, poses, headings, movers, static, times)
        actions = len(DISCRETE_ACTIONS)
        plans, plan_headings = two_action_plans(poses, headings, switch, times)  # (E, R, A * A, K, ...)
        costs = []
        # In chunks of first actions, since the clearances hold (E, R, plans, K, movers) gaps at once;
        # the first action's samples are the single arcs' (their gaps are taken once, above).
        chunk = 4
        for first in range(0, actions, chunk):
            plan = slice(first * actions, (first + chunk) * actions)
            later_movers, later_static = rollout_clearance(world, plans[:, :, plan, switch:], times[switch:])
            early = slice(first, first + chunk)
            early_movers = np.repeat(movers[:, :, early, :switch], actions, axis=2)  # plan A i + j: i's
            early_static = np.repeat(static[:, :, early, :switch], actions, axis=2)
            costs.append(
                self._plan_costs(
                    world,
                    plans[:, :, plan],
                    plan_headings[:, :, plan],
                    np.concatenate([early_movers, later_movers], axis=-1),
                    np.concatenate([early_static, later_static], axis=-1),
                    times,
                )
            )
        every_plan = np.concatenate(costs, axis=-1)  # (E, R, A * A)
        best: NDArray[np.float64] = every_plan.reshape(*every_plan.shape[:-1], actions, actions).min(axis=-1)
        return best

    def _plan_costs(
        self,
        world: WorldState,
        poses: NDArray[np.float64],
        headings: NDArray[np.float64],
        movers: NDArray[np.float64],
        static: NDArray[np.float64],
        times: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """(E, R, P) s: the cost of each of P rollouts, given as poses (E, R, P, K, 2) m and
        headings (E, R, P, K) rad (world frame) at ``times`` (K,) s after now, with their gaps to
        the movers and the static world (E, R, P, K) m (:func:`rollout_clearance`)."""
        p = self.params
        r = world.robots
        steps = len(times)
        clearance = np.minimum(movers, static)
        to_goal = np.linalg.norm(poses - r.goal[:, :, None, None, :], axis=-1)  # (E, R, P, K)
        reached = to_goal < p.goal_tolerance
        # Samples after the goal is reached do not count: the episode ends there.
        first_reach = np.where(reached.any(axis=-1), reached.argmax(axis=-1), steps)  # (E, R, P)
        counts = np.arange(steps) <= first_reach[..., None]  # (E, R, P, K)
        collided = (clearance < p.collision_margin) & counts
        first_hit = np.where(collided.any(axis=-1), collided.argmax(axis=-1), steps)
        # Time to the goal: the rollout's own, then turn on the spot and drive straight at full speed.
        last = np.minimum(first_reach, steps - 1)[..., None]
        final_pose = np.take_along_axis(poses, last[..., None], axis=-2)[..., 0, :]
        final_heading = np.take_along_axis(headings, last, axis=-1)[..., 0]
        goal_direction = r.goal[:, :, None, :] - final_pose
        heading_error = np.abs(wrap_angle(np.arctan2(goal_direction[..., 1], goal_direction[..., 0]) - final_heading))
        remaining = np.linalg.norm(goal_direction, axis=-1) / self._max_speed + heading_error / self._max_turn
        remaining = self._around_obstacles(world, final_pose, final_heading, remaining)
        time_to_goal = np.where(first_reach < steps, times[np.minimum(first_reach, steps - 1)], times[-1] + remaining)
        shortfall = np.clip(p.comfort_distance - movers, 0.0, None) + np.clip(p.static_comfort - static, 0.0, None)
        shortfall = np.where(counts, shortfall, 0.0).sum(axis=-1)
        hit = first_hit < steps
        soonness = (steps - first_hit) / steps  # 1 for a collision at the first sample, -> 0 at the horizon
        cost: NDArray[np.float64] = (
            time_to_goal
            + p.clearance_weight * shortfall * p.sample_dt
            + np.where(hit, p.collision_cost * (1.0 + soonness), 0.0)
        )
        return cost

    def _around_obstacles(
        self,
        world: WorldState,
        final_pose: NDArray[np.float64],
        final_heading: NDArray[np.float64],
        straight: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """The time to the goal from each rollout's end (E, R, A) s along the shortest path around
        the static obstacles (turn toward that path, then drive it at full speed); ``straight``
        where an environment has no obstacle. A rollout ending in a blocked cell or cut off from
        the goal costs ``straight`` plus ``blocked_cost``."""
        if self.params.grid_cell <= 0:
            return straight
        remaining = straight.copy()
        r = world.robots
        for env in range(r.position.shape[0]):
            fields = self._fields_of(world, env)
            for robot, field in fields.items():
                distance, direction = field.lookup(final_pose[env, robot])  # (A,), (A, 2)
                error = np.abs(wrap_angle(np.arctan2(direction[:, 1], direction[:, 0]) - final_heading[env, robot]))
                error = np.where(distance < field.cell, 0.0, error)  # at the goal cell: no direction
                geodesic = distance / self._max_speed + error / self._max_turn
                remaining[env, robot] = np.where(
                    np.isfinite(distance), geodesic, straight[env, robot] + self.params.blocked_cost
                )
        return remaining

    def _fields_of(self, world: WorldState, env: int) -> dict[int, NavigationField]:
        """The navigation field of every present robot of ``env`` (empty without obstacles), cached
        until the environment's goals, radii or obstacles change."""
        r, o = world.robots, world.obstacles
        circles = o.circles[env][o.circle_valid[env]]
        valid = o.vertex_valid[env]
        if not len(circles) and not valid.any():
            return {}
        key = b"".join(
            a.tobytes()
            for a in (r.goal[env], r.radius[env], r.present[env], circles, o.vertices[env][valid], o.bounds[env])
        )
        cached = self._cache.get(env)
        if cached is not None and cached[0] == key:
            return cached[1]
        cell = self.params.grid_cell
        if o.has_bounds[env]:
            low, high = o.bounds[env, :2], o.bounds[env, 2:]
        else:  # no walls: everything that matters, and some room around it
            points = np.concatenate([circles[:, :2], o.vertices[env][valid], r.position[env], r.goal[env]])
            low, high = points.min(axis=0) - 2.0, points.max(axis=0) + 2.0
        xs = np.arange(low[0], high[0] + cell / 2, cell)
        ys = np.arange(low[1], high[1] + cell / 2, cell)
        centres = np.stack(np.meshgrid(xs, ys, indexing="xy"), axis=-1)  # (H, W, 2)
        starts = o.vertices[env][valid]
        ends = o.vertices[env][o.next_index[env]][valid]
        clearance = obstacle_clearance(
            centres, circles, starts, ends, o.polygon_id[env][valid], o.bounds[env] if o.has_bounds[env] else None
        )  # of the environment, whatever the robot's radius
        fields: dict[int, NavigationField] = {}
        for robot in np.flatnonzero(r.present[env]):
            radius = float(r.radius[env, robot])
            near = np.where(clearance < radius + self.params.field_margin, self.params.margin_weight, 1.0)
            weight = np.where(clearance < radius, np.inf, near)
            fields[int(robot)] = NavigationField(r.goal[env, robot], np.array([xs[0], ys[0]]), weight, cell)
        self._cache[env] = (key, fields)
        return fields

    def act(self, observation: Mapping[str, NDArray[np.float32]], world: WorldState) -> NDArray[np.float64]:
        """(E, R, 2) (v m/s, w rad/s): the chosen action of every robot (zero where not present)."""
        commands = DISCRETE_ACTIONS[self.choose(world)]
        commands[~world.robots.present] = 0.0
        return commands
