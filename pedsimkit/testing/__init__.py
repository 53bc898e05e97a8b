"""Testing tools for plug-in authors: the behaviour conformance kit.

- :func:`check_behavior` runs every check and raises :class:`ConformanceError` listing the failures;
- :class:`BehaviorConformance` is a base class giving one pytest test per check;
- ``pedsimkit.testing.pytest_plugin`` is an opt-in pytest plug-in with a ``behavior_conformance``
  fixture (enable it with ``pytest_plugins = ["pedsimkit.testing.pytest_plugin"]`` in conftest.py).

See docs/plugins.md for a walk-through.
"""

from pedsimkit.testing.conformance import (
    CHECKS,
    DEFAULT_SCENES,
    BehaviorConformance,
    CheckResult,
    ConformanceError,
    ConformanceReport,
    SceneRecipe,
    check_behavior,
    run_checks,
)

__all__ = [
    "CHECKS",
    "DEFAULT_SCENES",
    "BehaviorConformance",
    "CheckResult",
    "ConformanceError",
    "ConformanceReport",
    "SceneRecipe",
    "check_behavior",
    "run_checks",
]
