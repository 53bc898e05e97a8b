"""One hierarchy for every error pedsimkit reports to a user.

Every message names what is wrong (file, field, plug-in) and, where it helps, what was expected
against what arrived. The CLI turns a :class:`PedsimkitError` into one line ``error: ...`` and
exit status 2; anything else is a bug in pedsimkit and keeps its traceback.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = [
    "ConfigError",
    "DataError",
    "PedsimkitError",
    "PluginError",
    "ScenarioError",
    "did_you_mean",
]


class PedsimkitError(Exception):
    """Base class: a user-facing error whose message is one complete line."""


class ConfigError(PedsimkitError):
    """A configuration value (sensor setting, training config field, CLI option) is invalid."""


class ScenarioError(PedsimkitError):
    """A scenario (file or generated) is invalid: missing field, bad polygon, overlapping start."""


class PluginError(PedsimkitError):
    """A plug-in failed: import error, duplicate name, exception, NaN or wrongly shaped output.

    Attributes:
        plugin: the plug-in's registered name.
        distribution: the distribution (``name version``) that supplied it, when known.
    """

    def __init__(self, message: str, plugin: str = "", distribution: str = "") -> None:
        super().__init__(message)
        self.plugin = plugin
        self.distribution = distribution


class DataError(PedsimkitError):
    """An input data file (bag, dataset, checkpoint, trajectory file) is unreadable or inconsistent."""


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest known name, or ``""`` when none is close."""
    matches = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {matches[0]!r}?)" if matches else ""
