"""Helpers shared by the CLI commands."""

from __future__ import annotations

from pedsimkit._atomic import atomic_write, atomic_write_text  # re-exported for the commands
from pedsimkit.core.scenarios import BehaviorChoice
from pedsimkit.errors import ConfigError

__all__ = ["atomic_write", "atomic_write_text", "parse_behavior_choice"]


def parse_behavior_choice(text: str) -> BehaviorChoice:
    """``"orca"`` -> ``"orca"``; ``"orca:0.5,sfm:0.5"`` -> ``{"orca": 0.5, "sfm": 0.5}``."""
    text = text.strip()
    if ":" not in text and "," not in text:
        return text
    mixture: dict[str, float] = {}
    for part in text.split(","):
        name, sep, weight = part.partition(":")
        try:
            mixture[name.strip()] = float(weight) if sep else 1.0
        except ValueError:
            raise ConfigError(f"--behavior: {part!r} is not NAME:WEIGHT") from None
    return mixture
