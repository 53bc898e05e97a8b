"""The ``laser`` sensor: a planar laser that sees walls, obstacles, other robots and pedestrians' legs.

Beams are cast analytically (exact intersections, no raster) by one numba kernel over every
(robot, beam) of the batch; see :mod:`pedsimkit.sensors._raycast`. Pedestrians appear as two legs
that swing with a walking gait (:func:`leg_centers`, the model of Guldenring et al. that the paper
follows; constants in :class:`~pedsimkit.sensors._params.LegParams` and docs/sensors.md). Only the
pedestrians some beam can reach are cast against: the world's neighbour index finds them within the
cast range (plus a leg's reach) of each sensor, so a scan costs what the crowd near the robots costs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel

from pedsimkit.core.behavior import StepContext
from pedsimkit.core.sensor import Sensor, SensorSpec
from pedsimkit.core.state import PedestrianState, WorldState
from pedsimkit.sensors._params import LaserParams, LegParams, validate_params
from pedsimkit.sensors._raycast import beam_points, cast_rays

__all__ = ["Laser", "LaserScanner", "leg_centers"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def leg_centers(pedestrians: PedestrianState, legs: LegParams) -> FloatArray:
    """Where each pedestrian's two legs stand.

    The walking direction is the velocity's when the pedestrian moves faster than
    ``legs.standing_speed``, else the direction to its goal (+x at the goal). The legs stand
    ``legs.spacing`` apart across it, and swing along it by
    ``min(gait_gain * speed, max_swing) * sin(gait_phase)``: the left leg forward by that amount,
    the right leg back, so a standing pedestrian has its legs side by side.

    Args:
        pedestrians: the batch's pedestrians (position, velocity, goal, gait_phase are read).
        legs: the leg model.

    Returns:
        (E, N, 2, 2) float64, m, world frame: ``[..., 0, :]`` the left leg, ``[..., 1, :]`` the right
        leg (left/right of the walking direction). Padding slots hold the slot's position.
    """
    return _leg_centers(pedestrians.position, pedestrians.velocity, pedestrians.goal, pedestrians.gait_phase, legs)


def _leg_centers(
    position: FloatArray, velocity: FloatArray, goal: FloatArray, gait_phase: FloatArray, legs: LegParams
) -> FloatArray:
    """:func:`leg_centers` of pedestrians given by their arrays (..., 2) m, m/s, m and (...) rad."""
    speed = np.linalg.norm(velocity, axis=-1)
    to_goal = goal - position
    goal_dist = np.linalg.norm(to_goal, axis=-1)
    facing_goal = np.where(
        (goal_dist > 1e-9)[..., None], to_goal / np.maximum(goal_dist, 1e-9)[..., None], np.array([1.0, 0.0])
    )
    moving = speed > legs.standing_speed
    forward = np.where(moving[..., None], velocity / np.maximum(speed, 1e-12)[..., None], facing_goal)
    left = np.stack([-forward[..., 1], forward[..., 0]], axis=-1)
    swing = np.minimum(legs.gait_gain * speed, legs.max_swing) * np.sin(gait_phase)
    offset = 0.5 * legs.spacing * left + swing[..., None] * forward  # (E, N, 2), left leg from the centre
    centres = position[..., None, :] + np.stack([offset, -offset], axis=-2)
    return np.asarray(centres, dtype=np.float64)


class LaserScanner:
    """The ray-casting machinery of a :class:`LaserParams` laser, shared by ``laser`` and ``sensor-map``.

    Attributes:
        params: the validated laser parameters.
        beam_angles: (B,) float64, rad, sensor frame; beam ``i`` points at ``beam_angles[i]``
            counter-clockwise from the sensor heading. Beam 0 is the rightmost (``-fov/2``); a
            360-degree scan has ``B`` beams ``2 pi / B`` apart starting straight behind, a narrower one
            ``fov / (B - 1)`` apart with both edges included (one beam: straight ahead).
        beam_directions_robot: (B, 2) float64, robot frame; unit direction of every beam.
    """

    def __init__(self, params: LaserParams) -> None:
        self.params = params
        fov = np.deg2rad(params.fov_deg)
        b = params.beams
        self._full_circle = params.fov_deg >= 360.0
        if b == 1:
            self._increment = 2.0 * np.pi  # any positive value: the only beam sits at angle 0
            start = 0.0
        else:
            self._increment = fov / b if self._full_circle else fov / (b - 1)
            start = -0.5 * fov
        self._start = start
        steps: FloatArray = np.arange(b, dtype=np.float64) * self._increment if b > 1 else np.zeros(1)
        self.beam_angles: FloatArray = np.asarray(start + steps, dtype=np.float64)
        self._dirs_beam0 = np.stack([np.cos(steps), np.sin(steps)], axis=-1)
        mount_yaw = np.deg2rad(params.mount[2])
        robot_angles = self.beam_angles + mount_yaw
        self.beam_directions_robot: FloatArray = np.stack([np.cos(robot_angles), np.sin(robot_angles)], axis=-1)
        self._mount_xy = np.asarray(params.mount[:2], dtype=np.float64)
        self._mount_yaw = mount_yaw
        self.last_origins: FloatArray = np.zeros((0, 0, 2))
        self.last_ranges: FloatArray = np.zeros((0, 0, b))
        self.last_cast_range: float = self.max_range
        self._legs_of: PedestrianState | None = None  # copies of the last scan's pedestrians (legs mode)
        self._no_legs: FloatArray = np.zeros((0, 0, 2, 2))
        self._last_heading: FloatArray = np.zeros((0, 0))

    @property
    def max_range(self) -> float:
        """m."""
        return float(self.params.max_range)

    @property
    def last_legs(self) -> FloatArray:
        """(E, N, 2, 2) float64, m, world frame: every pedestrian's legs at the last scan
        (:func:`leg_centers`; zeros unless ``pedestrians`` is ``"legs"``)."""
        if self._legs_of is None:
            return self._no_legs
        return leg_centers(self._legs_of, self.params.legs)

    def _pedestrians_in_reach(self, world: WorldState, origins: FloatArray, cast_range: float) -> IntArray:
        """(E, M) int64: per environment, the valid pedestrians (ascending, -1 pads) whose body or
        legs some present robot's beams can reach, from the neighbour index; the others cannot
        change a range (the kernel would skip them after a distance test)."""
        p, r = world.pedestrians, world.robots
        legs = self.params.legs
        if self.params.pedestrians == "legs":
            # A leg stands within sqrt((spacing / 2)² + swing²) <= spacing / 2 + max_swing of the centre.
            extra = legs.radius + 0.5 * legs.spacing + legs.max_swing
        else:
            extra = float(p.radius[p.valid].max()) if p.valid.any() else 0.0
        near = world.neighbor_index().within_each(origins, cast_range + extra + 1e-6, r.present, p.valid)
        num_envs, count = p.valid.shape
        seen = np.zeros((num_envs, count), bool)
        hit = near >= 0
        seen[np.nonzero(hit)[0], near[hit]] = True
        env, slot = np.nonzero(seen)  # by environment, then slot
        counts = np.count_nonzero(seen, axis=1)
        out = np.full((num_envs, int(counts.max(initial=0))), -1, np.int64)
        out[env, np.arange(len(slot)) - np.repeat(np.cumsum(counts) - counts, counts)] = slot
        return out

    def _circles(
        self, world: WorldState, origins: FloatArray, cast_range: float
    ) -> tuple[FloatArray, NDArray[np.bool_], NDArray[np.int64]]:
        """Every disc a beam may hit: obstacle circles, legs (or bodies) in reach, other robots."""
        o, p, r = world.obstacles, world.pedestrians, world.robots
        e = p.valid.shape[0]
        parts = [o.circles]
        valid = [o.circle_valid]
        owner: list[NDArray[np.int64]] = [np.full(o.circle_valid.shape, -1, np.int64)]
        mode = self.params.pedestrians
        self._legs_of = None
        self._no_legs = np.zeros((*p.valid.shape, 2, 2))
        if mode in ("legs", "disc"):
            slots = self._pedestrians_in_reach(world, origins, cast_range)
            take, near = np.maximum(slots, 0), slots >= 0
            e_idx = np.arange(e)[:, None]
            m = take.shape[1]
            if mode == "legs":
                self._legs_of = dataclasses.replace(
                    p,
                    position=p.position.copy(),
                    velocity=p.velocity.copy(),
                    goal=p.goal.copy(),
                    gait_phase=p.gait_phase.copy(),
                )
                legs = _leg_centers(
                    p.position[e_idx, take],
                    p.velocity[e_idx, take],
                    p.goal[e_idx, take],
                    p.gait_phase[e_idx, take],
                    self.params.legs,
                )
                radius = np.full((e, 2 * m, 1), self.params.legs.radius)
                parts.append(np.concatenate([legs.reshape(e, 2 * m, 2), radius], axis=-1))
                valid.append(np.repeat(near, 2, axis=1))
                owner.append(np.full((e, 2 * m), -1, np.int64))
            else:
                parts.append(np.concatenate([p.position[e_idx, take], p.radius[e_idx, take][..., None]], axis=-1))
                valid.append(near)
                owner.append(np.full((e, m), -1, np.int64))
        if self.params.see_robots:
            n_robots = r.valid.shape[1]
            parts.append(np.concatenate([r.position, r.radius[..., None]], axis=-1))
            valid.append(r.present)
            # A robot's own body is invisible to its own sensor: owner = its flat sensor index.
            owner.append(np.arange(e * n_robots, dtype=np.int64).reshape(e, n_robots))
        return (
            np.ascontiguousarray(np.concatenate(parts, axis=1), dtype=np.float64),
            np.ascontiguousarray(np.concatenate(valid, axis=1)),
            np.ascontiguousarray(np.concatenate(owner, axis=1)),
        )

    def scan(self, world: WorldState, ctx: StepContext, reach: float | None = None) -> FloatArray:
        """Cast every beam of every robot.

        Args:
            world: the state to scan.
            ctx: per-environment generators (read only when ``noise_std`` > 0).
            reach: m; cast no farther than this (beams read ``min(reach, max_range)`` when nothing
                is nearer). ``sensor-map`` passes the distance to its farthest cell, which leaves
                its map unchanged and skips walls it could never draw.

        Returns:
            (E, R, B) float64, m, ranges clipped to [min_range, max_range]; ``max_range`` for beams
            with no return and for padding or parked robots. A buffer of the scanner, overwritten
            by the next scan (copy it to keep it). With ``noise_std`` > 0, gaussian noise
            from ``ctx.rngs[e]`` is added to the returns of environment ``e`` (one draw of
            (valid robots, B) per environment and call, whatever the batch).
        """
        r = world.robots
        e, n_robots = r.valid.shape
        params = self.params
        cast_range = float(params.max_range) if reach is None else min(float(params.max_range), float(reach))
        c, s = np.cos(r.heading), np.sin(r.heading)
        mx, my = self._mount_xy
        origins = r.position + np.stack([c * mx - s * my, s * mx + c * my], axis=-1)  # (E, R, 2)
        angle0 = r.heading + self._mount_yaw + self._start
        start, end, seg_valid = world.obstacles.segments()
        segments = np.ascontiguousarray(np.concatenate([start, end], axis=-1), dtype=np.float64)
        circles, circ_valid, circ_owner = self._circles(world, origins, cast_range)
        present = r.present
        ranges = self._buffer("_ranges_buf", (e * n_robots, params.beams))
        cast_rays(
            np.ascontiguousarray(origins.reshape(-1, 2)),
            np.ascontiguousarray(angle0.reshape(-1), dtype=np.float64),
            np.repeat(np.arange(e, dtype=np.int64), n_robots),
            np.ascontiguousarray(present.reshape(-1)),
            segments,
            np.ascontiguousarray(seg_valid),
            circles,
            circ_valid,
            circ_owner,
            self._dirs_beam0,
            float(self._increment),
            cast_range,
            ranges,
        )
        ranges = ranges.reshape(e, n_robots, -1)
        if params.noise_std > 0.0:
            self._add_noise(ranges, world, ctx, cast_range)
        np.clip(ranges, params.min_range, cast_range, out=ranges)
        self.last_origins = origins
        self._last_heading = r.heading.copy()
        self.last_ranges = ranges
        self.last_cast_range = cast_range  # a beam reading this returned nothing (see `reach`)
        return ranges

    def _add_noise(self, ranges: FloatArray, world: WorldState, ctx: StepContext, cast_range: float) -> None:
        """Gaussian noise on returns (not on no-return beams) of present robots, drawn per environment."""
        r = world.robots
        returned = (ranges < cast_range) & r.present[..., None]
        for e in range(ranges.shape[0]):  # one generator per environment: a batch equals one env at a time
            slots = np.flatnonzero(r.valid[e])
            if slots.size == 0:
                continue
            noise = ctx.rngs[e].standard_normal((slots.size, ranges.shape[2])) * self.params.noise_std
            ranges[e, slots] += np.where(returned[e, slots], noise, 0.0)

    def end_points(self) -> FloatArray:
        """(E, R, B, 2) float64, m, world frame: where the beams of the last scan ended."""
        if self.last_ranges.size == 0:
            return np.zeros((*self.last_ranges.shape, 2))
        # World angle of every beam = robot heading + mount yaw + beam angle.
        angles = self._last_heading[..., None] + self._mount_yaw + self.beam_angles
        dirs = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
        return np.asarray(self.last_origins[..., None, :] + self.last_ranges[..., None] * dirs, dtype=np.float64)

    def points_robot_frame(self, ranges: FloatArray) -> FloatArray:
        """(E, R, B, 2) float64, m, robot frame: beam end points for ranges (E, R, B).

        The result is a buffer of the scanner, overwritten by the next call.
        """
        e, n_robots, b = ranges.shape
        flat = np.ascontiguousarray(ranges.reshape(e * n_robots, b))
        out = self._buffer("_points_buf", (e * n_robots, b, 2))
        beam_points(flat, self.beam_directions_robot, self._mount_xy, out)
        return out.reshape(e, n_robots, b, 2)

    def _buffer(self, name: str, shape: tuple[int, ...]) -> FloatArray:
        """A float64 work array kept between calls: big arrays allocated afresh every step cost
        more in page faults than the kernels that fill them."""
        buf: FloatArray | None = getattr(self, name, None)
        if buf is None or buf.shape != shape:
            buf = np.empty(shape)
            setattr(self, name, buf)
        return buf


class Laser(Sensor[LaserParams]):
    """A 2-D laser scanner: one range per beam, in metres."""

    name = "laser"
    description = "planar laser scanner (180 deg, 960 beams, 10 m) seeing walls, obstacles, robots and walking legs"

    def __init__(self, params: Mapping[str, Any] | BaseModel | None = None) -> None:
        self.params = validate_params(LaserParams, params, self.name)
        self.scanner = LaserScanner(self.params)

    def spec(self) -> SensorSpec:
        return SensorSpec("laser", (self.params.beams,), float(self.params.min_range), float(self.params.max_range))

    def observe(self, world: WorldState, ctx: StepContext) -> NDArray[np.float32]:
        """(E, R, B) float32, m: ranges of every beam (beam 0 the rightmost, see :class:`LaserScanner`)."""
        return self.scanner.scan(world, ctx).astype(np.float32)

    def debug_info(self) -> dict[str, NDArray[np.float64]]:
        """``"end_points"`` (E, R, B, 2) and ``"legs"`` (E, N, 2, 2), m, world frame."""
        return {"end_points": self.scanner.end_points(), "legs": self.scanner.last_legs}
