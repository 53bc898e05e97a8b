"""Entry-point module of pedsimkit's stock sensors (``stock-sensors`` in pyproject.toml)."""

from __future__ import annotations

from collections.abc import Sequence

from pedsimkit.core.hookspecs import hookimpl
from pedsimkit.core.sensor import Sensor
from pedsimkit.sensors.goal import TargetPose
from pedsimkit.sensors.laser import Laser
from pedsimkit.sensors.ped_map import PedestrianMap
from pedsimkit.sensors.privileged import CrowdState
from pedsimkit.sensors.sensor_map import SensorMap


@hookimpl
def pedsimkit_sensors() -> Sequence[type[Sensor]]:
    return [Laser, SensorMap, PedestrianMap, TargetPose, CrowdState]
