"""The ``sensor-map`` sensor: the paper's 48 x 48 egocentric occupancy map built from a laser scan.

The sensor owns its own laser (same defaults as ``laser``); the end points of the beams that
returned are marked the way a costmap marks laser hits (:func:`~pedsimkit.sensors.maps.rasterize_sensor_map`),
and the robot's own footprint is drawn at its centre (the paper: "including its shape").
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from pedsimkit.core.behavior import StepContext
from pedsimkit.core.params import PluginParams
from pedsimkit.core.sensor import Sensor, SensorSpec
from pedsimkit.core.state import WorldState
from pedsimkit.sensors._params import LaserParams, MapParams, validate_params
from pedsimkit.sensors.laser import LaserScanner
from pedsimkit.sensors.maps import rasterize_sensor_map

__all__ = ["SensorMap", "SensorMapParams"]


class SensorMapParams(PluginParams):
    """Parameters of ``sensor-map``."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    laser: LaserParams = Field(default_factory=LaserParams, description="the laser whose returns are mapped")
    map: MapParams = Field(default_factory=MapParams, description="grid geometry")
    inflation_radius: float = Field(0.0, ge=0.0, description="also mark cells this close to a hit cell, m")
    footprint: bool = Field(True, description="draw the robot's own footprint")
    footprint_radius: float | None = Field(
        None, gt=0.0, description="footprint radius, m; None: each robot's own radius"
    )


class SensorMap(Sensor[SensorMapParams]):
    """Occupancy grid (1, H, W) in {0, 1} around each robot from its laser returns and its footprint."""

    name = "sensor-map"
    description = "egocentric 48x48 occupancy map from laser returns plus the robot footprint (paper: sensor map)"

    def __init__(self, params: Mapping[str, Any] | BaseModel | None = None) -> None:
        self.params = validate_params(SensorMapParams, params, self.name)
        self.scanner = LaserScanner(self.params.laser)
        self.geometry = self.params.map.geometry()
        # Farthest any cell reaches from the sensor origin: a hit beyond cannot mark the map, so the
        # scan stops there (exactly the same map, fewer walls to intersect). Noise could pull a far
        # hit back into the map, so a noisy laser scans its full range.
        corners = self.geometry.cell_centers()[[0, 0, -1, -1], [0, -1, 0, -1]]
        half_diagonal = 0.5 * np.sqrt(2.0) * self.geometry.resolution
        mount = np.asarray(self.params.laser.mount[:2])
        reach = float(np.max(np.linalg.norm(corners - mount, axis=-1))) + half_diagonal + 1e-6
        self._reach: float | None = reach if self.params.laser.noise_std == 0.0 else None

    def spec(self) -> SensorSpec:
        size = self.geometry.size
        return SensorSpec("sensor_map", (1, size, size), 0.0, 1.0)

    def observe(self, world: WorldState, ctx: StepContext) -> NDArray[np.float32]:
        """(E, R, 1, H, W) float32 in {0, 1}; zeros for padding and parked robots."""
        r = world.robots
        e, n_robots = r.valid.shape
        ranges = self.scanner.scan(world, ctx, self._reach)
        points = self.scanner.points_robot_frame(ranges).reshape(e * n_robots, -1, 2)
        cast_range = self.scanner.max_range if self._reach is None else min(self._reach, self.scanner.max_range)
        returned = (ranges < cast_range) & r.present[..., None]
        footprint: float | NDArray[np.float64] | None = None
        if self.params.footprint:
            radius = self.params.footprint_radius
            footprint = np.where(r.present, r.radius if radius is None else radius, -1.0).reshape(-1)
        maps = rasterize_sensor_map(
            points, returned.reshape(e * n_robots, -1), self.geometry, footprint, self.params.inflation_radius
        )
        return maps.reshape(e, n_robots, *maps.shape[1:])

    def debug_info(self) -> dict[str, NDArray[np.float64]]:
        """``"end_points"`` (E, R, B, 2) and ``"legs"`` (E, N, 2, 2), m, world frame.

        Without noise the scan stops at the map's farthest cell, so beams end there at most.
        """
        return {"end_points": self.scanner.end_points(), "legs": self.scanner.last_legs}
