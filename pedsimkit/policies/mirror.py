"""Left-right mirroring of observations and actions: the world reflected across the robot's heading.

A crowd-navigation task looks the same mirrored: a pedestrian passing on the left, seen mirrored,
is one passing on the right, and the good action turns the other way. So every sample teaches two:
cloning learns each demonstration mirrored too (``pretrain.mirror``), and PPO can learn each rollout
sample mirrored too (``algorithm.mirror``, through rsl-rl's symmetry data augmentation in
:mod:`pedsimkit.policies.rsl`). This module holds the torch-only transforms and the check that a
config's sensors are ones they read correctly.

Observations (the paper's): maps (B, C, 48, 48) whose columns run left to right across the heading
(the ``forward-up`` orientation) flip their columns, and the ped-map's lateral velocity (channel 2)
changes sign; the target pose (x, y, alpha) in the robot frame becomes (x, -y, -alpha). Actions: a
discrete index (v, w) becomes the index of (v, -w); a continuous (v, w) command becomes (v, -w).
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDict

from pedsimkit.errors import ConfigError

__all__ = [
    "MIRRORED_ACTION",
    "MIRRORED_GROUPS",
    "MIRRORED_SENSORS",
    "mirror_actions",
    "mirror_check",
    "mirror_costs",
    "mirror_demonstrations",
    "mirror_observations",
]

MIRRORED_SENSORS = ("sensor-map", "ped-map", "goal")
"""Sensors whose observation :func:`mirror_observations` knows how to mirror (with a map centred
across the heading, ``center: [x, 0]``, in the ``forward-up`` orientation, and the laser on the
robot's axis)."""

MIRRORED_GROUPS = ("sensor_map", "ped_map", "goal")
"""The observation keys of :data:`MIRRORED_SENSORS`."""

MIRRORED_ACTION = torch.tensor([7 * (i // 7) + 6 - i % 7 for i in range(28)])
"""(28,) int64: index of the mirrored (v, -w) action of each of the 28 (index = 7 * i_v + i_w, w symmetric)."""


def mirror_check(sensors: dict[str, dict[str, Any]], groups: list[str], field: str = "pretrain.mirror") -> None:
    """Raise ConfigError, naming ``field``, unless left-right mirroring maps these sensors'
    observations onto the observations of the mirrored world (see :data:`MIRRORED_SENSORS`).

    Args:
        sensors: ``env.sensors``, name -> params.
        groups: the observation keys the networks read.
        field: the config field that asks for mirroring, for the message.
    """
    if any(group not in MIRRORED_GROUPS for group in groups):
        raise ConfigError(f"{field}: the networks read {groups}; mirroring knows sensor_map, ped_map and goal")
    for name, params in sensors.items():
        if name not in MIRRORED_SENSORS:
            raise ConfigError(f"{field}: env.sensors.{name} cannot be mirrored (only {list(MIRRORED_SENSORS)})")
        params = params or {}
        geometry = params.get("map") or {}
        center = geometry.get("center", (0.0, 0.0))
        if float(center[1]) != 0.0 or geometry.get("orientation", "forward-up") != "forward-up":
            raise ConfigError(
                f"{field}: env.sensors.{name}.map must be centred across the heading "
                f"(center y 0, orientation forward-up) to be mirrored"
            )
        mount = (params.get("laser") or {}).get("mount", (0.0, 0.0, 0.0))
        if float(mount[1]) != 0.0 or float(mount[2]) != 0.0:
            raise ConfigError(f"{field}: env.sensors.{name}.laser.mount must sit on the robot's axis (y 0, yaw 0)")


def mirror_costs(costs: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
    """(B, 28) action costs with the rows ``rows`` ((B,) bool) mirrored: the cost of (v, w) moves to (v, -w)."""
    mirrored = costs.clone()
    mirrored[rows] = costs[rows][:, MIRRORED_ACTION.to(costs.device)]
    return mirrored


def mirror_observations(batch: TensorDict, rows: torch.Tensor) -> None:
    """Mirror the observations of ``rows`` ((B,) bool) left-right, in place.

    Args:
        batch: observations with batch size (B,), keys among :data:`MIRRORED_GROUPS`: maps
            (B, C, H, W) and the target pose (B, 3) (x m, y m, alpha rad, robot frame).
    """
    for key in list(batch.keys()):  # (a TensorDict iterates over its rows, not its keys)
        if key not in MIRRORED_GROUPS:
            raise ValueError(f"cannot mirror the observation {key!r} (only {list(MIRRORED_GROUPS)})")
        value: torch.Tensor = batch.get(key)
        if key == "goal":
            value[rows, 1:] = -value[rows, 1:]
        else:
            flipped = value[rows].flip(-1)
            if key == "ped_map":
                flipped[:, 2] = -flipped[:, 2]
            value[rows] = flipped


def mirror_actions(actions: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
    """The actions with ``rows`` ((B,) bool) mirrored, as a new tensor.

    Args:
        actions: (B,) int64 indices, (B, 1) float indices (how rsl-rl stores a discrete action), or
            (B, 2) float (v m/s, w rad/s) commands.
    """
    mirrored = actions.clone()
    table = MIRRORED_ACTION.to(actions.device)
    if actions.ndim == 1:
        mirrored[rows] = table[actions[rows]]
    elif actions.shape[-1] == 1:
        mirrored[rows] = table[actions[rows].long()].to(actions.dtype)
    else:
        mirrored[rows, 1] = -actions[rows, 1]
    return mirrored


def mirror_demonstrations(batch: TensorDict, actions: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
    """Mirror the observations of ``rows`` in place (:func:`mirror_observations`) and return the
    mirrored actions (:func:`mirror_actions`).

    Args:
        batch: observations, keys among sensor_map, ped_map, goal.
        actions: (B,) int64 or (B, 2) float32 targets.
        rows: (B,) bool, the samples to mirror.
    """
    mirror_observations(batch, rows)
    return mirror_actions(actions, rows)
