"""One environment's scene: obstacles, pedestrians and robots as plain Python objects.

A :class:`Scene` is what a scenario generator or a scenario file produces; the world packs a list
of scenes into batched arrays. :meth:`Scene.validate` checks geometry and names every offending
field, so a bad scene never reaches the world.
"""

from __future__ import annotations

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
        discs: list[tuple[str, NDArray[np.float64], float]] = []
        for i, ped in enumerate(self.pedestrians):
            where = f"{source}: pedestrians[{i}]"
            _check_positive(ped.radius, f"{where}.radius")
            _check_positive(ped.max_speed, f"{where}.max_speed")
            _check_point(ped.position, f"{where}.position")
            _check_point(ped.goal, f"{where}.goal")
            _check_point(ped.velocity, f"{where}.velocity")
            if not (ped.appear_time >= 0 and ped.leave_time > ped.appear_time):
                raise ScenarioError(
                    f"{where}: need 0 <= appear_time < leave_time, got {ped.appear_time}, {ped.leave_time}"
                )
            if ped.appear_time == 0:  # a later arrival may start where someone stands now
                discs.append((f"{where}.position", np.asarray(ped.position, dtype=np.float64), ped.radius))
        for i, robot in enumerate(self.robots):
            where = f"{source}: robots[{i}]"
            _check_positive(robot.radius, f"{where}.radius")
            _check_point(robot.position, f"{where}.position")
            _check_point(robot.goal, f"{where}.goal")
            if not np.isfinite(robot.heading):
                raise ScenarioError(f"{where}.heading: must be finite, got {robot.heading}")
            discs.append((f"{where}.position", np.asarray(robot.position, dtype=np.float64), robot.radius))
        for label, centre, radius in discs:
            hit = self.obstacle_overlap(centre, radius)
            if hit:
                raise ScenarioError(f"{label}: the start ({centre[0]:.3g}, {centre[1]:.3g}) overlaps {hit}")
        for a in range(len(discs)):
            for b in range(a + 1, len(discs)):
                gap = np.linalg.norm(discs[a][1] - discs[b][1]) - discs[a][2] - discs[b][2]
                if gap < -1e-9:
                    raise ScenarioError(
                        f"{discs[b][0]}: the start overlaps {discs[a][0].split(': ', 1)[-1]} "
                        f"(centres {np.linalg.norm(discs[a][1] - discs[b][1]):.3f} m apart, "
                        f"radii {discs[a][2]} + {discs[b][2]})"
                    )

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
