"""The ``ped-map`` sensor: the paper's three-channel pedestrian map (occupancy, velocity x, velocity y).

By default it reads ground truth: every valid pedestrian's position and velocity, expressed in each
robot's frame. Velocities are the pedestrians' absolute (world-frame) velocities rotated into the
robot frame; ``velocity: relative`` subtracts the robot's own velocity first. Other robots are
not pedestrians and appear here only with ``robots: true`` (not the paper's map: by default the
laser shows them in the sensor map, without a velocity).

An optional tracker model (:class:`~pedsimkit.sensors._params.TrackerParams`, all off by default)
stands between ground truth and the map: gaussian noise on positions and velocities, tracks
dropped at random, and a limited field of view and range.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from pedsimkit.core.behavior import StepContext
from pedsimkit.core.params import PluginParams
from pedsimkit.core.sensor import Sensor, SensorSpec
from pedsimkit.core.state import WorldState
from pedsimkit.sensors._params import MapParams, TrackerParams, validate_params
from pedsimkit.sensors.maps import (
    DEFAULT_VELOCITY_SCALE,
    rasterize_pedestrian_map,
    rotate_to_robot_frame,
    to_robot_frame,
)

__all__ = ["DEFAULT_RELATIVE_VELOCITY_SCALE", "PedestrianMap", "PedestrianMapParams"]

DEFAULT_RELATIVE_VELOCITY_SCALE = DEFAULT_VELOCITY_SCALE + 0.6
"""m/s: relative velocities are divided by max pedestrian speed + max robot speed (0.5 + 0.6, paper)."""


class PedestrianMapParams(PluginParams):
    """Parameters of ``ped-map``."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    map: MapParams = Field(default_factory=MapParams, description="grid geometry")
    disc_radius: float | None = Field(None, gt=0.0, description="disc radius, m; None: each pedestrian's body radius")
    velocity: Literal["absolute", "relative"] = Field(
        "absolute",
        description="pedestrian velocity, or pedestrian minus robot velocity, both in the robot frame",
    )
    velocity_scale: float | None = Field(
        None, gt=0.0, description="m/s mapped to 1; None: 0.5 (absolute) or 1.1 (relative)"
    )
    tracker: TrackerParams = Field(default_factory=TrackerParams, description="imperfect tracking (off by default)")
    robots: bool = Field(
        False,
        description="also draw the other robots (occupancy and velocity, ground truth); "
        "a departure from the paper, whose map shows people only",
    )


class PedestrianMap(Sensor[PedestrianMapParams]):
    """Pedestrian map (3, H, W): occupancy discs, then robot-frame velocity x and y scaled to [-1, 1]."""

    name = "ped-map"
    description = "egocentric 3x48x48 pedestrian map: occupancy and robot-frame velocity (paper: pedestrian map)"

    def __init__(self, params: Mapping[str, Any] | BaseModel | None = None) -> None:
        self.params = validate_params(PedestrianMapParams, params, self.name)
        self.geometry = self.params.map.geometry()
        scale = self.params.velocity_scale
        if scale is None:
            scale = DEFAULT_VELOCITY_SCALE if self.params.velocity == "absolute" else DEFAULT_RELATIVE_VELOCITY_SCALE
        self.velocity_scale = float(scale)
        self._last_tracks: NDArray[np.float64] | _GroundTruth = np.zeros((0, 0, 0, 2))
        self._last_seen: NDArray[np.bool_] = np.zeros((0, 0, 0), bool)

    def spec(self) -> SensorSpec:
        size = self.geometry.size
        return SensorSpec("ped_map", (3, size, size), -1.0, 1.0)

    def observe(self, world: WorldState, ctx: StepContext) -> NDArray[np.float32]:
        """(E, R, 3, H, W) float32; zeros for padding and parked robots."""
        p, r = world.pedestrians, world.robots
        e, n_robots = r.valid.shape
        if self.params.tracker.enabled:
            # The tracker draws noise for every (robot, pedestrian) pair in a fixed order: all of them.
            slots = np.broadcast_to(np.arange(p.valid.shape[1]), (e, n_robots, p.valid.shape[1]))
            seen = p.valid[:, None, :] & r.present[:, :, None]
        else:
            # Only the pedestrians that can touch the map, from the neighbour index, in slot order
            # (the painter breaks ties by order): the map is the one every pedestrian would give.
            slots = world.neighbor_index().within_each(r.position, self._reach(world), r.present, p.valid)
            seen = slots >= 0
        take = np.maximum(slots, 0)
        e_idx = np.arange(e)[:, None, None]
        n = take.shape[2]
        positions = to_robot_frame(p.position[e_idx, take], r.position, r.heading)  # (E, R, M, 2)
        world_velocity = p.velocity[e_idx, take]
        if self.params.velocity == "relative":
            world_velocity = world_velocity - r.velocity[:, :, None, :]
        velocities = rotate_to_robot_frame(world_velocity, r.heading)
        if self.params.tracker.enabled:
            seen = self._track(positions, velocities, seen, world, ctx)
            self._last_tracks, self._last_seen = positions, seen
        else:
            self._last_tracks, self._last_seen = _GroundTruth.of(world), np.zeros((0, 0, 0), bool)
        radius: float | NDArray[np.float64] = (
            self.params.disc_radius
            if self.params.disc_radius is not None
            else p.radius[e_idx, take].reshape(e * n_robots, n)
        )
        if self.params.robots:
            positions, velocities, seen, radius = self._with_other_robots(world, positions, velocities, seen, radius)
            n = positions.shape[2]
        maps = rasterize_pedestrian_map(
            positions.reshape(e * n_robots, n, 2),
            velocities.reshape(e * n_robots, n, 2),
            seen.reshape(e * n_robots, n),
            self.geometry,
            radius,
            self.velocity_scale,
        )
        return maps.reshape(e, n_robots, *maps.shape[1:])

    def _with_other_robots(
        self,
        world: WorldState,
        positions: NDArray[np.float64],
        velocities: NDArray[np.float64],
        seen: NDArray[np.bool_],
        radius: float | NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], float | NDArray[np.float64]]:
        """The (E, R, M, ...) pedestrian tracks with every other present robot appended (E, R, M + R, ...).

        Robots come after the pedestrians, so where discs overlap at equal distance a pedestrian's
        velocity wins; a robot never sees itself. ``radius`` (a scalar or (E * R, M)) grows likewise,
        with each robot's body radius unless ``disc_radius`` is set.
        """
        r = world.robots
        e, n_robots = r.valid.shape
        others = np.broadcast_to(r.position[:, None, :, :], (e, n_robots, n_robots, 2))
        other_velocity = np.broadcast_to(r.velocity[:, None, :, :], others.shape)
        if self.params.velocity == "relative":
            other_velocity = other_velocity - r.velocity[:, :, None, :]
        other_seen = r.present[:, None, :] & r.present[:, :, None] & ~np.eye(n_robots, dtype=bool)[None]
        positions = np.concatenate([positions, to_robot_frame(others, r.position, r.heading)], axis=2)
        velocities = np.concatenate([velocities, rotate_to_robot_frame(other_velocity, r.heading)], axis=2)
        seen = np.concatenate([seen, other_seen], axis=2)
        if not isinstance(radius, float):
            other_radius = np.broadcast_to(r.radius[:, None, :], other_seen.shape).reshape(e * n_robots, n_robots)
            radius = np.concatenate([radius, other_radius], axis=1)
        return positions, velocities, seen, radius

    def _reach(self, world: WorldState) -> float:
        """m from the robot beyond which no disc reaches the map (nor the painter's one-cell margin)."""
        g = self.geometry
        p = world.pedestrians
        largest = self.params.disc_radius
        if largest is None:
            largest = float(p.radius[p.valid].max()) if p.valid.any() else 0.0
        margin = 0.5 * g.extent + largest + g.resolution
        return float(np.hypot(abs(g.center[0]) + margin, abs(g.center[1]) + margin)) + 1e-6

    def _track(
        self,
        positions: NDArray[np.float64],
        velocities: NDArray[np.float64],
        seen: NDArray[np.bool_],
        world: WorldState,
        ctx: StepContext,
    ) -> NDArray[np.bool_]:
        """Apply the tracker model in place to (E, R, N, 2) tracks; return which tracks remain (E, R, N).

        Field of view and range are judged on the true position; noise is drawn for every (valid
        robot, valid pedestrian) pair of environment ``e`` from ``ctx.rngs[e]`` in a fixed order
        (position noise, velocity noise, drop draws), whether or not the pair is in view.
        """
        t = self.params.tracker
        dist = np.linalg.norm(positions, axis=-1)
        if t.max_range is not None:
            seen = seen & (dist <= t.max_range)
        if t.fov_deg < 360.0:
            bearing = np.abs(np.arctan2(positions[..., 1], positions[..., 0]))
            seen = seen & (bearing <= 0.5 * np.deg2rad(t.fov_deg))
        p, r = world.pedestrians, world.robots
        for e in range(seen.shape[0]):  # one generator per environment: a batch equals one env at a time
            robots = np.flatnonzero(r.valid[e])
            peds = np.flatnonzero(p.valid[e])
            if robots.size == 0 or peds.size == 0:
                continue
            rng = ctx.rngs[e]
            pairs = np.ix_(robots, peds)
            if t.position_noise_std > 0.0:
                positions[e][pairs] += rng.standard_normal((robots.size, peds.size, 2)) * t.position_noise_std
            if t.velocity_noise_std > 0.0:
                velocities[e][pairs] += rng.standard_normal((robots.size, peds.size, 2)) * t.velocity_noise_std
            if t.drop_probability > 0.0:
                dropped = rng.random((robots.size, peds.size)) < t.drop_probability
                seen[e][pairs] &= ~dropped
        return seen

    def debug_info(self) -> dict[str, NDArray[np.float64]]:
        """``"tracks"`` (E, R, N, 2) m, robot frame, of the last call (NaN where not in the map)."""
        if isinstance(self._last_tracks, _GroundTruth):
            positions, seen = self._last_tracks.tracks()
        else:
            positions, seen = self._last_tracks, self._last_seen
        tracks = np.where(seen[..., None], positions, np.nan)
        return {"tracks": np.asarray(tracks, dtype=np.float64)}


@dataclass(frozen=True)
class _GroundTruth:
    """What the ground-truth tracks of one call are made of (copies), computed only when asked for."""

    position: NDArray[np.float64]
    valid: NDArray[np.bool_]
    robot_position: NDArray[np.float64]
    robot_heading: NDArray[np.float64]
    present: NDArray[np.bool_]

    @classmethod
    def of(cls, world: WorldState) -> _GroundTruth:
        p, r = world.pedestrians, world.robots
        return cls(p.position.copy(), p.valid.copy(), r.position.copy(), r.heading.copy(), r.present.copy())

    def tracks(self) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """(E, R, N, 2) m, robot frame, and (E, R, N) bool: every valid pedestrian seen by every robot present."""
        positions = to_robot_frame(self.position[:, None], self.robot_position, self.robot_heading)
        return positions, self.valid[:, None, :] & self.present[:, :, None]
