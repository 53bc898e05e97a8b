"""Egocentric grid maps: the one implementation shared by the simulator's sensors and the ROS-bag importer.

Frames and conventions (docs/sensors.md has a picture):

- **Robot frame**: origin at the robot centre, +x forward (the heading), +y to the robot's left, m.
- **Grid**: ``size`` x ``size`` square cells of ``resolution`` m, centred on the robot-frame point
  ``center`` (the robot itself by default, so the default 48 x 0.125 m map covers x, y in [-3, 3] m).
- **Orientation** ``"forward-up"`` (default, the picture a person draws): row 0 is the row farthest
  ahead (largest x), the last row is behind the robot; column 0 is the robot's far left (largest
  y), the last column its far right. Rows grow as x falls, columns grow as y falls.
- **Orientation** ``"ros"``: the ``nav_msgs/OccupancyGrid`` layout in the robot frame: row 0 is the
  far right (smallest y) and rows grow with y; column 0 is the far back (smallest x) and columns
  grow with x.

A point belongs to the cell it lies in (``floor`` of its fractional cell coordinate), so a point on
a cell edge belongs to the cell below/right of it in index order. Arrays are float64 metres unless
stated; maps are float32.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pedsimkit.core.geometry import wrap_angle
from pedsimkit.errors import ConfigError
from pedsimkit.sensors import _raster

__all__ = [
    "DEFAULT_FOOTPRINT_RADIUS",
    "DEFAULT_VELOCITY_SCALE",
    "MapGeometry",
    "goal_in_robot_frame",
    "rasterize_pedestrian_map",
    "rasterize_sensor_map",
    "rotate_to_robot_frame",
    "to_robot_frame",
]

FloatArray = NDArray[np.float64]

DEFAULT_FOOTPRINT_RADIUS = 0.17
"""m: the robot radius of the paper (Table I)."""
DEFAULT_VELOCITY_SCALE = 0.5
"""m/s: velocities in the pedestrian map are divided by this, the paper's max pedestrian speed (Table I)."""


@dataclass(frozen=True)
class MapGeometry:
    """Where an egocentric map lies in the robot frame and how its cells are indexed.

    Attributes:
        size: cells per side (H = W = size).
        resolution: cell side, m.
        center: robot-frame (x, y) of the grid centre, m; (0, 0) puts the robot at the centre,
            (1.5, 0) shows 1.5 m more ahead than behind.
        orientation: ``"forward-up"`` (row 0 farthest ahead, column 0 farthest left) or ``"ros"``
            (row index along +y from the right edge, column index along +x from the back edge).

    Raises:
        ConfigError: a non-positive or non-finite size or resolution, or an unknown orientation.
    """

    size: int = 48
    resolution: float = 0.125
    center: tuple[float, float] = (0.0, 0.0)
    orientation: Literal["forward-up", "ros"] = "forward-up"

    def __post_init__(self) -> None:
        if isinstance(self.size, bool) or not isinstance(self.size, int | np.integer) or self.size < 1:
            raise ConfigError(f"map geometry: size must be a positive integer (got {self.size!r})")
        if not (np.isfinite(self.resolution) and self.resolution > 0.0):
            raise ConfigError(f"map geometry: resolution must be a positive number of metres (got {self.resolution!r})")
        if len(self.center) != 2 or not np.all(np.isfinite(self.center)):
            raise ConfigError(f"map geometry: center must be two finite metres (got {self.center!r})")
        if self.orientation not in ("forward-up", "ros"):
            raise ConfigError(f"map geometry: orientation must be 'forward-up' or 'ros' (got {self.orientation!r})")

    @property
    def extent(self) -> float:
        """Side of the map, m (``size * resolution``)."""
        return self.size * self.resolution

    @property
    def affine(self) -> FloatArray:
        """(2, 3) float64: ``(row_f, col_f) = A[:, :2] @ (x, y) + A[:, 2]`` for robot-frame metres.

        ``floor`` of the fractional coordinates gives the cell; cell centres sit at ``index + 0.5``.
        """
        inv = 1.0 / self.resolution
        half = 0.5 * self.extent
        cx, cy = float(self.center[0]), float(self.center[1])
        if self.orientation == "forward-up":
            return np.array([[-inv, 0.0, (cx + half) * inv], [0.0, -inv, (cy + half) * inv]])
        return np.array([[0.0, inv, (half - cy) * inv], [inv, 0.0, (half - cx) * inv]])

    def cell_of(self, points_robot: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """The cell of each point.

        Args:
            points_robot: (..., 2) m, robot frame.

        Returns:
            (rows, cols), each (...) int64; may lie outside ``[0, size)`` for points off the map.
        """
        pts = np.asarray(points_robot, dtype=np.float64)
        a = self.affine
        rows = np.floor(a[0, 0] * pts[..., 0] + a[0, 1] * pts[..., 1] + a[0, 2]).astype(np.int64)
        cols = np.floor(a[1, 0] * pts[..., 0] + a[1, 1] * pts[..., 1] + a[1, 2]).astype(np.int64)
        return rows, cols

    def cell_centers(self) -> FloatArray:
        """(H, W, 2) float64, m, robot frame: the centre of every cell."""
        a = self.affine
        idx = np.arange(self.size, dtype=np.float64) + 0.5
        grid = np.stack(np.meshgrid(idx, idx, indexing="ij"), axis=-1) - a[:, 2]  # (H, W, 2) of (row, col)
        centres: FloatArray = grid @ np.linalg.inv(a[:, :2]).T
        return centres

    def contains(self, rows: ArrayLike, cols: ArrayLike) -> NDArray[np.bool_]:
        """(...) bool: which (row, col) pairs index a cell of the map."""
        r, c = np.asarray(rows), np.asarray(cols)
        inside: NDArray[np.bool_] = (r >= 0) & (r < self.size) & (c >= 0) & (c < self.size)
        return inside


def _expand_like(array: FloatArray, lead_ndim: int, target_ndim: int) -> FloatArray:
    """Append singleton axes after the first ``lead_ndim`` axes until there are ``target_ndim`` of them."""
    if lead_ndim > target_ndim:
        raise ValueError(f"robot pose has {lead_ndim} leading axes but the points only {target_ndim}")
    shape = array.shape[:lead_ndim] + (1,) * (target_ndim - lead_ndim) + array.shape[lead_ndim:]
    return array.reshape(shape)


def rotate_to_robot_frame(vectors_world: ArrayLike, robot_heading: ArrayLike) -> FloatArray:
    """Express world-frame vectors (velocities, offsets) in the robot frame (rotation by -heading).

    Args:
        vectors_world: (*A, *L, 2) world frame (any unit).
        robot_heading: (*A,) rad, world frame; its axes are the leading axes of ``vectors_world``
            and broadcast over the remaining ones (``L``).

    Returns:
        (*A, *L, 2) float64, robot frame.
    """
    vec = np.asarray(vectors_world, dtype=np.float64)
    heading = np.asarray(robot_heading, dtype=np.float64)
    heading = _expand_like(heading, heading.ndim, vec.ndim - 1)
    c, s = np.cos(heading), np.sin(heading)
    out: FloatArray = np.stack([c * vec[..., 0] + s * vec[..., 1], -s * vec[..., 0] + c * vec[..., 1]], axis=-1)
    return out


def to_robot_frame(points_world: ArrayLike, robot_position: ArrayLike, robot_heading: ArrayLike) -> FloatArray:
    """Express world-frame points in each robot's frame.

    Args:
        points_world: (*A, *L, 2) m, world frame, e.g. (K, P, 2) or (E, R, N, 2).
        robot_position: (*A, 2) m, world frame, e.g. (K, 2) or (E, R, 2).
        robot_heading: (*A,) rad, world frame. Pose axes ``A`` lead, and broadcast over ``L``.

    Returns:
        (*A, *L, 2) float64, m, robot frame (+x forward, +y left).
    """
    pts = np.asarray(points_world, dtype=np.float64)
    pos = np.asarray(robot_position, dtype=np.float64)
    if pos.shape[-1:] != (2,):
        raise ValueError(f"robot_position must end in an axis of 2, got shape {pos.shape}")
    pos = _expand_like(pos, pos.ndim - 1, pts.ndim - 1)
    return rotate_to_robot_frame(pts - pos, robot_heading)


def goal_in_robot_frame(
    robot_position: ArrayLike, robot_heading: ArrayLike, goal_position: ArrayLike, goal_heading: ArrayLike
) -> NDArray[np.float32]:
    """The target pose (x, y, alpha) in the robot frame.

    Args:
        robot_position: (K, 2) m, world frame (any leading axes ``(...)`` work alike).
        robot_heading: (K,) rad, world frame.
        goal_position: (K, 2) m, world frame.
        goal_heading: (K,) rad, world frame; the target orientation.

    Returns:
        (K, 3) float32: x m (ahead), y m (left), alpha = goal heading - robot heading wrapped to
        [-pi, pi) rad.
    """
    rel = rotate_to_robot_frame(
        np.asarray(goal_position, np.float64) - np.asarray(robot_position, np.float64), robot_heading
    )
    alpha = wrap_angle(np.asarray(goal_heading, np.float64) - np.asarray(robot_heading, np.float64))
    return np.concatenate([rel, alpha[..., None]], axis=-1).astype(np.float32)


def _check_batch(
    name: str, array: NDArray[np.generic], ndim: int, last: int | None, lead: tuple[int, ...] | None
) -> None:
    if array.ndim != ndim or (last is not None and array.shape[-1] != last):
        want = "(K, P, 2)" if last == 2 else "(K, P)"
        raise ValueError(f"{name} must have shape {want}, got {array.shape}")
    if lead is not None and array.shape[:2] != lead:
        raise ValueError(f"{name} has leading shape {array.shape[:2]}, expected {lead} like the positions")


def _per_map(value: float | ArrayLike | None, count: int, name: str) -> FloatArray:
    """A scalar or (K,) radius as (K,) float64; None becomes -1 (none)."""
    if value is None:
        return np.full(count, -1.0)
    arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (count,))
    if np.any(~np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return np.ascontiguousarray(arr)


@functools.lru_cache(maxsize=32)
def _dilation_offsets(radius: float, resolution: float) -> NDArray[np.int64]:
    """(M, 2) int64 (d_row, d_col) of the cells whose centres lie within ``radius`` of a cell centre.

    Cached per (radius, resolution): the same few settings come back every step.
    """
    reach = int(np.floor(radius / resolution + 1e-9))
    d = np.arange(-reach, reach + 1)
    dr, dc = np.meshgrid(d, d, indexing="ij")
    keep = (dr * dr + dc * dc) * resolution * resolution <= radius * radius + 1e-12
    offsets = np.stack([dr[keep], dc[keep]], axis=-1).astype(np.int64)
    offsets.flags.writeable = False  # shared by every caller through the cache
    return offsets


def rasterize_sensor_map(
    points: ArrayLike,
    valid: ArrayLike,
    geometry: MapGeometry = MapGeometry(),
    footprint_radius: float | ArrayLike | None = DEFAULT_FOOTPRINT_RADIUS,
    inflation_radius: float = 0.0,
) -> NDArray[np.float32]:
    """Occupancy maps from obstacle points, marked as a costmap marks laser hits, plus the robot.

    Each valid point marks the cell it lies in (and, with ``inflation_radius`` > 0, every cell whose
    centre is within that radius of that cell's centre); points off the map mark nothing. The
    robot's footprint marks the cells whose centres lie within ``footprint_radius`` of the
    robot-frame origin, and always the cell holding the origin.

    Args:
        points: (K, P, 2) float64, m, robot frame; e.g. laser end points. Non-finite points are skipped.
        valid: (K, P) bool; which points are obstacle returns.
        geometry: the map geometry.
        footprint_radius: m, scalar or (K,) per map (a negative entry: no footprint on that map);
            None: no footprint.
        inflation_radius: m, >= 0.

    Returns:
        (K, 1, H, W) float32 with values in {0, 1}.
    """
    pts = np.ascontiguousarray(points, dtype=np.float64)
    mask = np.ascontiguousarray(valid, dtype=np.bool_)
    _check_batch("points", pts, 3, 2, None)
    _check_batch("valid", mask, 2, None, pts.shape[:2])
    if not (np.isfinite(inflation_radius) and inflation_radius >= 0.0):
        raise ValueError(f"inflation_radius must be a finite number >= 0, got {inflation_radius!r}")
    k = pts.shape[0]
    out = np.zeros((k, 1, geometry.size, geometry.size), dtype=np.float32)
    affine = geometry.affine
    offsets = _dilation_offsets(float(inflation_radius), float(geometry.resolution))
    _raster.mark_points(pts, mask, affine, offsets, out)
    radius = _per_map(footprint_radius, k, "footprint_radius")
    _raster.mark_footprints(np.where(radius >= 0.0, radius / geometry.resolution, -1.0), affine, out)
    return out


def rasterize_pedestrian_map(
    positions: ArrayLike,
    velocities: ArrayLike,
    valid: ArrayLike,
    geometry: MapGeometry = MapGeometry(),
    disc_radius: float | ArrayLike = 0.3,
    velocity_scale: float = DEFAULT_VELOCITY_SCALE,
) -> NDArray[np.float32]:
    """Three-channel pedestrian maps: occupancy discs and the velocity of the pedestrian in each cell.

    A pedestrian covers the cells whose centres lie within ``disc_radius`` of its position, and
    always the cell holding its position. Where discs overlap, a cell holds the velocity of the
    pedestrian whose position is nearest the cell centre.

    Args:
        positions: (K, P, 2) float64, m, robot frame.
        velocities: (K, P, 2) float64, m/s, robot frame (absolute or relative: the caller decides).
        valid: (K, P) bool; non-finite positions are skipped.
        geometry: the map geometry.
        disc_radius: m, scalar or (K, P) per pedestrian.
        velocity_scale: m/s, > 0; channels 1-2 hold ``clip(v / velocity_scale, -1, 1)``.

    Returns:
        (K, 3, H, W) float32: channel 0 occupancy in {0, 1}; channel 1 the robot-frame x (forward)
        velocity, channel 2 the y (left) velocity, both scaled into [-1, 1]; 0 where no pedestrian.
    """
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    vel = np.ascontiguousarray(velocities, dtype=np.float64)
    mask = np.ascontiguousarray(valid, dtype=np.bool_)
    _check_batch("positions", pos, 3, 2, None)
    _check_batch("velocities", vel, 3, 2, pos.shape[:2])
    _check_batch("valid", mask, 2, None, pos.shape[:2])
    if not (np.isfinite(velocity_scale) and velocity_scale > 0.0):
        raise ValueError(f"velocity_scale must be a positive finite number of m/s, got {velocity_scale!r}")
    radius = np.ascontiguousarray(np.broadcast_to(np.asarray(disc_radius, dtype=np.float64), pos.shape[:2]))
    if np.any(radius < 0.0):
        raise ValueError("disc_radius must be >= 0")
    values = np.clip(np.nan_to_num(vel) / velocity_scale, -1.0, 1.0)
    out = np.zeros((pos.shape[0], 3, geometry.size, geometry.size), dtype=np.float32)
    _raster.paint_discs(pos, values, mask, radius / geometry.resolution, geometry.affine, out)
    return out
