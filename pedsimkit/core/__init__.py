"""pedsimkit's core: batched world, scenes and scenarios, plug-in interfaces and registry.

The core never imports a concrete plug-in: ORCA, SFM, the sensors and the policies reach it
through the entry-point registry like any third-party package.
"""

from pedsimkit.core.behavior import Behavior, NoParams, StepContext
from pedsimkit.core.hookspecs import hookimpl
from pedsimkit.core.params import PluginParams
from pedsimkit.core.plugins import PluginInfo, PluginRegistry, get_registry, load_registry
from pedsimkit.core.policy import ActionSpec, ObservationSpec, Policy, PolicySpec, check_policy_spec
from pedsimkit.core.scenario_file import load_scenario_file
from pedsimkit.core.scenarios import SCENARIOS, ScenarioParams, make_scene
from pedsimkit.core.scene import PedestrianSpec, RobotSpec, Scene
from pedsimkit.core.sensor import Sensor, SensorSpec
from pedsimkit.core.state import GoalMode, ObstacleState, PedestrianState, RobotState, WorldState
from pedsimkit.core.world import StepEvents, World, WorldConfig

__all__ = [
    "SCENARIOS",
    "ActionSpec",
    "Behavior",
    "GoalMode",
    "NoParams",
    "ObservationSpec",
    "ObstacleState",
    "PedestrianSpec",
    "PedestrianState",
    "PluginInfo",
    "PluginParams",
    "PluginRegistry",
    "Policy",
    "PolicySpec",
    "RobotSpec",
    "RobotState",
    "ScenarioParams",
    "Scene",
    "Sensor",
    "SensorSpec",
    "StepContext",
    "StepEvents",
    "World",
    "WorldConfig",
    "WorldState",
    "check_policy_spec",
    "get_registry",
    "hookimpl",
    "load_registry",
    "load_scenario_file",
    "make_scene",
]
