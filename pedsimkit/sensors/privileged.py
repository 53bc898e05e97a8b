"""The ``crowd-state`` sensor: a compact, privileged view of the world for an asymmetric critic.

The paper's actor and critic both read the maps. A critic is used during training only, so it may
read what a real robot cannot measure: exact pedestrian positions and velocities, and obstacle
distances all around. This sensor packs that into one vector per robot that a small MLP digests,
which makes the value network far cheaper than a second conv trunk (docs/training.md, "Asymmetric
critic"). Policies never read it: it is not part of the paper's observation.

Layout of the vector (all in the robot frame: +x forward, +y left; m, m/s, rad/s):

    goal (5):        distance, cos and sin of the bearing, cos and sin of the heading error alpha
    robot (2):       forward speed v, turn rate w of the last step
    pedestrians (K x 6): the K nearest, by surface gap: dx, dy, vx, vy, gap, 1 (present);
                     empty slots read 0, 0, 0, 0, max_gap, 0
    robot (6):       the nearest other robot, the same six numbers
    scan (B):        distances to walls and obstacles (pedestrians and robots not seen) over 360
                     degrees, beam 0 straight behind, counter-clockwise, clipped to ``scan_range``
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
from pedsimkit.sensors._params import LaserParams, validate_params
from pedsimkit.sensors.laser import LaserScanner
from pedsimkit.sensors.maps import goal_in_robot_frame, rotate_to_robot_frame, to_robot_frame

__all__ = ["CrowdState", "CrowdStateParams"]

FloatArray = NDArray[np.float64]

_SLOT = 6  # dx, dy, vx, vy, gap, present


class CrowdStateParams(PluginParams):
    """Parameters of ``crowd-state``."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    neighbors: int = Field(6, ge=0, le=64, description="nearest pedestrians listed, by surface gap")
    max_gap: float = Field(6.0, gt=0.0, description="gaps are clipped to this, m; empty slots read it")
    scan_beams: int = Field(36, ge=0, le=4096, description="static-obstacle ranges over 360 degrees (0: none)")
    scan_range: float = Field(4.0, gt=0.0, description="scan ranges are clipped to this, m")


class CrowdState(Sensor[CrowdStateParams]):
    """Privileged per-robot state vector for a training-time critic (see the module docstring)."""

    name = "crowd-state"
    description = (
        "privileged state vector (goal, K nearest pedestrians, nearest robot, 360-degree obstacle scan) for critics"
    )

    def __init__(self, params: Mapping[str, Any] | BaseModel | None = None) -> None:
        self.params = validate_params(CrowdStateParams, params, self.name)
        p = self.params
        self.scanner: LaserScanner | None = None
        if p.scan_beams:
            laser = LaserParams(
                fov_deg=360.0, beams=p.scan_beams, max_range=p.scan_range, pedestrians="none", see_robots=False
            )
            self.scanner = LaserScanner(laser)

    @property
    def size(self) -> int:
        """Length of the vector: 5 + 2 + 6 K + 6 + B."""
        return 5 + 2 + _SLOT * self.params.neighbors + _SLOT + self.params.scan_beams

    def spec(self) -> SensorSpec:
        return SensorSpec("crowd_state", (self.size,), float("-inf"), float("inf"))

    def _nearest(
        self,
        world: WorldState,
        others_xy: FloatArray,
        others_v: FloatArray,
        others_radius: FloatArray,
        others_ok: NDArray[np.bool_],
        count: int,
    ) -> FloatArray:
        """(E, R, count, 6): the ``count`` nearest of the others seen from every robot.

        The others are (E, M, ...) arrays, the same for every robot, or (E, R, M, ...) ones, a
        list per robot; ``others_ok`` is (E, R, M).
        """
        r = world.robots
        e, n_robots = r.valid.shape
        out = np.zeros((e, n_robots, count, _SLOT))
        out[..., 4] = self.params.max_gap
        if count == 0 or others_xy.shape[-2] == 0:
            return out
        if others_xy.ndim == 3:  # one list for every robot
            others_xy, others_v, others_radius = others_xy[:, None], others_v[:, None], others_radius[:, None]
        rel = to_robot_frame(others_xy, r.position, r.heading)  # (E, R, M, 2)
        vel = rotate_to_robot_frame(others_v, r.heading)  # (E, R, M, 2)
        gap = np.linalg.norm(rel, axis=-1) - others_radius - r.radius[..., None]
        gap = np.where(others_ok, gap, np.inf)
        take = min(count, gap.shape[-1])
        order = np.argsort(gap, axis=-1, kind="stable")[..., :take]  # (E, R, take)
        chosen_gap = np.take_along_axis(gap, order, axis=-1)
        found = np.isfinite(chosen_gap)
        out[..., :take, 0:2] = np.take_along_axis(rel, order[..., None], axis=2)
        out[..., :take, 2:4] = np.take_along_axis(vel, order[..., None], axis=2)
        out[..., :take, 4] = np.minimum(np.where(found, chosen_gap, self.params.max_gap), self.params.max_gap)
        out[..., :take, 5] = found
        out[..., :take, 0:4] *= found[..., None]
        return out

    def observe(self, world: WorldState, ctx: StepContext) -> NDArray[np.float32]:
        """(E, R, 5 + 2 + 6 K + 6 + B) float32 (layout in the module docstring); zeros for absent robots."""
        p, r = world.pedestrians, world.robots
        e, n_robots = r.valid.shape
        pose = goal_in_robot_frame(r.position, r.heading, r.goal, r.goal_heading)  # (E, R, 3)
        goal = _goal_features(pose)
        robot = np.stack([r.linear, r.angular], axis=-1)
        # The K nearest pedestrians are among a few the neighbour index finds (in slot order, as the
        # stable sort over everyone would rank them); the others never reach the vector.
        take = _candidates(world, self.params.neighbors)  # (E, R, M), -1 pads
        e_idx = np.arange(e)[:, None, None]
        slot = np.maximum(take, 0)
        peds = self._nearest(
            world,
            p.position[e_idx, slot],
            p.velocity[e_idx, slot],
            p.radius[e_idx, slot],
            take >= 0,
            self.params.neighbors,
        )
        # Another robot, never the robot itself.
        robot_ok = r.present[:, None, :] & ~np.eye(n_robots, dtype=bool)[None]
        nearest_robot = self._nearest(world, r.position, r.velocity, r.radius, robot_ok, 1)
        parts = [goal, robot, peds.reshape(e, n_robots, -1), nearest_robot.reshape(e, n_robots, -1)]
        if self.scanner is not None:
            parts.append(self.scanner.scan(world, ctx).copy())
        state = np.concatenate(parts, axis=-1).astype(np.float32)
        state[~r.present] = 0.0
        return state


def _candidates(world: WorldState, count: int) -> NDArray[np.int64]:
    """(E, R, M) int64: pedestrian slots, ascending (-1 pads), that hold each present robot's
    ``count`` nearest valid pedestrians by surface gap, from the neighbour index.

    The search radius doubles until, within it shrunk by the spread of the radii (and 1 µm for
    rounding), ``count`` pedestrians are found or all of them: nobody farther can then rank among the
    ``count`` nearest, whatever its radius.
    """
    p, r = world.pedestrians, world.robots
    index = world.neighbor_index()
    asked = r.present.copy()
    if count == 0 or not p.valid.any():
        return np.full((*asked.shape, 0), -1, np.int64)
    radii = p.radius[p.valid]
    spread = float(radii.max() - radii.min()) + 1e-6
    available = np.minimum(p.valid.sum(axis=1), count)[:, None]  # (E, 1)
    distance = np.full(asked.shape, 2.0 + spread)
    while True:
        sure = index.within_each(r.position, distance - spread, asked, p.valid)
        done = ~asked | (np.count_nonzero(sure >= 0, axis=-1) >= available)
        if done.all():
            break
        distance = np.where(done, distance, 2.0 * distance)
    return index.within_each(r.position, distance, asked, p.valid)


def _goal_features(pose: NDArray[np.floating[Any]]) -> NDArray[np.floating[Any]]:
    """(..., 3) target pose (x, y, alpha) -> (..., 5) distance, cos/sin bearing, cos/sin alpha (pose's dtype)."""
    bearing = np.arctan2(pose[..., 1], pose[..., 0])
    return np.stack(
        [
            np.hypot(pose[..., 0], pose[..., 1]),
            np.cos(bearing),
            np.sin(bearing),
            np.cos(pose[..., 2]),
            np.sin(pose[..., 2]),
        ],
        axis=-1,
    )
