"""The module named by the entry point: it implements pedsimkit's ``pedsimkit_behaviors`` hook."""

from __future__ import annotations

from collections.abc import Sequence

from pedsimkit.core.behavior import Behavior
from pedsimkit.core.hookspecs import hookimpl
from pedsimkit_distracted.behavior import Distracted


@hookimpl
def pedsimkit_behaviors() -> Sequence[type[Behavior]]:
    """The strategies of this distribution."""
    return [Distracted]
