"""Every hook pedsimkit calls, in one module.

Plug-ins are plain modules (or objects) named in the ``pedsimkit`` entry-point group of their
distribution; each implements any of the hooks below with a function of the same name decorated
with :data:`hookimpl`. pedsimkit's own ORCA, SFM, sensors and policies are registered exactly the
same way, from pedsimkit's own ``pyproject.toml``.

Hook results are collected from all plug-ins (none is ``firstresult``). All hooks take no
arguments and are called once per plug-in, through pluggy's ``pm.hook``, when the registry is built
(:func:`pedsimkit.core.plugins.load_registry`).

As in pytest, every function of a plug-in whose name starts with ``pedsimkit_`` is taken as a hook
implementation, marked with :data:`hookimpl` or not, and one that matches no hook below (a misspelt
``pedsimkit_behavior``) makes the plug-in fail to load with a message naming it, its distribution
and the closest hook. Keep other helpers of a plug-in module free of that prefix.

.. versionadded:: 0.1
.. versionchanged:: 0.2
   Hooks are called through ``pm.hook`` and unknown ``pedsimkit_`` functions are rejected
   (``PluginManager.check_pending``); before, a misspelt hook was silently ignored.
"""

from __future__ import annotations

from collections.abc import Sequence

import pluggy

from pedsimkit.core.behavior import Behavior
from pedsimkit.core.policy import Policy
from pedsimkit.core.sensor import Sensor

__all__ = ["ENTRY_POINT_GROUP", "PROJECT_NAME", "hookimpl", "hookspec"]

PROJECT_NAME = "pedsimkit"
ENTRY_POINT_GROUP = "pedsimkit"

hookspec = pluggy.HookspecMarker(PROJECT_NAME)
hookimpl = pluggy.HookimplMarker(PROJECT_NAME)


# --- registration phase: called once per process, when the plug-in registry is built ---------


@hookspec
def pedsimkit_behaviors() -> Sequence[type[Behavior]]:  # type: ignore[empty-body]  # a hookspec: pluggy calls the implementations, not this body
    """Return the pedestrian strategy classes this plug-in provides.

    Each must subclass :class:`pedsimkit.core.behavior.Behavior` and set a unique ``name``.
    """


@hookspec
def pedsimkit_sensors() -> Sequence[type[Sensor]]:  # type: ignore[empty-body]  # a hookspec: pluggy calls the implementations, not this body
    """Return the sensor classes this plug-in provides (subclasses of ``Sensor``)."""


@hookspec
def pedsimkit_policies() -> Sequence[type[Policy]]:  # type: ignore[empty-body]  # a hookspec: pluggy calls the implementations, not this body
    """Return the policy classes this plug-in provides (subclasses of ``Policy``)."""
