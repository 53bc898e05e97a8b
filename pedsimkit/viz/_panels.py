"""Observation maps as images: which channel is drawn how.

A map observation has shape (C, H, W) per robot, row 0 farthest ahead (docs/sensors.md). Each
channel becomes one image: occupancy-like channels (value range starting at 0) as 8-bit grey,
0 black to the range's top white; signed channels (velocities in [-1, 1]) as RGB through a
diverging map, blue negative, white zero, red positive.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from pedsimkit.viz.colors import diverging_rgb, grey_u8

__all__ = ["MAP_CHANNELS", "ChannelStyle", "map_channels", "render_channel"]

Style = Literal["grey", "diverging"]


@dataclass(frozen=True)
class ChannelStyle:
    """How one map channel is drawn.

    Attributes:
        name: entity name of the channel (``"vx"``).
        style: ``"grey"`` (0 black .. ``high`` white) or ``"diverging"`` (-``high`` blue .. +``high`` red).
        high: the value drawn at full intensity.
    """

    name: str
    style: Style
    high: float = 1.0


MAP_CHANNELS: dict[str, tuple[ChannelStyle, ...]] = {
    "sensor_map": (ChannelStyle("occupancy", "grey"),),
    "ped_map": (
        ChannelStyle("occupancy", "grey"),
        ChannelStyle("vx", "diverging"),
        ChannelStyle("vy", "diverging"),
    ),
}
"""Channel styles of the stock map observations (keys ``sensor_map`` and ``ped_map``)."""


def map_channels(
    key: str,
    shape: tuple[int, ...],
    low: float,
    high: float,
    overrides: Mapping[str, tuple[ChannelStyle, ...]] | None = None,
) -> tuple[ChannelStyle, ...] | None:
    """The channel styles of observation ``key`` with per-robot ``shape``, or None when it is no map.

    A map is (C, H, W) or (H, W) with H, W >= 4. Keys without a known style get grey channels when
    ``low >= 0`` and diverging ones otherwise, named ``c0``, ``c1``, ...
    """
    table = {**MAP_CHANNELS, **(overrides or {})}
    if len(shape) == 2:
        shape = (1, *shape)
    if len(shape) != 3 or min(shape[1:]) < 4:
        return None
    if key in table and len(table[key]) == shape[0]:
        return table[key]
    finite_high = float(high) if np.isfinite(high) and high > 0 else 1.0
    if np.isfinite(low) and low >= 0:
        return tuple(ChannelStyle(f"c{i}", "grey", finite_high) for i in range(shape[0]))
    limit = max(abs(float(low)), finite_high) if np.isfinite(low) else finite_high
    return tuple(ChannelStyle(f"c{i}", "diverging", limit) for i in range(shape[0]))


def render_channel(values: NDArray[np.float32], style: ChannelStyle) -> NDArray[np.uint8]:
    """(H, W) channel -> (H, W) uint8 grey or (H, W, 3) uint8 RGB, following ``style``."""
    if style.style == "grey":
        return grey_u8(values, 0.0, style.high)
    return diverging_rgb(values, style.high)
