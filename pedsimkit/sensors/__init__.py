"""pedsimkit's stock sensors and the egocentric map code shared with the ROS-bag importer.

Sensors (registered through the ``stock-sensors`` entry point):

- ``laser`` (key ``laser``): planar laser, (B,) ranges in m; pedestrians seen as two walking legs.
- ``sensor-map`` (key ``sensor_map``): (1, 48, 48) occupancy from laser returns plus the footprint.
- ``ped-map`` (key ``ped_map``): (3, 48, 48) pedestrian occupancy and robot-frame velocity.
- ``goal`` (key ``goal``): (3,) target pose (x, y, alpha) in the robot frame.

Conventions and parameters: docs/sensors.md.
"""

from pedsimkit.sensors._params import LaserParams, LegParams, MapParams, TrackerParams
from pedsimkit.sensors.goal import TargetPose
from pedsimkit.sensors.laser import Laser, LaserScanner, leg_centers
from pedsimkit.sensors.maps import (
    MapGeometry,
    goal_in_robot_frame,
    rasterize_pedestrian_map,
    rasterize_sensor_map,
    rotate_to_robot_frame,
    to_robot_frame,
)
from pedsimkit.sensors.ped_map import PedestrianMap, PedestrianMapParams
from pedsimkit.sensors.sensor_map import SensorMap, SensorMapParams

__all__ = [
    "Laser",
    "LaserParams",
    "LaserScanner",
    "LegParams",
    "MapGeometry",
    "MapParams",
    "PedestrianMap",
    "PedestrianMapParams",
    "SensorMap",
    "SensorMapParams",
    "TargetPose",
    "TrackerParams",
    "goal_in_robot_frame",
    "leg_centers",
    "rasterize_pedestrian_map",
    "rasterize_sensor_map",
    "rotate_to_robot_frame",
    "to_robot_frame",
]
