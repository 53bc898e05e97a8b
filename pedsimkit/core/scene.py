"""One environment's scene: obstacles, pedestrians and robots as plain Python objects.

A :class:`Scene` is what a scenario generator or a scenario file produces; the world packs a list
of scenes into batched arrays. :meth:`Scene.validate` checks geometry and names every offending
field, so a bad scene never reaches the world.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.geometry import (
    EPSILON,
    is_convex_polygon,
    point_segment_distance,
    polygon_signed_area,
)
from pedsimkit.core.neighbors import NeighborIndex
from pedsimkit.core.state import GoalMode
from pedsimkit.errors import ScenarioError

__all__ = [
    "DEFAULT_PEDESTRIAN_MAX_SPEED",
    "DEFAULT_PEDESTRIAN_RADIUS",
    "DEFAULT_ROBOT_RADIUS",
    "PedestrianSpec",
    "RobotSpec",
    "Scene",
]

DEFAULT_PEDESTRIAN_RADIUS = 0.3
"""Body disc of a pedestrian, m: the pedestrian-map disc radius and CrowdNav's human radius."""
DEFAULT_PEDESTRIAN_MAX_SPEED = 0.5
"""Paper, Table I: maximum pedestrian speed, m/s."""
DEFAULT_ROBOT_RADIUS = 0.17
"""Paper, Table I: robot radius, m."""


@dataclass
class PedestrianSpec:
    """A pedestrian at the start of a scene (m, m/s, world frame)."""

    position: tuple[float, float]
    goal: tuple[float, float]
    behavior: str
    radius: float = DEFAULT_PEDESTRIAN_RADIUS
    max_speed: float = DEFAULT_PEDESTRIAN_MAX_SPEED
    velocity: tuple[float, float] = (0.0, 0.0)
    on_goal: GoalMode = GoalMode.STOP
    appear_time: float = 0.0
    """s: enters the scene then (recorded tracks); before that it is not seen and does not move."""
    leave_time: float = float("inf")
    """s: leaves the scene then."""


@dataclass
class RobotSpec:
    """A robot at the start of a scene (m, rad, world frame).

    ``goal_heading`` is the target orientation alpha; None means the direction from start to goal.
    """

    position: tuple[float, float]
    goal: tuple[float, float]
    heading: float = 0.0
    radius: float = DEFAULT_ROBOT_RADIUS
    goal_heading: float | None = None

    @property
    def resolved_goal_heading(self) -> float:
        """alpha in rad: ``goal_heading``, or the start-to-goal direction."""
        if self.goal_heading is not None:
            return float(self.goal_heading)
        dx, dy = self.goal[0] - self.position[0], self.goal[1] - self.position[1]
        return float(np.arctan2(dy, dx))


@dataclass
class Scene:
    """One environment.

    Attributes:
        pedestrians: in id order.
        robots: in id order.
        polygons: convex obstacles, each (K, 2) m, any orientation (stored counter-clockwise).
        circles: circular obstacles (x, y, radius), m.
        bounds: (x_min, y_min, x_max, y_max) of a walled room, m, or None for open space.
        goal_region: (x_min, y_min, x_max, y_max) where ``NEW_GOAL`` pedestrians draw new goals
            and respawned robots draw starts and goals; None: the bounds, else a 10 m square.
        min_goal_distance: minimum distance of a newly drawn goal from the current position, m.
        behavior_params: parameters per strategy name, e.g. ``{"orca": {"time_horizon": 5.0}}``.
        start_circle: (x, y, radius) m when the scene's agents start on a circle and aim at its
            opposite point; respawned robots then do the same. None: starts anywhere in the region.
        name: the scenario that produced it (for reports).
    """

    pedestrians: list[PedestrianSpec] = field(default_factory=list)
    robots: list[RobotSpec] = field(default_factory=list)
    polygons: list[NDArray[np.float64]] = field(default_factory=list)
    circles: list[tuple[float, float, float]] = field(default_factory=list)
    bounds: tuple[float, float, float, float] | None = None
    goal_region: tuple[float, float, float, float] | None = None
    min_goal_distance: float = 3.0
    behavior_params: dict[str, dict[str, Any]] = field(default_factory=dict)
    start_circle: tuple[float, float, float] | None = None
    name: str = "scene"
    _validated: bytes | None = field(default=None, init=False, repr=False, compare=False)

    def region(self) -> tuple[float, float, float, float]:
        """The region for new goals and respawns (see ``goal_region``)."""
        if self.goal_region is not None:
            return self.goal_region
        if self.bounds is not None:
            return self.bounds
        return (-5.0, -5.0, 5.0, 5.0)

    # --- validation ---------------------------------------------------------------------------

    def validate(self, source: str = "scene") -> None:
        """Check the scene; raise :class:`ScenarioError` naming ``source`` and the field.

        Checks: polygons have >= 3 distinct vertices, non-zero area and are convex (they are
        re-ordered counter-clockwise); circles have positive radius; radii and speeds are positive
        and finite; no start lies inside an obstacle or outside the bounds; no two starts overlap.
        """
        for i, poly in enumerate(self.polygons):
            self.polygons[i] = _checked_polygon(poly, f"{source}: obstacles[{i}]")
        for i, (x, y, r) in enumerate(self.circles):
            _check_point((x, y), f"{source}: circles[{i}].center")
            if not (np.isfinite(r) and 0 < r < MAX_COORDINATE):
                raise ScenarioError(f"{source}: circles[{i}]: radius must be positive, got {r}")
        if self.bounds is not None:
            x0, y0, x1, y1 = self.bounds
            _check_point((x0, y0), f"{source}: bounds")
            _check_point((x1, y1), f"{source}: bounds")
            if not (x1 > x0 and y1 > y0):
                raise ScenarioError(f"{source}: bounds: need x_min < x_max and y_min < y_max, got {self.bounds}")
        # The pedestrians' checks run on arrays; the first offender is then checked alone, so the
        # message is the one a loop over them would give.
        table = _pedestrian_table(self.pedestrians)
        key = _fingerprint(self, table)
        if key is not None and key == self._validated:
            return  # checked before and unchanged since (a world validates the scenes it is given)
        if table is None:
            for i, ped in enumerate(self.pedestrians):
                _check_pedestrian(ped, f"{source}: pedestrians[{i}]")
            raise ScenarioError(f"{source}: pedestrians: every field must be a number or an [x, y] pair")
        first_bad = _first_bad_pedestrian(table, len(self.pedestrians))
        if first_bad is not None:
            _check_pedestrian(self.pedestrians[first_bad], f"{source}: pedestrians[{first_bad}]")
        for i, robot in enumerate(self.robots):
            where = f"{source}: robots[{i}]"
            _check_positive(robot.radius, f"{where}.radius")
            _check_point(robot.position, f"{where}.position")
            _check_point(robot.goal, f"{where}.goal")
            if not np.isfinite(robot.heading):
                raise ScenarioError(f"{where}.heading: must be finite, got {robot.heading}")
        # Discs at the start: pedestrians present at t = 0 (a later arrival may start where
        # someone stands now), then the robots.
        at_start = np.flatnonzero(table["appear_time"] == 0)
        labels = [f"{source}: pedestrians[{i}].position" for i in at_start]
        labels += [f"{source}: robots[{i}].position" for i in range(len(self.robots))]
        centres = np.concatenate(
            [table["position"][at_start], np.array([r.position for r in self.robots], np.float64).reshape(-1, 2)]
        )
        radii = np.concatenate([table["radius"][at_start], np.array([r.radius for r in self.robots], np.float64)])
        for k in np.flatnonzero(self._may_overlap_obstacles(centres, radii)):
            hit = self.obstacle_overlap(centres[k], float(radii[k]))
            if hit:
                raise ScenarioError(f"{labels[k]}: the start ({centres[k, 0]:.3g}, {centres[k, 1]:.3g}) overlaps {hit}")
        if len(centres) > 1:
            # Start overlaps from the neighbour index: O(N) pairs at a given density, not N²; the
            # first pair in (a, b) order is reported, as a double loop would.
            index = NeighborIndex.build(centres[None], np.ones((1, len(centres)), bool))
            _, first, second = index.pairs_within(2.0 * float(radii.max()))
            for a, b in zip(first.tolist(), second.tolist(), strict=True):
                distance = float(np.linalg.norm(centres[a] - centres[b]))
                if distance - radii[a] - radii[b] < -1e-9:
                    raise ScenarioError(
                        f"{labels[b]}: the start overlaps {labels[a].split(': ', 1)[-1]} "
                        f"(centres {distance:.3f} m apart, radii {radii[a]} + {radii[b]})"
                    )
        self._validated = key

    def _may_overlap_obstacles(self, centres: NDArray[np.float64], radii: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(M,) bool: discs that may overlap an obstacle or cross the bounds (a superset; the exact
        test is :meth:`obstacle_overlap`). Each polygon and circle looks only at the discs inside
        its bounding box, found by bisection on the discs sorted by x."""
        flagged = np.zeros(len(centres), bool)
        if not len(centres):
            return flagged
        reach = float(radii.max()) + 1e-6
        order = np.argsort(centres[:, 0], kind="stable")
        xs = centres[order, 0]
        boxes = [(poly.min(axis=0), poly.max(axis=0)) for poly in self.polygons]
        boxes += [(np.array([x - r, y - r]), np.array([x + r, y + r])) for x, y, r in self.circles]
        for low, high in boxes:
            lo, hi = np.searchsorted(xs, [low[0] - reach, high[0] + reach])
            near = order[lo:hi]
            near = near[(centres[near, 1] > low[1] - reach) & (centres[near, 1] < high[1] + reach)]
            flagged[near] = True
        if self.bounds is not None:
            x0, y0, x1, y1 = self.bounds
            x, y = centres[:, 0], centres[:, 1]
            flagged |= (x - radii < x0) | (x + radii > x1) | (y - radii < y0) | (y + radii > y1)
        return flagged

    def obstacle_overlap(self, centre: NDArray[np.float64], radius: float) -> str:
        """Name of the obstacle a disc overlaps (``"obstacles[2]"``, ``"circles[0]"``, ``"the bounds"``), or ``""``."""
        for i, poly in enumerate(self.polygons):
            if _disc_overlaps_polygon(centre, radius, poly):
                return f"obstacles[{i}]"
        for i, (x, y, r) in enumerate(self.circles):
            if np.hypot(centre[0] - x, centre[1] - y) < r + radius:
                return f"circles[{i}]"
        if self.bounds is not None:
            x0, y0, x1, y1 = self.bounds
            if centre[0] - radius < x0 or centre[0] + radius > x1 or centre[1] - radius < y0 or centre[1] + radius > y1:
                return "the bounds"
        return ""

    def is_free(
        self, centre: NDArray[np.float64], radius: float, others: list[tuple[NDArray[np.float64], float]]
    ) -> bool:
        """True when a disc overlaps no obstacle and none of ``others`` (centre, radius)."""
        if self.obstacle_overlap(centre, radius):
            return False
        return all(np.linalg.norm(centre - c) >= radius + r for c, r in others)


def _check_positive(value: float, where: str) -> None:
    if not (np.isfinite(value) and 0 < value < MAX_COORDINATE):
        raise ScenarioError(f"{where}: must be a positive number, got {value!r}")


MAX_COORDINATE = 1e6
"""m: coordinates beyond this are surely a mistake (and would overflow the geometry)."""


def _check_point(value: tuple[float, float], where: str) -> None:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ScenarioError(f"{where}: must be two finite numbers [x, y], got {value!r}")
    if np.any(np.abs(arr) > MAX_COORDINATE):
        raise ScenarioError(f"{where}: coordinates beyond ±{MAX_COORDINATE:g} m, got {value!r}")


_TABLE_FIELDS = ("radius", "max_speed", "appear_time", "leave_time")


def _pedestrian_table(pedestrians: list[PedestrianSpec]) -> dict[str, NDArray[np.float64]] | None:
    """The pedestrians' numbers as arrays (position, goal, velocity (N, 2); the rest (N,)), or None
    when some entry is not a number or not a pair (its own checks then name it)."""
    try:
        table: dict[str, NDArray[np.float64]] = {
            name: np.array([getattr(p, name) for p in pedestrians], dtype=np.float64).reshape(len(pedestrians), 2)
            for name in ("position", "goal", "velocity")
        }
        for name in _TABLE_FIELDS:
            table[name] = np.array([getattr(p, name) for p in pedestrians], dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        return None
    return table


def _fingerprint(scene: Scene, table: dict[str, NDArray[np.float64]] | None) -> bytes | None:
    """A digest of everything :meth:`Scene.validate` checks (None when the table could not be built)."""
    if table is None:
        return None
    digest = hashlib.blake2b(digest_size=16)
    for name in ("position", "goal", "velocity", *_TABLE_FIELDS):
        digest.update(np.ascontiguousarray(table[name]).tobytes())
    for robot in scene.robots:
        digest.update(repr((robot.position, robot.goal, robot.heading, robot.radius)).encode())
    for poly in scene.polygons:
        digest.update(np.ascontiguousarray(poly, dtype=np.float64).tobytes() + b"|")
    digest.update(repr((scene.circles, scene.bounds, len(scene.robots))).encode())
    return digest.digest()


def _first_bad_pedestrian(table: dict[str, NDArray[np.float64]], count: int) -> int | None:
    """Index of the first pedestrian whose fields fail a check of :func:`_check_pedestrian`, or None."""
    bad = np.zeros(count, bool)
    for name in ("radius", "max_speed"):
        v = table[name]
        bad |= ~(np.isfinite(v) & (v > 0) & (v < MAX_COORDINATE))
    for name in ("position", "goal", "velocity"):
        v = table[name]
        bad |= ~np.all(np.isfinite(v) & (np.abs(v) <= MAX_COORDINATE), axis=1)
    bad |= ~((table["appear_time"] >= 0) & (table["leave_time"] > table["appear_time"]))
    hits = np.flatnonzero(bad)
    return int(hits[0]) if len(hits) else None


def _check_pedestrian(ped: PedestrianSpec, where: str) -> None:
    """The checks of one pedestrian, in order; raises on the first failure."""
    _check_positive(ped.radius, f"{where}.radius")
    _check_positive(ped.max_speed, f"{where}.max_speed")
    _check_point(ped.position, f"{where}.position")
    _check_point(ped.goal, f"{where}.goal")
    _check_point(ped.velocity, f"{where}.velocity")
    if not (ped.appear_time >= 0 and ped.leave_time > ped.appear_time):
        raise ScenarioError(f"{where}: need 0 <= appear_time < leave_time, got {ped.appear_time}, {ped.leave_time}")


def _checked_polygon(poly: NDArray[np.float64] | list[Any], where: str) -> NDArray[np.float64]:
    arr = np.asarray(poly, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ScenarioError(f"{where}: a polygon is a list of [x, y] vertices, got shape {arr.shape}")
    if arr.shape[0] < 3:
        raise ScenarioError(f"{where}: a polygon needs at least 3 vertices, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise ScenarioError(f"{where}: vertices must be finite numbers")
    edges = np.linalg.norm(np.roll(arr, -1, axis=0) - arr, axis=1)
    if np.any(edges < EPSILON):
        raise ScenarioError(f"{where}: degenerate polygon (two consecutive vertices coincide)")
    area = polygon_signed_area(arr)
    if abs(area) < 1e-6:
        raise ScenarioError(f"{where}: degenerate polygon (zero area)")
    if not is_convex_polygon(arr):
        raise ScenarioError(f"{where}: polygon is not convex; split it into convex parts")
    return arr if area > 0 else arr[::-1].copy()


def _disc_overlaps_polygon(centre: NDArray[np.float64], radius: float, poly: NDArray[np.float64]) -> bool:
    """Disc/convex CCW polygon overlap: centre inside, or closer than ``radius`` to an edge."""
    nxt = np.roll(poly, -1, axis=0)
    edges = nxt - poly
    to_centre = centre[None, :] - poly
    inside = np.all(edges[:, 0] * to_centre[:, 1] - edges[:, 1] * to_centre[:, 0] >= 0.0)
    if inside:
        return True
    return bool(np.min(point_segment_distance(centre[None, :], poly, nxt)) < radius)
