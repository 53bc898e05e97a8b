"""Batched world state: plain numpy arrays over environments and agents.

Letters used in every shape across pedsimkit:

- ``E`` environments of a batch, ``N`` pedestrian slots, ``R`` robot slots,
- ``V`` obstacle polygon vertices (all polygons of an environment concatenated),
- ``C`` obstacle circles.

Environments of one batch may hold different numbers of agents and obstacles: arrays are padded
to the largest count and a ``valid`` mask says which slots are real. Units are metres, seconds and
radians; positions, velocities and headings are in the world frame (x right, y up, heading
counter-clockwise from +x).

The :class:`~pedsimkit.core.world.World` owns one :class:`WorldState` and is the only writer;
behaviour, sensor and policy plug-ins read it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.neighbors import NeighborIndex, PointGrid

__all__ = ["GoalMode", "ObstacleState", "PedestrianState", "RobotState", "WorldState"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


class GoalMode(IntEnum):
    """What a pedestrian does once it is within its goal tolerance."""

    STOP = 0
    """Stay at the goal (velocity held at zero by the behaviours' preferred velocity)."""
    RETURN = 1
    """Swap goal and start and walk back, forever."""
    NEW_GOAL = 2
    """Draw a new goal from the environment's sampling region (at least the scenario's minimum distance away)."""


@dataclass
class PedestrianState:
    """Pedestrians of all environments.

    Attributes:
        position: (E, N, 2) float64, m, world frame.
        velocity: (E, N, 2) float64, m/s, world frame; the velocity applied in the last step.
        goal: (E, N, 2) float64, m, world frame; the current goal.
        start: (E, N, 2) float64, m, world frame; where the pedestrian started (used by ``RETURN``).
        radius: (E, N) float64, m; body disc used for collisions and by the behaviours.
        max_speed: (E, N) float64, m/s.
        valid: (E, N) bool; the pedestrian is in the scene now (False for padding slots, and outside
            the pedestrian's [appear_time, leave_time) window).
        strategy: (E, N) int64; index into :attr:`WorldState.strategy_names`, -1 for padding.
        goal_mode: (E, N) int64; a :class:`GoalMode` per pedestrian.
        gait_phase: (E, N) float64, rad; walking-gait phase, advanced with distance walked
            (the laser's leg model reads it).
        exists: (E, N) bool; the slot holds a pedestrian of the scene (present or not yet / no longer).
        appear_time: (E, N) float64, s; when the pedestrian enters the scene (0 for most).
        leave_time: (E, N) float64, s; when it leaves (inf for most); recorded tracks use both.
    """

    position: FloatArray
    velocity: FloatArray
    goal: FloatArray
    start: FloatArray
    radius: FloatArray
    max_speed: FloatArray
    valid: BoolArray
    strategy: IntArray
    goal_mode: IntArray
    gait_phase: FloatArray
    # Optional for callers that build a state by hand: default to "present for ever" where valid.
    exists: BoolArray = None  # type: ignore[assignment]  # filled in __post_init__
    appear_time: FloatArray = None  # type: ignore[assignment]  # filled in __post_init__
    leave_time: FloatArray = None  # type: ignore[assignment]  # filled in __post_init__

    def __post_init__(self) -> None:
        if self.exists is None:
            self.exists = np.asarray(self.valid, dtype=bool).copy()
        if self.appear_time is None:
            self.appear_time = np.zeros(np.shape(self.valid))
        if self.leave_time is None:
            self.leave_time = np.full(np.shape(self.valid), np.inf)

    @property
    def count(self) -> int:
        """N, the number of pedestrian slots per environment (padding included)."""
        return int(self.position.shape[1])


@dataclass
class RobotState:
    """Robots of all environments.

    Attributes:
        position: (E, R, 2) float64, m, world frame.
        heading: (E, R) float64, rad, world frame.
        velocity: (E, R, 2) float64, m/s, world frame; the velocity applied in the last step.
        linear: (E, R) float64, m/s; the forward speed v applied in the last step (unicycle).
        angular: (E, R) float64, rad/s; the turn rate w applied in the last step (unicycle).
        radius: (E, R) float64, m.
        goal: (E, R, 2) float64, m, world frame.
        goal_heading: (E, R) float64, rad, world frame; the target orientation alpha.
        valid: (E, R) bool; False for padding slots.
        active: (E, R) bool; False once a robot has been parked (it finished and left the scene):
            a parked robot is not seen, not collided with and does not move.
    """

    position: FloatArray
    heading: FloatArray
    velocity: FloatArray
    linear: FloatArray
    angular: FloatArray
    radius: FloatArray
    goal: FloatArray
    goal_heading: FloatArray
    valid: BoolArray
    active: BoolArray

    @classmethod
    def empty(cls, num_envs: int) -> RobotState:
        """No robot slots in ``num_envs`` environments (R = 0)."""
        e = num_envs
        return cls(
            position=np.zeros((e, 0, 2)),
            heading=np.zeros((e, 0)),
            velocity=np.zeros((e, 0, 2)),
            linear=np.zeros((e, 0)),
            angular=np.zeros((e, 0)),
            radius=np.zeros((e, 0)),
            goal=np.zeros((e, 0, 2)),
            goal_heading=np.zeros((e, 0)),
            valid=np.zeros((e, 0), bool),
            active=np.zeros((e, 0), bool),
        )

    @property
    def count(self) -> int:
        """R, the number of robot slots per environment (padding included)."""
        return int(self.position.shape[1])

    @property
    def present(self) -> BoolArray:
        """(E, R) bool: robots that exist and are in the scene (valid and active)."""
        return self.valid & self.active


@dataclass
class ObstacleState:
    """Static obstacles of all environments.

    Polygons are stored the way RVO2 stores them: every polygon's vertices counter-clockwise,
    concatenated, each vertex knowing the next and previous vertex of its own polygon. Edge ``v``
    runs from ``vertices[v]`` to ``vertices[next_index[v]]``, with the obstacle on its left.

    Attributes:
        vertices: (E, V, 2) float64, m, world frame.
        next_index: (E, V) int64; index of the next vertex of the same polygon (self for padding).
        prev_index: (E, V) int64; index of the previous vertex of the same polygon.
        edge_direction: (E, V, 2) float64; unit vector from vertex v to its next vertex.
        is_convex: (E, V) bool; RVO2's convexity flag of the vertex (always True for 2-vertex obstacles).
        polygon_id: (E, V) int64; which polygon of its environment the vertex belongs to (-1 padding).
        vertex_valid: (E, V) bool.
        circles: (E, C, 3) float64; (x, y, radius) in m, world frame.
        circle_valid: (E, C) bool.
        bounds: (E, 4) float64; (x_min, y_min, x_max, y_max) of the walled room, m; NaN where an
            environment has no bounds.
    """

    vertices: FloatArray
    next_index: IntArray
    prev_index: IntArray
    edge_direction: FloatArray
    is_convex: BoolArray
    polygon_id: IntArray
    vertex_valid: BoolArray
    circles: FloatArray
    circle_valid: BoolArray
    bounds: FloatArray

    @property
    def has_bounds(self) -> BoolArray:
        """(E,) bool: environments enclosed by walls."""
        return ~np.isnan(self.bounds[:, 0])

    def segments(self) -> tuple[FloatArray, FloatArray, BoolArray]:
        """All wall segments: polygon edges, then the four room walls.

        Returns:
            (start (E, S, 2), end (E, S, 2), valid (E, S)) with S = V + 4, m, world frame.
        """
        e_idx = np.arange(self.vertices.shape[0])[:, None]
        starts = self.vertices
        ends = self.vertices[e_idx, self.next_index]
        b = np.nan_to_num(self.bounds)
        corners = np.stack([b[:, [0, 1]], b[:, [2, 1]], b[:, [2, 3]], b[:, [0, 3]]], axis=1)  # (E, 4, 2)
        wall_starts = corners
        wall_ends = np.roll(corners, -1, axis=1)
        wall_valid = np.repeat(self.has_bounds[:, None], 4, axis=1)
        return (
            np.concatenate([starts, wall_starts], axis=1),
            np.concatenate([ends, wall_ends], axis=1),
            np.concatenate([self.vertex_valid, wall_valid], axis=1),
        )


@dataclass
class WorldState:
    """Everything a plug-in may read about the batch.

    Attributes:
        pedestrians: see :class:`PedestrianState`.
        robots: see :class:`RobotState`.
        obstacles: see :class:`ObstacleState`.
        dt: the time step, s (one value for the batch).
        time: (E,) float64, s since each environment's last reset.
        step_count: (E,) int64, steps since each environment's last reset.
        strategy_names: pedestrian strategy names; ``pedestrians.strategy`` indexes this list.
    """

    pedestrians: PedestrianState
    robots: RobotState
    obstacles: ObstacleState
    dt: float
    time: FloatArray
    step_count: IntArray
    strategy_names: list[str] = field(default_factory=list)
    _neighbors: NeighborIndex | None = field(default=None, init=False, repr=False, compare=False)

    def neighbor_index(self) -> NeighborIndex:
        """The neighbour index over the pedestrians that exist (or are valid) and, in
        :attr:`~pedsimkit.core.neighbors.NeighborIndex.robots`, the robots present, at their
        current positions.

        Built on the first call after any of these positions or memberships changed (the world
        calls it once at the start of every step, so strategies, robot policies and sensors get it
        without a rebuild), cached otherwise. See :class:`~pedsimkit.core.neighbors.NeighborIndex`
        and docs/plugins.md.
        """
        p, r = self.pedestrians, self.robots
        members = p.exists | p.valid
        present = r.present
        index = self._neighbors
        if index is None or not index.matches(p.position, members):
            index = NeighborIndex.build(p.position, members, robot_position=r.position, robot_members=present)
            self._neighbors = index
        elif not index.robots.matches(r.position, present):  # only robots moved (a respawn): regrid them
            index = dataclasses.replace(index, robots=PointGrid.build(r.position, present))
            self._neighbors = index
        return index

    def view(self, **changes: Any) -> WorldState:
        """A copy with ``changes`` (as ``dataclasses.replace``) that shares this state's neighbour index.

        For plug-ins that look at a variant of the world (other goals, speeds or radii): the view
        serves the step's index instead of building its own; it still rebuilds if the changes move
        anyone or change who is present (the index is checked against both on every use).
        """
        derived = dataclasses.replace(self, **changes)
        derived._neighbors = self.neighbor_index()
        return derived

    @property
    def num_envs(self) -> int:
        """E, the number of environments in the batch."""
        return int(self.time.shape[0])

    def strategy_mask(self, name: str) -> BoolArray:
        """(E, N) bool: valid pedestrians driven by the strategy ``name``."""
        if name not in self.strategy_names:
            return np.zeros(self.pedestrians.valid.shape, dtype=bool)
        index = self.strategy_names.index(name)
        mask: BoolArray = self.pedestrians.valid & (self.pedestrians.strategy == index)
        return mask
