"""A safety filter over the policy's maps: vetoes the discrete actions whose next moments would
run the robot into something its sensor map or pedestrian map shows.

Why: most of the shipped PPO-PSD's failures are collisions (docs/training.md, "Where the 0.9
target stands"), with static obstacles and the other robot among them, which the maps show
plainly. A learned policy spreads probability over actions; the shield keeps the most probable
action whose swept disc stays clear, which is the shielding idea of safe RL (Alshiekh et al.
2018) on the paper's fixed action set. It reads the observation only (no world state), so it runs
where the policy runs: in simulation, on recorded bags, on a robot.

Static check: for each of the 28 actions, the cells that the robot's disc (``radius`` +
``margin``) would come over, nearer than they are now, while holding the action for ``horizon``
seconds are precomputed once, as a (28, H * W) mask in the map's robot frame; the cells of the
robot's own footprint (which the sensor map draws) are left out. So turning in place is never
vetoed, and a robot already near an obstacle may still move away from it. A batch of maps is one
matrix product: an action is vetoed where any occupied cell lies in its mask.

Movers (with ``velocity_scale``, the policy's pedestrian map with absolute velocities): every
cell of the pedestrian map's occupancy channel is a point moving on at its cell's velocity,
checked against the robot's arc sample by sample, and the sensor map's cells next to a mover
(its legs) are left to that check. Without it the sensor map is checked as it is: legs where
they are now.

Where the movers veto every action (someone walking at a robot that cannot get away in time)
their vetoes are dropped; where the static world vetoes every action as well, the policy's own
choice stands.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedsimkit.envs.actions import DISCRETE_ACTIONS
from pedsimkit.policies.lookahead import unicycle_arcs
from pedsimkit.sensors.maps import DEFAULT_VELOCITY_SCALE, MapGeometry
from pedsimkit.sensors.ped_map import PedestrianMapParams
from pedsimkit.sensors.sensor_map import SensorMapParams

__all__ = ["VETOED_COST", "SensorMapShield", "mover_velocity_scale", "shield_for_sensors"]

VETOED_COST = 50.0
"""Cost (nats) of a vetoed action when a shielded policy scores the 28 actions as a teacher
(``PPOPolicy.observed_action_costs``; also of an allowed one below exp(-50) ~ 2e-22 probability):
finite, as demonstrations require, and ~0 as a soft label. ``pretrain.vetoed_state_weight`` finds
the states with a veto by it."""


class SensorMapShield:
    """Vetoes discrete actions whose swept disc meets an occupied cell of the sensor map.

    Args:
        geometry: the sensor map's geometry (robot frame, as the policy's sensor draws it).
        horizon: s, how long each action is held in the check.
        radius: m, the robot's radius.
        margin: m, added to ``radius`` for the swept disc.
        footprint_radius: m, the robot's own footprint as the sensor map draws it (its cells are
            not counted as obstacles).
        sample_dt: s, between the samples of each arc.
        actions: (A, 2) (v m/s, w rad/s), default the paper's 28.
        velocity_scale: m/s that the pedestrian map's velocity channels read as 1 (its sensor's
            setting); None: movers are not predicted.
    """

    def __init__(
        self,
        geometry: MapGeometry,
        horizon: float,
        radius: float,
        margin: float = 0.0,
        footprint_radius: float | None = None,
        sample_dt: float = 0.05,
        actions: NDArray[np.float64] = DISCRETE_ACTIONS,
        velocity_scale: float | None = None,
    ) -> None:
        if not (horizon > 0 and radius > 0 and margin >= 0 and sample_dt > 0):
            raise ValueError(
                f"shield: horizon, radius and sample_dt must be > 0 and margin >= 0, got {horizon}, {radius}, "
                f"{sample_dt}, {margin}"
            )
        self.geometry = geometry
        self.actions = np.asarray(actions, dtype=np.float64)
        steps = max(1, int(np.ceil(horizon / sample_dt - 1e-9)))
        times = np.linspace(0.0, horizon, steps + 1)  # the start too: turning in place sweeps the start disc
        poses, _ = unicycle_arcs(np.zeros((1, 1, 2)), np.zeros((1, 1)), self.actions, times)  # (1, 1, A, K, 2)
        centres = geometry.cell_centers().reshape(-1, 2)  # (H * W, 2) m, robot frame
        closest = np.linalg.norm(poses[0, 0, :, :, None, :] - centres[None, None], axis=-1).min(axis=1)  # (A, H * W)
        now = np.linalg.norm(centres, axis=-1)  # (H * W,) m from the robot's centre
        own = now <= (radius if footprint_radius is None else footprint_radius)
        # The cell holding the origin is always footprint (rasterize_sensor_map).
        rows, cols = geometry.cell_of(np.zeros(2))
        if geometry.contains(rows, cols):
            own[int(rows) * geometry.size + int(cols)] = True
        # A cell counts for an action if the disc comes within radius + margin of it *and* closer
        # than it is now: turning in place, or moving away from something already near, stays allowed.
        self.swept: NDArray[np.bool_] = (closest <= radius + margin) & (closest < now[None, :] - 1e-6) & ~own[None, :]
        self._swept_matrix = self.swept.T.astype(np.float32)  # (H * W, A)
        self.velocity_scale = velocity_scale
        self._reach = radius + margin
        self._times = times  # (K,) s
        self._arcs = poses[0, 0]  # (A, K, 2) m, robot frame
        self._robot_speed = float(np.abs(self.actions[:, 0]).max())  # m/s, the fastest action's
        self._centres = centres
        self._distance_now = now
        self._own = own

    def vetoed(self, sensor_map: NDArray[np.float32], ped_map: NDArray[np.float32] | None = None) -> NDArray[np.bool_]:
        """(B, A) bool: the actions whose swept disc meets an occupied cell (static or predicted).

        Args:
            sensor_map: (B, 1, H, W) (or (B, H, W)) occupancy in {0, 1}, the policy's ``sensor_map``.
            ped_map: (B, 3, H, W) the policy's ``ped_map`` (occupancy, forward and left velocity
                scaled to [-1, 1]); used with ``velocity_scale``.
        """
        static, moving = self._vetoes(sensor_map, ped_map)
        return static | moving

    def choose(
        self,
        probabilities: NDArray[np.float64],
        sensor_map: NDArray[np.float32],
        ped_map: NDArray[np.float32] | None = None,
    ) -> NDArray[np.int64]:
        """(B,) action index: the most probable action that is not vetoed (see the module
        docstring for a robot that every action puts at risk).

        Args:
            probabilities: (B, A) the policy's action probabilities.
            sensor_map: (B, 1, H, W) the maps the policy saw.
            ped_map: (B, 3, H, W), as in :meth:`vetoed`.
        """
        vetoed = self.effective_vetoes(sensor_map, ped_map)
        chosen: NDArray[np.int64] = np.where(vetoed, -np.inf, probabilities).argmax(axis=1)
        return chosen

    def effective_vetoes(
        self, sensor_map: NDArray[np.float32], ped_map: NDArray[np.float32] | None = None
    ) -> NDArray[np.bool_]:
        """(B, A) bool: the vetoes that :meth:`choose` applies. Where the movers veto every action
        only the static vetoes are kept; where those veto every action too, none are (a row of
        False: the policy's own choice stands).

        Args: as :meth:`vetoed`.
        """
        static, moving = self._vetoes(sensor_map, ped_map)
        vetoed = static | moving
        trapped = vetoed.all(axis=1, keepdims=True)
        vetoed = np.where(trapped, static, vetoed)
        vetoed &= ~vetoed.all(axis=1, keepdims=True)
        return vetoed

    def _vetoes(
        self, sensor_map: NDArray[np.float32], ped_map: NDArray[np.float32] | None
    ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """(static, moving) vetoes, (B, A) bool each."""
        occupied = np.asarray(sensor_map).reshape(len(sensor_map), -1) > 0.5
        if occupied.shape[1] != self._swept_matrix.shape[0]:
            raise ValueError(
                f"shield: sensor maps of {occupied.shape[1]} cells, the shield's geometry has "
                f"{self._swept_matrix.shape[0]}"
            )
        moving = np.zeros((len(occupied), len(self._arcs)), dtype=bool)
        if ped_map is not None and self.velocity_scale is not None:
            peds = np.asarray(ped_map)
            if peds.shape[2:] != (self.geometry.size, self.geometry.size):
                raise ValueError(f"shield: pedestrian maps of {peds.shape[2:]} cells, sensor maps of {occupied.shape}")
            movers = peds[:, 0] > 0.5  # (B, H, W)
            # Leg returns lie up to about a cell outside a pedestrian's disc: those sensor cells are the mover's.
            near = movers.copy()
            near[:, 1:] |= movers[:, :-1]
            near[:, :-1] |= movers[:, 1:]
            near[:, :, 1:] |= near[:, :, :-1].copy()
            near[:, :, :-1] |= near[:, :, 1:].copy()
            occupied &= ~near.reshape(len(near), -1)
            batch, cell = np.nonzero(movers.reshape(len(movers), -1) & ~self._own[None, :])
            velocity = peds[:, 1:3].reshape(len(peds), 2, -1)[batch, :, cell] * self.velocity_scale  # (M, 2) m/s
            # A mover farther away than it and the robot together can close within the horizon
            # cannot be hit: skip it.
            closing = (self._robot_speed + np.linalg.norm(velocity, axis=-1)) * self._times[-1]
            near_enough = self._distance_now[cell] - self._reach <= closing + 1e-6
            batch, cell, velocity = batch[near_enough], cell[near_enough], velocity[near_enough]
            future = self._centres[cell][:, None, :] + velocity[:, None, :] * self._times[None, :, None]  # (M, K, 2)
            offset = self._arcs[None] - future[:, None]  # (M, A, K, 2)
            gap2 = np.einsum("makd,makd->mak", offset, offset).min(axis=-1)  # (M, A) squared m
            now2 = (self._distance_now[cell] - 1e-6) ** 2
            hit = (gap2 <= self._reach**2) & (gap2 < now2[:, None])
            np.logical_or.at(moving, batch, hit)
        static: NDArray[np.bool_] = (occupied.astype(np.float32) @ self._swept_matrix) > 0.5
        return static, moving


def mover_velocity_scale(
    sensors: Mapping[str, Mapping[str, Any]], groups: Collection[str], movers: bool = True
) -> float | None:
    """m/s that a policy's pedestrian-map velocity channels read as 1, where the shield can predict
    its movers (a ``ped-map`` with absolute velocities on the sensor map's grid, read by the
    policy); None where it cannot, or where ``movers`` is False. Checks the settings only,
    without building a shield.

    Raises:
        ValueError: the policy reads no sensor map.
    """
    if "sensor_map" not in groups or "sensor-map" not in sensors:
        raise ValueError("the policy reads no sensor map for the shield to check")
    if not movers or "ped-map" not in sensors or "ped_map" not in groups:
        return None
    settings = SensorMapParams.model_validate(sensors["sensor-map"])
    peds = PedestrianMapParams.model_validate(sensors["ped-map"])
    if peds.velocity != "absolute" or peds.map.geometry() != settings.map.geometry():
        return None
    return DEFAULT_VELOCITY_SCALE if peds.velocity_scale is None else peds.velocity_scale


def shield_for_sensors(
    sensors: Mapping[str, Mapping[str, Any]],
    groups: Collection[str],
    horizon: float,
    radius: float,
    margin: float,
    movers: bool,
) -> tuple[SensorMapShield, bool]:
    """The shield over a policy's own sensor map, from its environment's sensor settings.

    Args:
        sensors: the env config's ``sensors`` (plug-in name -> parameters); needs ``sensor-map``.
        groups: the observation keys the policy reads (``sensor_map``, maybe ``ped_map``).
        horizon, radius, margin: as :class:`SensorMapShield` (s, m, m).
        movers: predict the pedestrian map's movers where the policy reads a usable one
            (:func:`mover_velocity_scale`).

    Returns:
        The shield, and whether it predicts movers (False where ``movers`` was asked for and the
        pedestrian map is not usable: the caller decides whether that is an error).

    Raises:
        ValueError: the policy reads no sensor map.
    """
    velocity_scale = mover_velocity_scale(sensors, groups, movers)
    settings = SensorMapParams.model_validate(sensors["sensor-map"])
    footprint = settings.footprint_radius if settings.footprint else 0.0
    shield = SensorMapShield(
        settings.map.geometry(),
        horizon,
        radius,
        margin,
        footprint_radius=radius if footprint is None else footprint,
        velocity_scale=velocity_scale,
    )
    return shield, velocity_scale is not None
