"""Top-down frames of the navigation environments for Gymnasium's ``render()`` (OpenCV, no display).

One frame shows one environment seen from above, +x to the right and +y up: the room's walls and
the obstacles in dark grey, every pedestrian as a disc in its strategy's colour
(:func:`pedsimkit.viz.colors.strategy_color`, the colours of the rerun recordings and PNG pictures)
with a short line along its velocity, every robot as a blue disc with a line along its heading, and
each robot's goal as a blue ring with a cross. Optionally the first robot's map observations (the
sensor map and the pedestrian map's three channels) are drawn in a strip below, as in the rerun
recordings: occupancy grey, velocities blue (negative) to red (positive).

``"human"`` mode shows the same frames in a matplotlib window; it needs an interactive matplotlib
backend and a display (``DISPLAY`` or ``WAYLAND_DISPLAY`` set).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.state import WorldState
from pedsimkit.viz import ROBOT_COLOR, map_channels, render_channel, scene_polygons, strategy_color

__all__ = ["FramePresenter", "HumanWindow", "TopDownRenderer", "display_available", "require_display", "tile_frames"]

U8Image = NDArray[np.uint8]

_BACKGROUND = (250, 250, 250)
_OBSTACLE = (70, 70, 70)
_WALL = (40, 40, 40)
_SHIFT = 4  # OpenCV fixed-point bits: positions are drawn to 1/16 px
_MARGIN = 0.5  # m of free space around the drawn extent


class TopDownRenderer:
    """Draws environment ``env`` of a batch state as an (H, W, 3) uint8 RGB image.

    Args:
        size_px: width and height of the scene square, pixels.
        show_maps: add a strip below with the first robot's map observations (needs
            ``observation`` in :meth:`draw`).

    The drawn extent is the room's bounds, or for open scenes the square around the scene's region,
    starts and goals; it is fixed per scene, so a video does not jump while an episode runs.
    """

    def __init__(self, size_px: int = 400, show_maps: bool = True) -> None:
        if size_px < 32:
            raise ValueError(f"render size must be >= 32 px, got {size_px}")
        self.size_px = int(size_px)
        self.show_maps = show_maps
        self._extent: dict[int, tuple[Any, tuple[float, float, float]]] = {}

    def _view(self, state: WorldState, env: int, scene: Any) -> tuple[float, float, float]:
        """(x0, y0, metres per pixel) of ``env``'s frame, computed once per scene."""
        cached = self._extent.get(env)
        if cached is not None and cached[0] is scene:
            return cached[1]
        bounds = state.obstacles.bounds[env]
        if np.all(np.isfinite(bounds)):
            x0, y0, x1, y1 = (float(v) for v in bounds)
        else:
            p, r = state.pedestrians, state.robots
            points = [p.position[env, p.valid[env]], p.goal[env, p.valid[env]]]
            points += [r.position[env, r.valid[env]], r.goal[env, r.valid[env]]]
            if scene is not None:
                rx0, ry0, rx1, ry1 = scene.region()
                points.append(np.array([[rx0, ry0], [rx1, ry1]]))
            xy = np.concatenate([np.asarray(q, dtype=np.float64).reshape(-1, 2) for q in points])
            x0, y0 = xy.min(axis=0) if len(xy) else (-5.0, -5.0)
            x1, y1 = xy.max(axis=0) if len(xy) else (5.0, 5.0)
        # A square view centred on the extent, with a margin.
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        half = max(x1 - x0, y1 - y0, 1.0) / 2 + _MARGIN
        view = (cx - half, cy - half, 2 * half / self.size_px)
        self._extent[env] = (scene, view)
        return view

    def draw(
        self,
        state: WorldState,
        env: int = 0,
        scene: Any = None,
        observation: Mapping[str, NDArray[np.float32]] | None = None,
        observation_ranges: Mapping[str, tuple[float, float]] | None = None,
    ) -> U8Image:
        """The frame of environment ``env``.

        Args:
            state: the batch state (positions in m, world frame).
            env: which environment.
            scene: the environment's scene object; a new one resets the cached view extent.
            observation: the first robot's observation of this environment, {key: (C, H, W) or (D,)};
                its maps are drawn below when ``show_maps`` is on.
            observation_ranges: {key: (low, high)} of the observation space, for the map colours.

        Returns:
            (S, S, 3) uint8 RGB, or (S + S/4 * rows, S, 3) with the map strip.
        """
        s = self.size_px
        x0, y0, mpp = self._view(state, env, scene)
        image = np.empty((s, s, 3), np.uint8)
        image[:] = _BACKGROUND
        scale = (1 << _SHIFT) / mpp

        def px(xy: NDArray[np.float64]) -> NDArray[np.int32]:
            xy = np.asarray(xy, dtype=np.float64)
            u = (xy[..., 0] - x0) * scale
            v = (s * mpp - (xy[..., 1] - y0)) * scale  # +y up
            return np.stack([u, v], axis=-1).round().astype(np.int32)

        def radius_px(r: float) -> int:
            return max(round(r * scale), 1 << _SHIFT)

        o = state.obstacles
        for poly in scene_polygons(state, env):
            cv2.fillPoly(image, [px(poly)], _OBSTACLE, cv2.LINE_AA, _SHIFT)
        for cx, cy, cr in o.circles[env, o.circle_valid[env]]:
            cv2.circle(image, tuple(px(np.array([cx, cy]))), radius_px(cr), _OBSTACLE, -1, cv2.LINE_AA, _SHIFT)
        bounds = o.bounds[env]
        if np.all(np.isfinite(bounds)):
            bx0, by0, bx1, by1 = bounds
            wall = px(np.array([[bx0, by0], [bx1, by0], [bx1, by1], [bx0, by1]]))
            cv2.polylines(image, [wall], True, _WALL, 2, cv2.LINE_AA, _SHIFT)

        p = state.pedestrians
        names = state.strategy_names
        for i in np.flatnonzero(p.valid[env]):
            k = int(p.strategy[env, i])
            color = strategy_color(names[k]) if 0 <= k < len(names) else (120, 120, 120)
            centre = px(p.position[env, i])
            cv2.circle(image, tuple(centre), radius_px(p.radius[env, i]), color, -1, cv2.LINE_AA, _SHIFT)
            cv2.circle(image, tuple(centre), radius_px(p.radius[env, i]), (0, 0, 0), 1, cv2.LINE_AA, _SHIFT)
            tip = px(p.position[env, i] + p.velocity[env, i])  # 1 m per m/s
            cv2.line(image, tuple(centre), tuple(tip), (0, 0, 0), 1, cv2.LINE_AA, _SHIFT)

        robots = state.robots
        for slot in np.flatnonzero(robots.valid[env]):
            goal = px(robots.goal[env, slot])
            cv2.circle(image, tuple(goal), radius_px(0.25), ROBOT_COLOR, 2, cv2.LINE_AA, _SHIFT)
            cv2.drawMarker(image, tuple(goal >> _SHIFT), ROBOT_COLOR, cv2.MARKER_CROSS, 8, 1, cv2.LINE_AA)
            if not robots.active[env, slot]:
                continue  # parked: finished and out of the scene
            centre = px(robots.position[env, slot])
            cv2.circle(image, tuple(centre), radius_px(robots.radius[env, slot]), ROBOT_COLOR, -1, cv2.LINE_AA, _SHIFT)
            heading = robots.heading[env, slot]
            ahead = robots.position[env, slot] + 2.0 * robots.radius[env, slot] * np.array(
                [np.cos(heading), np.sin(heading)]
            )
            cv2.line(image, tuple(centre), tuple(px(ahead)), (0, 0, 0), 2, cv2.LINE_AA, _SHIFT)

        if self.show_maps and observation is not None:
            strip = self._map_strip(observation, observation_ranges or {})
            if strip is not None:
                image = np.concatenate([image, strip], axis=0)
        return image

    def _map_strip(
        self, observation: Mapping[str, NDArray[np.float32]], ranges: Mapping[str, tuple[float, float]]
    ) -> U8Image | None:
        """Every map channel of the observation as a square tile, four per row, labelled."""
        tiles: list[U8Image] = []
        side = self.size_px // 4
        for key, value in observation.items():
            arr = np.asarray(value)
            low, high = ranges.get(key, (0.0, 1.0))
            styles = map_channels(key, arr.shape, low, high)
            if styles is None:
                continue
            channels = arr if arr.ndim == 3 else arr[None]
            for channel, style in zip(channels, styles, strict=True):
                picture = render_channel(channel, style)
                if picture.ndim == 2:
                    picture = np.repeat(picture[..., None], 3, axis=2)
                tile = np.asarray(cv2.resize(picture, (side, side), interpolation=cv2.INTER_NEAREST), np.uint8)
                label = f"{key.removesuffix('_map')}/{style.name[:3]}"
                cv2.putText(tile, label, (2, 11), cv2.FONT_HERSHEY_PLAIN, 0.8, (255, 128, 0), 1, cv2.LINE_AA)
                tiles.append(tile)
        if not tiles:
            return None
        while len(tiles) % 4:
            tiles.append(np.full((side, side, 3), 255, np.uint8))
        rows = [np.concatenate(tiles[i : i + 4], axis=1) for i in range(0, len(tiles), 4)]
        strip = np.concatenate(rows, axis=0)
        if strip.shape[1] != self.size_px:  # size_px not a multiple of 4
            strip = np.pad(strip, ((0, 0), (0, self.size_px - strip.shape[1]), (0, 0)), constant_values=255)
        return strip


def tile_frames(frames: Sequence[U8Image], columns: int | None = None) -> U8Image:
    """Frames of equal shape (H, W, 3) in a grid, row by row; empty cells white."""
    n = len(frames)
    columns = columns or int(np.ceil(np.sqrt(n)))
    rows = int(np.ceil(n / columns))
    h, w, c = frames[0].shape
    grid = np.full((rows * h, columns * w, c), 255, np.uint8)
    for i, frame in enumerate(frames):
        grid[(i // columns) * h : (i // columns + 1) * h, (i % columns) * w : (i % columns + 1) * w] = frame
    return grid


def display_available() -> bool:
    """Whether a window can be shown: a display is set and matplotlib has an interactive backend."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return False
    try:
        # matplotlib loads only for a window (render_mode "human")
        import matplotlib.pyplot as plt

        backend = plt.get_backend()  # resolves matplotlib's default: an interactive one where it can start
    except (ImportError, RuntimeError):
        return False
    return backend.lower() not in {"agg", "pdf", "svg", "ps", "cairo", "template"}


def require_display() -> None:
    """Raise ``gymnasium.error.DependencyNotInstalled`` when no window can be shown."""
    if not display_available():
        # gymnasium is needed only to raise its error type
        import gymnasium as gym

        raise gym.error.DependencyNotInstalled(
            'render_mode="human" needs a display (DISPLAY or WAYLAND_DISPLAY) and an interactive '
            'matplotlib backend (e.g. TkAgg); use render_mode="rgb_array" without one'
        )


class HumanWindow:
    """A matplotlib window that shows frames at ``fps`` (Gymnasium's ``"human"`` render mode).

    Raises:
        gymnasium.error.DependencyNotInstalled: no display or no interactive matplotlib backend.
    """

    def __init__(self, fps: float, title: str = "pedsimkit") -> None:
        require_display()
        # matplotlib loads only for a window (render_mode "human")
        import matplotlib.pyplot as plt

        self._plt = plt
        self.fps = fps
        self._figure: Any = plt.figure(title)
        self._axes = self._figure.add_axes((0, 0, 1, 1))
        self._axes.set_axis_off()
        self._image: Any = None

    def show(self, frame: U8Image) -> None:
        """Draw ``frame`` (H, W, 3) uint8 and wait one frame period."""
        if self._image is None or self._image.get_array().shape != frame.shape:
            self._axes.clear()
            self._axes.set_axis_off()
            self._image = self._axes.imshow(frame)
        else:
            self._image.set_data(frame)
        self._plt.pause(1.0 / self.fps)

    def close(self) -> None:
        """Close the window (safe to call twice)."""
        if self._figure is not None:
            self._plt.close(self._figure)
            self._figure = None


class FramePresenter:
    """What ``render()`` does with a frame: return it (``"rgb_array"``) or show it in a window
    opened on first use (``"human"``)."""

    def __init__(self, render_mode: str | None, fps: float) -> None:
        self.render_mode = render_mode
        self.fps = fps
        self._window: HumanWindow | None = None

    def present(self, frame: U8Image) -> U8Image | None:
        """``frame`` in ``"rgb_array"`` mode; None after showing it in ``"human"`` mode."""
        if self.render_mode == "rgb_array":
            return frame
        if self._window is None:
            self._window = HumanWindow(self.fps)
        self._window.show(frame)
        return None

    def close(self) -> None:
        """Close the window, if one is open (safe to call twice)."""
        if self._window is not None:
            self._window.close()
            self._window = None
