"""pedsimkit: crowd-aware robot navigation with pedestrian behaviour models as plug-ins.

Importing pedsimkit registers the Gymnasium environment ``pedsimkit/CrowdNav-v0``.
"""

import contextlib

from pedsimkit.core import (
    Behavior,
    Policy,
    Scene,
    Sensor,
    StepContext,
    World,
    WorldConfig,
    WorldState,
    get_registry,
    hookimpl,
    make_scene,
)
from pedsimkit.errors import PedsimkitError

__version__ = "0.2.0"

__all__ = [
    "Behavior",
    "PedsimkitError",
    "Policy",
    "Scene",
    "Sensor",
    "StepContext",
    "World",
    "WorldConfig",
    "WorldState",
    "__version__",
    "get_registry",
    "hookimpl",
    "make_scene",
]

# Registers pedsimkit/CrowdNav-v0 with Gymnasium (a core-only install without gymnasium still imports).
with contextlib.suppress(ImportError):
    from pedsimkit.envs import registration as _registration  # noqa: F401
