"""Trajectory pictures of one episode, drawn like the paper's Fig. 4 (matplotlib, Agg, no display).

The robot's path is a trail of blue dots, every pedestrian's a trail of dots in its strategy's
colour (:func:`~pedsimkit.viz.colors.strategy_color`); dots grow more opaque with time, so the
direction of travel reads from the picture. Obstacles are black, the room's walls a black frame;
robot starts are blue squares and goals blue numbered circles, pedestrian starts small triangles
and goals crosses.
"""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon, Rectangle
from numpy.typing import NDArray

from pedsimkit.core.state import WorldState
from pedsimkit.errors import ConfigError
from pedsimkit.viz._layers import scene_polygons
from pedsimkit.viz.colors import ROBOT_COLOR, strategy_color

__all__ = ["EpisodeTrace", "draw_trajectories", "publish", "save_trajectory_png"]

FloatArray = NDArray[np.float64]


def _rgb(color: tuple[int, int, int]) -> tuple[float, float, float]:
    return (color[0] / 255, color[1] / 255, color[2] / 255)


class EpisodeTrace:
    """Positions of one environment over an episode, with its obstacles, for pictures.

    Create it from the state at the start and :meth:`add` the state after every step, or build it
    from recorded arrays with :meth:`from_positions`.

    Args:
        state: the batch state at the episode's start (its geometry and strategies are kept).
        env: the environment to trace.

    Attributes:
        strategies: (N,) strategy name per pedestrian slot ("" for padding).
        polygons: obstacle polygons, each (K, 2) m, world frame.
        circles: (C, 3) obstacle circles (x, y, radius), m.
        bounds: (x_min, y_min, x_max, y_max) m of the room, or None.
        robot_goal: (R, 2) m, the robots' goals (updated by :meth:`add`).
        pedestrian_goal: (N, 2) m, the pedestrians' goals at the start.
        dt: the time step, s.
    """

    def __init__(self, state: WorldState, env: int = 0) -> None:
        if not 0 <= env < state.num_envs:
            raise ConfigError(f"trace: env {env} is not in the batch of {state.num_envs} environments")
        self.env = env
        p, o = state.pedestrians, state.obstacles
        names = state.strategy_names
        self.strategies = [
            names[s] if p.valid[env, i] and 0 <= s < len(names) else "" for i, s in enumerate(p.strategy[env])
        ]
        self.polygons = scene_polygons(state, env)
        self.circles = o.circles[env, o.circle_valid[env]].copy()
        b = o.bounds[env]
        self.bounds = tuple(float(v) for v in b) if np.all(np.isfinite(b)) else None
        self.pedestrian_goal = p.goal[env].copy()
        self.robot_goal = state.robots.goal[env].copy()
        self.dt = float(state.dt)
        self._peds: list[FloatArray] = []
        self._robots: list[FloatArray] = []
        self.add(state)

    def add(self, state: WorldState) -> None:
        """Append the positions of one frame (pedestrians and robots not in the scene become NaN)."""
        e = self.env
        p, r = state.pedestrians, state.robots
        self._peds.append(np.where(p.valid[e][:, None], p.position[e], np.nan))
        self._robots.append(np.where(r.present[e][:, None], r.position[e], np.nan))
        self.robot_goal = np.where(r.valid[e][:, None], r.goal[e], self.robot_goal)

    @classmethod
    def from_positions(
        cls, state: WorldState, pedestrian_xy: FloatArray, robot_xy: FloatArray, env: int = 0
    ) -> EpisodeTrace:
        """A trace from recorded positions, with the geometry and strategies of ``state``.

        Args:
            state: a state of the episode (obstacles, strategies, goals are read).
            pedestrian_xy: (T, N', 2) m, world frame, N' <= N pedestrian slots (NaN: absent).
            robot_xy: (T, R', 2) m, world frame.
            env: the environment whose geometry to use.
        """
        trace = cls(state, env)
        trace._peds = list(np.asarray(pedestrian_xy, dtype=np.float64))
        trace._robots = list(np.asarray(robot_xy, dtype=np.float64))
        trace.strategies = trace.strategies[: np.asarray(pedestrian_xy).shape[1]]
        return trace

    @property
    def pedestrian_xy(self) -> FloatArray:
        """(T, N, 2) m, world frame; NaN where a pedestrian was not in the scene."""
        return np.stack(self._peds) if self._peds else np.zeros((0, len(self.strategies), 2))

    @property
    def robot_xy(self) -> FloatArray:
        """(T, R, 2) m, world frame; NaN where a robot was not in the scene."""
        return np.stack(self._robots) if self._robots else np.zeros((0, len(self.robot_goal), 2))

    @property
    def steps(self) -> int:
        """T, the number of frames."""
        return len(self._peds)


def draw_trajectories(ax: Axes, trace: EpisodeTrace, *, dot_every: int = 1, title: str | None = None) -> None:
    """Draw ``trace`` onto ``ax`` (see the module docstring); every ``dot_every``-th frame gets a dot."""
    if dot_every < 1:
        raise ConfigError(f"dot_every must be >= 1, got {dot_every}")
    ax.set_aspect("equal")
    if trace.bounds is not None:
        x0, y0, x1, y1 = trace.bounds
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, edgecolor="black", linewidth=2.0))
    for poly in trace.polygons:
        ax.add_patch(Polygon(poly, closed=True, facecolor="black", edgecolor="black"))
    for x, y, radius in trace.circles:
        ax.add_patch(Circle((x, y), radius, facecolor="black", edgecolor="black"))
    peds = trace.pedestrian_xy[::dot_every]
    robots = trace.robot_xy[::dot_every]
    t = peds.shape[0]
    alpha = np.linspace(0.25, 1.0, t) if t else np.zeros(0)
    seen: dict[str, tuple[float, float, float]] = {}
    for i, name in enumerate(trace.strategies):
        if not name:
            continue
        color = _rgb(strategy_color(name))
        seen.setdefault(name, color)
        _dots(ax, peds[:, i], color, alpha, size=9.0)
        start = _first_finite(trace.pedestrian_xy[:, i])
        if start is not None:
            ax.plot(*start, marker="^", color=color, markersize=6, markeredgecolor="black", markeredgewidth=0.5)
        ax.plot(*trace.pedestrian_goal[i], marker="x", color=color, markersize=6)
    blue = _rgb(ROBOT_COLOR)
    for k in range(robots.shape[1]):
        start = _first_finite(trace.robot_xy[:, k])
        if start is None:
            continue
        _dots(ax, robots[:, k], blue, alpha, size=16.0)
        ax.plot(*start, marker="s", color=blue, markersize=8, markeredgecolor="black", markeredgewidth=0.6)
        gx, gy = trace.robot_goal[k]
        ax.add_patch(Circle((gx, gy), 0.25, fill=False, edgecolor=blue, linewidth=1.8))
        ax.text(gx, gy, str(k), color=blue, ha="center", va="center", fontsize=8, fontweight="bold")
    handles = [Line2D([], [], linestyle="", marker="o", color=blue, label="robot")]
    handles += [Line2D([], [], linestyle="", marker="o", color=c, label=n) for n, c in seen.items()]
    ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.85)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title)
    lo, hi = _extent(trace)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])


def save_trajectory_png(
    trace: EpisodeTrace,
    path: str | Path,
    *,
    size_px: int = 800,
    dpi: int = 100,
    dot_every: int = 2,
    title: str | None = None,
) -> Path:
    """Write ``trace`` as a square PNG of ``size_px`` x ``size_px`` pixels; return the path.

    The file appears whole or not at all (written through a temporary file in its directory).

    Raises:
        ConfigError: the directory does not exist, or ``size_px`` / ``dpi`` are not positive.
    """
    path = Path(path)
    if size_px < 16 or dpi < 10:
        raise ConfigError(f"PNG size must be >= 16 px and dpi >= 10 (got {size_px}, {dpi})")
    if not path.parent.is_dir():
        raise ConfigError(f"{path}: the directory {path.parent} does not exist")
    fig = Figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.1, 0.08, 0.86, 0.86))
    draw_trajectories(ax, trace, dot_every=dot_every, title=title)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(buffer.getvalue())
        publish(Path(tmp), path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def publish(tmp: Path, path: Path) -> None:
    """Move a finished temporary file onto ``path`` with ordinary permissions (mkstemp makes it 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, path)


def _dots(ax: Axes, xy: FloatArray, color: tuple[float, float, float], alpha: FloatArray, size: float) -> None:
    ok = np.all(np.isfinite(xy), axis=-1)
    if not ok.any():
        return
    rgba = np.zeros((int(ok.sum()), 4))
    rgba[:, :3] = color
    rgba[:, 3] = alpha[ok]
    ax.scatter(xy[ok, 0], xy[ok, 1], s=size, c=rgba, linewidths=0)


def _first_finite(xy: FloatArray) -> FloatArray | None:
    ok = np.nonzero(np.all(np.isfinite(xy), axis=-1))[0]
    return xy[ok[0]] if len(ok) else None


def _extent(trace: EpisodeTrace) -> tuple[FloatArray, FloatArray]:
    """Lower-left and upper-right corners (m) showing the room or everything drawn, with a margin."""
    if trace.bounds is not None:
        x0, y0, x1, y1 = trace.bounds
        return np.array([x0, y0]) - 0.5, np.array([x1, y1]) + 0.5
    parts = [
        trace.pedestrian_xy.reshape(-1, 2),
        trace.robot_xy.reshape(-1, 2),
        trace.robot_goal,
        trace.pedestrian_goal[[bool(s) for s in trace.strategies]],
    ]
    parts += [p for p in trace.polygons]
    if len(trace.circles):
        parts.append(trace.circles[:, :2])
    pts = np.concatenate([p.reshape(-1, 2) for p in parts])
    pts = pts[np.all(np.isfinite(pts), axis=-1)]
    if len(pts) == 0:
        return np.array([-5.0, -5.0]), np.array([5.0, 5.0])
    return pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0
