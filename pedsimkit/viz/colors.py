"""Colours shared by the rerun recordings and the PNG pictures.

Every strategy name gets one colour, the same in every recording and picture and in every process:
the built-in strategies have fixed colours, any other name is mapped through a CRC-32 of its name
onto a fixed palette (never Python's salted ``hash``). Blue is reserved for robots, as in the
paper's figures.
"""

from __future__ import annotations

import zlib

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "EVENT_COLORS",
    "ROBOT_COLOR",
    "diverging_rgb",
    "grey_u8",
    "pack_rgba",
    "strategy_color",
]

RGB = tuple[int, int, int]

ROBOT_COLOR: RGB = (31, 90, 220)
"""Robots, their trails and goals (the paper's blue)."""

EVENT_COLORS: dict[str, RGB] = {
    "collision": (220, 30, 30),
    "arrival": (20, 170, 60),
    "timeout": (130, 130, 130),
}
"""Markers of metric events by kind."""

_FIXED: dict[str, RGB] = {
    "orca": (235, 120, 20),  # orange
    "sfm": (40, 160, 70),  # green
    "constant-velocity": (150, 80, 190),  # purple
    "static": (120, 120, 120),  # grey
}

# Distinct, non-blue colours for strategies without a fixed one (a tab10-like set minus blue).
_PALETTE: tuple[RGB, ...] = (
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (188, 189, 34),
    (23, 190, 207),
    (255, 187, 120),
    (152, 223, 138),
    (197, 176, 213),
    (196, 156, 148),
)


def strategy_color(name: str) -> RGB:
    """The colour (r, g, b) in 0..255 of the strategy ``name``, stable across runs and processes."""
    if name in _FIXED:
        return _FIXED[name]
    return _PALETTE[zlib.crc32(name.encode("utf-8")) % len(_PALETTE)]


def pack_rgba(rgb: ArrayLike, alpha: int = 255) -> NDArray[np.uint32]:
    """Pack colours into rerun's ``0xRRGGBBAA`` integers.

    Args:
        rgb: (..., 3) integers in 0..255.
        alpha: opacity, 0..255, for all colours.

    Returns:
        (...) uint32.
    """
    c = np.asarray(rgb, dtype=np.uint32)
    packed = (c[..., 0] << 24) | (c[..., 1] << 16) | (c[..., 2] << 8) | np.uint32(alpha)
    return packed.astype(np.uint32, copy=False)  # numpy's stubs widen the shifts to signed


def grey_u8(values: ArrayLike, low: float = 0.0, high: float = 1.0) -> NDArray[np.uint8]:
    """Map ``values`` linearly from [low, high] onto grey levels 0..255 (clipped)."""
    v = np.asarray(values, dtype=np.float32)
    span = high - low if high > low else 1.0
    scaled = np.clip((v - low) * (255.0 / span), 0.0, 255.0)
    grey: NDArray[np.uint8] = np.rint(scaled).astype(np.uint8)
    return grey


def _diverging_lut() -> NDArray[np.uint8]:
    """255 colours from blue (-1) through white (0, entry 127) to red (+1) (ColorBrewer RdBu end points)."""
    t = np.linspace(-1.0, 1.0, 255)[:, None]
    white = np.array([247.0, 247.0, 247.0])
    blue = np.array([33.0, 102.0, 172.0])
    red = np.array([178.0, 24.0, 43.0])
    lut = np.where(t < 0.0, white + (-t) * (blue - white), white + t * (red - white))
    colours: NDArray[np.uint8] = np.rint(lut).astype(np.uint8)
    return colours


_LUT = _diverging_lut()


def diverging_rgb(values: ArrayLike, limit: float = 1.0) -> NDArray[np.uint8]:
    """Signed values as colours: -limit blue, 0 white, +limit red (clipped beyond).

    Args:
        values: (...) any float array, e.g. a (H, W) velocity channel scaled into [-1, 1].
        limit: the magnitude drawn at full colour, > 0.

    Returns:
        (..., 3) uint8 RGB.
    """
    v = np.asarray(values, dtype=np.float32)
    index = np.rint((np.clip(v / limit, -1.0, 1.0) + 1.0) * 127.0).astype(np.intp)
    rgb: NDArray[np.uint8] = _LUT[index]
    return rgb
