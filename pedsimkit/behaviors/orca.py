"""The ``orca`` behaviour: Optimal Reciprocal Collision Avoidance as in RVO2 2.0.3, batched.

Every pedestrian this strategy drives picks, each step, the velocity closest to its preferred
velocity (toward its goal at max speed, slowed so as not to overshoot) that is collision-free for
``time_horizon`` s against its ``max_neighbors`` nearest agents within ``neighbor_dist`` and for
``time_horizon_obst`` s against static obstacles (van den Berg et al., "Reciprocal n-body collision
avoidance", ISRR 2009; the RVO2 library, snape/RVO2). The geometry, the linear programs, the
neighbour rules and the obstacle tree follow RVO2 exactly, in float64 (RVO2 is float32); the
kernels live in :mod:`pedsimkit.behaviors._orca_kernel` (ORCA lines, programs) and
:mod:`pedsimkit.behaviors._orca_spatial` (neighbour queries, obstacle tree); agent neighbours are
found on the world's neighbour index (``WorldState.neighbor_index``: its pedestrian and robot
grids), built once per step and shared with every other pair search. See docs/behaviors/orca.md.

Neighbours are all valid pedestrians of the same environment, whatever their strategy (each is
assumed to reciprocate, as in RVO2), and, depending on ``robot_mode``, the robots that are present.
Obstacles are the scene's convex polygons, its circles (as regular polygons circumscribing them)
and its room bounds (an inside-out, clockwise polygon, as RVO2 supports).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numba
import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from pedsimkit.behaviors import _orca_kernel as kernel
from pedsimkit.behaviors import _orca_spatial as spatial
from pedsimkit.core.behavior import Behavior, StepContext
from pedsimkit.core.geometry import circle_polygon, preferred_velocity
from pedsimkit.core.hookspecs import hookimpl
from pedsimkit.core.neighbors import PointGrid
from pedsimkit.core.params import PluginParams
from pedsimkit.core.state import ObstacleState, WorldState
from pedsimkit.errors import ConfigError

__all__ = ["Orca", "OrcaParams", "obstacle_polygons"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

_ROBOT_SHARE = {"ignore": 0.0, "reciprocal": 0.5, "avoid": 1.0}
"""Share of the avoidance a pedestrian takes toward a robot, per ``robot_mode``."""

_PARALLEL_MIN_AGENTS = 1024
"""Below this many agents (about 1 ms of work) the kernel runs on one thread: waking the thread pool
costs tens of µs, and a parallel step waits for its slowest thread when other processes keep a core
busy (a training run on the same machine). ``numba.set_num_threads(1)`` makes it serial always."""


class OrcaParams(PluginParams):
    """Parameters of ``orca`` (RVO2's agent parameters; defaults from RVO2's examples)."""

    neighbor_dist: float = Field(
        10.0,
        ge=0.0,
        description="m; other agents whose centres are farther than this are ignored (larger is slower, "
        "too small is unsafe)",
    )
    max_neighbors: int = Field(10, ge=0, description="how many of the nearest agents within neighbor_dist are used")
    time_horizon: float = Field(
        5.0,
        gt=0.0,
        description="s; velocities stay collision-free against agents this long (larger reacts earlier, "
        "with less freedom)",
    )
    time_horizon_obst: float = Field(
        5.0,
        gt=0.0,
        description="s; the same against obstacles, which are also searched within "
        "time_horizon_obst * max_speed + radius",
    )
    robot_mode: Literal["ignore", "reciprocal", "avoid"] = Field(
        "reciprocal",
        description="robots: 'ignore' (not seen), 'reciprocal' (an ORCA agent taking half of the avoidance, "
        "as when a robot is added to RVO2 as an agent), 'avoid' (the pedestrian takes all of it)",
    )
    circle_sides: int = Field(
        8, ge=3, le=256, description="sides of the regular polygon circumscribing a circle obstacle"
    )


@dataclass
class _ObstacleCache:
    """RVO2's obstacle structure per environment, after the tree has split edges.

    Attributes:
        tree: the kernel's (E, M, ...) arrays (M = largest vertex count of the batch, padded).
        source: copies of the obstacle arrays this was built from, to notice changes.
    """

    tree: kernel.ObstacleTree
    source: tuple[NDArray[np.generic], ...]


def obstacle_polygons(obstacles: ObstacleState, env: int, circle_sides: int) -> list[FloatArray]:
    """The obstacles of environment ``env`` as RVO2 polygons, in the order they are added to it.

    Args:
        obstacles: the batch's obstacles.
        env: environment index.
        circle_sides: sides of the regular polygon circumscribing each circle.

    Returns:
        (K, 2) float64 arrays, m, world frame: the scene's polygons (counter-clockwise), then one
        counter-clockwise polygon per circle, then, if the room has bounds, its walls as a
        clockwise (inside-out) rectangle.
    """
    polygons: list[FloatArray] = []
    valid = obstacles.vertex_valid[env]
    ids = obstacles.polygon_id[env]
    for k in np.unique(ids[valid]):
        polygons.append(obstacles.vertices[env][valid & (ids == k)].astype(np.float64))
    for x, y, r in obstacles.circles[env][obstacles.circle_valid[env]]:
        polygons.append(circle_polygon(np.array([x, y]), float(r), circle_sides))
    if obstacles.has_bounds[env]:
        x0, y0, x1, y1 = obstacles.bounds[env]
        polygons.append(np.array([[x0, y0], [x0, y1], [x1, y1], [x1, y0]], dtype=np.float64))
    return polygons


_Vertices = tuple[FloatArray, IntArray, IntArray, FloatArray, BoolArray]


def _rvo2_vertices(polygons: Sequence[FloatArray]) -> _Vertices:
    """RVO2's ``addObstacle`` for each polygon in turn: vertices, next, prev, unit direction, convexity."""
    if not polygons:
        none = np.zeros(0, np.int64)
        return np.zeros((0, 2)), none, none.copy(), np.zeros((0, 2)), np.zeros(0, bool)
    points = np.concatenate(polygons, axis=0)
    sizes = np.array([len(p) for p in polygons])
    starts = np.repeat(np.cumsum(sizes) - sizes, sizes)
    local = np.arange(len(points)) - starts
    size = np.repeat(sizes, sizes)
    nxt = starts + (local + 1) % size
    prv = starts + (local - 1) % size
    edge = points[nxt] - points
    direction = edge / np.linalg.norm(edge, axis=1, keepdims=True)
    # RVO2: convex when the vertex lies left of (or on) the line from its previous to its next vertex.
    a, b, c = points[prv], points, points[nxt]
    left_of = (a[:, 0] - c[:, 0]) * (b[:, 1] - a[:, 1]) - (a[:, 1] - c[:, 1]) * (b[:, 0] - a[:, 0])
    convex = (left_of >= 0.0) | (size == 2)
    return points, nxt.astype(np.int64), prv.astype(np.int64), direction, convex


def _padded_tree(num_envs: int, width: int) -> kernel.ObstacleTree:
    """(E, width, ...) arrays without obstacles: zeros, and -1 ("no node") in the tree's nodes."""
    return kernel.ObstacleTree(
        points=np.zeros((num_envs, width, 2)),
        next_index=np.zeros((num_envs, width), np.int64),
        prev_index=np.zeros((num_envs, width), np.int64),
        direction=np.zeros((num_envs, width, 2)),
        convex=np.zeros((num_envs, width), bool),
        node_obstacle=np.full((num_envs, width), -1, np.int64),
        node_left=np.full((num_envs, width), -1, np.int64),
        node_right=np.full((num_envs, width), -1, np.int64),
    )


def _build_tree(polygons: Sequence[FloatArray]) -> kernel.ObstacleTree:
    """RVO2's ``processObstacles`` for one environment: vertices after splitting, and the tree
    (an :class:`~pedsimkit.behaviors._orca_kernel.ObstacleTree` whose arrays lack the E axis)."""
    points, nxt, prv, direction, convex = _rvo2_vertices(polygons)
    count = len(points)
    capacity = 2 * count + 8
    while True:
        opt = np.zeros((capacity, 2))
        opt[:count] = points
        nx_, pv_ = np.zeros(capacity, np.int64), np.zeros(capacity, np.int64)
        nx_[:count], pv_[:count] = nxt, prv
        ud = np.zeros((capacity, 2))
        ud[:count] = direction
        cv = np.zeros(capacity, bool)
        cv[:count] = convex
        total, node_obst, node_left, node_right = spatial.build_obstacle_tree(opt, nx_, pv_, ud, cv, count)
        if total >= 0:
            return kernel.ObstacleTree(
                points=opt[:total],
                next_index=nx_[:total],
                prev_index=pv_[:total],
                direction=ud[:total],
                convex=cv[:total],
                node_obstacle=node_obst[:total],
                node_left=node_left[:total],
                node_right=node_right[:total],
            )
        capacity *= 2  # more edges were split than there was room for


class Orca(Behavior[OrcaParams]):
    """RVO2's ORCA for every pedestrian of the strategy in every environment, in one call."""

    name = "orca"
    description = "Optimal Reciprocal Collision Avoidance as in RVO2 2.0.3 (agents, obstacles, robots)"

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(params)
        self._obstacles: _ObstacleCache | None = None
        self._debug: dict[str, FloatArray] = {}

    # --- obstacles --------------------------------------------------------------------------

    def reset(self, world: WorldState, env_mask: BoolArray, ctx: StepContext) -> None:
        """Rebuild the obstacle trees of the environments in ``env_mask`` (E,) (idempotent)."""
        self._update_obstacles(world.obstacles, np.asarray(env_mask, dtype=bool))

    def _update_obstacles(self, obstacles: ObstacleState, force: BoolArray | None = None) -> _ObstacleCache:
        """The cache, rebuilt for environments whose obstacles changed since it was built (or ``force``)."""
        source = (
            obstacles.vertices,
            obstacles.vertex_valid,
            obstacles.polygon_id,
            obstacles.circles,
            obstacles.circle_valid,
            obstacles.bounds,
        )
        num_envs = obstacles.bounds.shape[0]
        cache = self._obstacles
        if cache is None or any(a.shape != b.shape for a, b in zip(source, cache.source, strict=True)):
            stale = np.ones(num_envs, bool)
        elif all(np.array_equal(a, b, equal_nan=True) for a, b in zip(source, cache.source, strict=True)):
            stale = np.zeros(num_envs, bool)  # the usual case, checked cheaply
        else:
            stale = np.zeros(num_envs, bool)
            for now, then in zip(source, cache.source, strict=True):
                differs = now != then
                if now.dtype.kind == "f":
                    differs &= ~(np.isnan(now) & np.isnan(then))  # NaN bounds mean "no walls"
                stale |= np.any(differs.reshape(num_envs, -1), axis=1)
        if force is not None:
            stale |= force
        if not stale.any() and cache is not None:
            return cache
        built = {
            int(e): _build_tree(obstacle_polygons(obstacles, int(e), self.params.circle_sides))
            for e in np.nonzero(stale)[0]
        }
        self._obstacles = cache = self._merge(cache, built, num_envs, tuple(a.copy() for a in source))
        return cache

    @staticmethod
    def _merge(
        cache: _ObstacleCache | None,
        built: Mapping[int, kernel.ObstacleTree],
        num_envs: int,
        source: tuple[NDArray[np.generic], ...],
    ) -> _ObstacleCache:
        """Write freshly built environments into the padded arrays, growing them when needed."""
        old = 0 if cache is None or cache.tree.points.shape[0] != num_envs else cache.tree.points.shape[1]
        width = max([old, 1] + [len(b.points) for b in built.values()])
        if cache is None or width != old:
            grown = _padded_tree(num_envs, width)
            if old:
                assert cache is not None
                for grown_array, old_array in zip(grown, cache.tree, strict=True):
                    grown_array[:, :old] = old_array
            cache = _ObstacleCache(grown, source)
        cache.source = source
        empty = _padded_tree(1, width)
        for e, env_tree in built.items():
            m = len(env_tree.points)
            for batch_array, empty_array, env_array in zip(cache.tree, empty, env_tree, strict=True):
                batch_array[e] = empty_array[0]
                batch_array[e, :m] = env_array
        return cache

    # --- velocities -------------------------------------------------------------------------

    def preferred_velocities(self, world: WorldState) -> FloatArray:
        """(E, N, 2) m/s, world frame: toward the goal at max speed, slowed so as not to overshoot."""
        return preferred_velocity(world)

    def compute_velocities(self, world: WorldState, controlled: BoolArray, ctx: StepContext) -> FloatArray:
        """ORCA velocities (E, N, 2) m/s, world frame, for the ``controlled`` (E, N) pedestrians."""
        preferred = self.preferred_velocities(world)
        return self.solve(world, controlled, preferred, ctx.dt)

    def solve(self, world: WorldState, controlled: BoolArray, preferred: FloatArray, dt: float) -> FloatArray:
        """ORCA's new velocity for given preferred velocities (one RVO2 ``doStep`` without the update).

        Args:
            world: the state before the step; positions, velocities, radii and max speeds are read.
            controlled: (E, N) bool, the pedestrians to solve for.
            preferred: (E, N, 2) float64, m/s, world frame.
            dt: time step, s (used for agents that already overlap).

        Returns:
            (E, N, 2) float64, m/s, world frame; zero outside ``controlled``.
        """
        p = world.pedestrians
        num_envs, n_ped = p.valid.shape
        preferred = np.ascontiguousarray(preferred, dtype=np.float64)
        if preferred.shape != (num_envs, n_ped, 2):
            raise ConfigError(
                f"orca: preferred velocities have shape {preferred.shape}, expected {(num_envs, n_ped, 2)} (E, N, 2)"
            )
        mask = np.asarray(controlled, dtype=bool) & p.valid
        # Contiguous copies: nonzero's views are strided, and a second array layout is a second compile.
        env_idx, ped_idx = (np.ascontiguousarray(i, dtype=np.int64) for i in np.nonzero(mask))
        robot_share = _ROBOT_SHARE[self.params.robot_mode]
        agents = kernel.Agents(
            env=env_idx, slot=ped_idx, max_speed=_f64(p.max_speed[env_idx, ped_idx]), preferred=preferred[mask]
        )
        robots_seen = world.robots.present & (robot_share > 0.0)
        solution = self._solve_agents(world, agents, robot_share, robots_seen, dt)
        velocity = np.zeros((num_envs, n_ped, 2))
        velocity[env_idx, ped_idx] = solution.velocity
        lines = np.zeros((num_envs, n_ped))
        obstacle_lines = np.zeros((num_envs, n_ped))
        lines[env_idx, ped_idx] = solution.num_lines
        obstacle_lines[env_idx, ped_idx] = solution.num_obstacle_lines
        self._debug = {
            "orca/preferred_velocity": np.where(mask[..., None], preferred, 0.0),
            "orca/new_velocity": velocity,
            "orca/num_lines": lines,
            "orca/num_obstacle_lines": obstacle_lines,
        }
        return velocity

    def solve_robots(
        self, world: WorldState, controlled: BoolArray, preferred: FloatArray, max_speed: float, dt: float
    ) -> FloatArray:
        """ORCA's new velocity for robots solved as ORCA agents (the ORCA robot policy).

        A robot avoids the valid pedestrians and the other robots present, each taking half of the
        avoidance (as when the robot is added to RVO2 as an agent); ``robot_mode`` does not apply.

        Args:
            world: the state before the step.
            controlled: (E, R) bool, the robots to solve for (only present ones are).
            preferred: (E, R, 2) float64, m/s, world frame.
            max_speed: m/s, the robots' speed limit.
            dt: time step, s.

        Returns:
            (E, R, 2) float64, m/s, world frame; zero outside ``controlled``.
        """
        r = world.robots
        preferred = np.ascontiguousarray(preferred, dtype=np.float64)
        if preferred.shape != r.position.shape:
            raise ConfigError(
                f"orca: robot preferred velocities have shape {preferred.shape}, expected {r.position.shape} (E, R, 2)"
            )
        mask = np.asarray(controlled, dtype=bool) & r.present
        env_idx, robot_idx = (np.ascontiguousarray(i, dtype=np.int64) for i in np.nonzero(mask))
        agents = kernel.Agents(
            env=env_idx,
            slot=robot_idx + world.pedestrians.count,
            max_speed=np.full(len(env_idx), float(max_speed)),
            preferred=preferred[mask],
        )
        solution = self._solve_agents(world, agents, 0.5, r.present, dt)
        velocity = np.zeros(r.position.shape)
        velocity[env_idx, robot_idx] = solution.velocity
        return velocity

    def _solve_agents(
        self, world: WorldState, agents: kernel.Agents, robot_share: float, robots_seen: BoolArray, dt: float
    ) -> kernel.Solution:
        """Run the kernel for ``agents`` against the valid pedestrians and the ``robots_seen`` (E, R),
        found on the world's neighbour index; robots take ``robot_share`` of the avoidance."""
        if not len(agents.env):
            return kernel.Solution(np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0, np.int64))
        obstacles = self._update_obstacles(world.obstacles)
        candidates = _gather_candidates(world, robot_share)
        index = world.neighbor_index()  # the step's grids, built once and shared
        grid = _grid(index, world.pedestrians.valid)
        robot_grid = _grid(index.robots, robots_seen)
        prm = self.params
        settings = kernel.Settings(
            neighbor_dist=float(prm.neighbor_dist),
            max_neighbors=int(prm.max_neighbors),
            time_horizon=float(prm.time_horizon),
            time_horizon_obst=float(prm.time_horizon_obst),
            dt=float(dt),
        )
        # Ask numba for its threads only for large crowds: the query starts numba's OpenMP layer, which
        # resets the thread count torch shares with it (a 1-thread rollout would run on 2 again).
        threads = numba.get_num_threads() if len(agents.env) >= _PARALLEL_MIN_AGENTS else 1
        return kernel.solve_agents(agents, candidates, grid, robot_grid, obstacles.tree, settings, threads)

    def debug_info(self) -> dict[str, FloatArray]:
        """Internals of the last call, all (E, N, ...) and zero outside the controlled pedestrians.

        ``orca/preferred_velocity`` and ``orca/new_velocity`` (E, N, 2) m/s, world frame;
        ``orca/num_lines`` (E, N) ORCA half-planes used (obstacle and agent lines);
        ``orca/num_obstacle_lines`` (E, N) of which from obstacles.
        """
        return dict(self._debug)


def _f64(array: NDArray[np.generic]) -> FloatArray:
    """A contiguous float64 array (what the kernels take)."""
    return np.ascontiguousarray(array, dtype=np.float64)


def _grid(grid: PointGrid, use: BoolArray) -> kernel.Grid:
    """A grid of the neighbour index for the kernel, with the members ``use`` (E, S) that count."""
    if np.any(use & ~grid.members):
        raise ValueError("orca: a candidate is not in the neighbour index (rebuild it)")
    return kernel.Grid(grid.origin, grid.cell, grid.dims, grid.cell_start, grid.cell_items, np.ascontiguousarray(use))


def _gather_candidates(world: WorldState, robot_share: float) -> kernel.Candidates:
    """Everything an ORCA agent may avoid, pedestrians 0..N-1 then robots N..N+R-1.

    Pedestrians of any strategy take RVO2's half of the avoidance, robots ``robot_share``.
    Shapes: see the kernel's structures.
    """
    p, r = world.pedestrians, world.robots
    return kernel.Candidates(
        position=_f64(np.concatenate([p.position, r.position], axis=1)),
        velocity=_f64(np.concatenate([p.velocity, r.velocity], axis=1)),
        radius=_f64(np.concatenate([p.radius, r.radius], axis=1)),
        # Pedestrians are all assumed to reciprocate (RVO2's 1/2); robots take ``robot_share``.
        share=np.concatenate([np.full(p.valid.shape, 0.5), np.full(r.valid.shape, robot_share)], axis=1),
    )


@hookimpl
def pedsimkit_behaviors() -> Sequence[type[Behavior]]:
    return [Orca]
