"""What one environment looks like in a frame: obstacles, agents, trails, scans, debug arrows.

The world is drawn in rerun's 3-D view, looking straight down: rerun's 2-D views draw +y downwards
and cannot be flipped (rerun issue #1387), which would mirror every scene. Everything lies on or
just above the z = 0 plane at fixed heights (``Z``), so layers never hide each other; x and y are
the world frame's, in metres.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from pedsimkit.core.behavior import Behavior
from pedsimkit.core.state import WorldState
from pedsimkit.viz.colors import ROBOT_COLOR, pack_rgba, strategy_color

__all__ = ["Trails", "Z", "debug_arrows", "log_scene", "scene_polygons"]

FloatArray = NDArray[np.float64]
F32 = NDArray[np.float32]

Z = {
    "obstacle": 0.3,  # height of extruded obstacles, m
    "trail": 0.005,
    "pedestrian": 0.05,  # disc thickness
    "leg": 0.1,
    "robot": 0.15,
    "scan": 0.12,
    "arrow": 0.2,
    "goal": 0.01,
    "event": 0.25,
}
"""Heights (m) at which the layers are drawn."""

_OBSTACLE_COLOR = pack_rgba((70, 70, 70))
_WALL_COLOR = pack_rgba((40, 40, 40))


def xyz(xy: NDArray[Any], z: float) -> F32:
    """(..., 2) points -> (..., 3) float32 at height z."""
    out = np.empty((*xy.shape[:-1], 3), dtype=np.float32)
    out[..., :2] = xy
    out[..., 2] = z
    return out


def scene_polygons(state: WorldState, env: int) -> list[FloatArray]:
    """The polygons of environment ``env``, each (K, 2) m, world frame, counter-clockwise."""
    o = state.obstacles
    ids = o.polygon_id[env]
    valid = o.vertex_valid[env]
    return [o.vertices[env, valid & (ids == k)] for k in np.unique(ids[valid])]


def log_scene(stream: rr.RecordingStream, root: str, state: WorldState, env: int) -> None:
    """Log the static geometry of ``env`` (bounds, polygons, circles) at the stream's current time.

    Entities that a scene lacks are cleared, so nothing of an earlier scene lingers.
    """
    o = state.obstacles
    base = f"{root}/world"
    bounds = o.bounds[env]
    if np.all(np.isfinite(bounds)):
        x0, y0, x1, y1 = bounds
        wall = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]])
        stream.log(f"{base}/bounds", rr.LineStrips3D([xyz(wall, 0.0)], radii=0.03, colors=_WALL_COLOR))
    else:
        stream.log(f"{base}/bounds", rr.Clear(recursive=False))
    polygons = scene_polygons(state, env)
    if polygons:
        # Convex polygons: a triangle fan from each polygon's first vertex is a valid triangulation.
        vertices, triangles, start = [], [], 0
        for poly in polygons:
            k = len(poly)
            vertices.append(xyz(poly, Z["obstacle"]))
            fan = np.arange(1, k - 1)
            triangles.append(np.stack([np.zeros(k - 2, np.int64), fan, fan + 1], axis=1) + start)
            start += k
        stream.log(
            f"{base}/obstacles/polygons",
            rr.Mesh3D(
                vertex_positions=np.concatenate(vertices),
                triangle_indices=np.concatenate(triangles).astype(np.uint32),
                albedo_factor=int(_OBSTACLE_COLOR),
            ),
        )
        outlines = [xyz(np.concatenate([p, p[:1]]), Z["obstacle"]) for p in polygons]
        stream.log(f"{base}/obstacles/outlines", rr.LineStrips3D(outlines, radii=0.02, colors=_WALL_COLOR))
    else:
        stream.log(f"{base}/obstacles/polygons", rr.Clear(recursive=False))
        stream.log(f"{base}/obstacles/outlines", rr.Clear(recursive=False))
    circles = o.circles[env, o.circle_valid[env]]
    if len(circles):
        stream.log(
            f"{base}/obstacles/circles",
            rr.Cylinders3D(
                centers=xyz(circles[:, :2], Z["obstacle"] / 2),
                radii=circles[:, 2].astype(np.float32),
                lengths=np.full(len(circles), Z["obstacle"], np.float32),
                colors=_OBSTACLE_COLOR,
            ),
        )
    else:
        stream.log(f"{base}/obstacles/circles", rr.Clear(recursive=False))


class Trails:
    """Growing line strips of ``count`` agents, sampled every ``stride`` frames.

    A trail gains a point on every ``stride``-th frame while its agent is in the scene, and also
    on the frame the agent enters (its start) and the frame it leaves (where it stopped). Only
    frames that add a point produce a new row, so between samples the viewer keeps showing the
    last strip: it ends at most ``stride - 1`` frames behind the agent's disc. At most
    ``max_points`` points are kept per agent; a full trail drops its oldest half.

    Attributes:
        points: (count, max_points + 1, 3) float32, m, world frame.
        length: (count,) points per agent.
    """

    def __init__(self, count: int, max_points: int, stride: int, z: float) -> None:
        self.max_points = max(int(max_points), 2)
        self.stride = max(int(stride), 1)
        self.points = np.zeros((count, self.max_points + 1, 3), dtype=np.float32)
        self.points[..., 2] = z
        self.length = np.zeros(count, dtype=np.int64)
        self._moving = np.zeros(count, dtype=bool)

    def restart(self, mask: NDArray[np.bool_]) -> None:
        """Empty the trails of the agents in ``mask`` (count,); their next point starts a new trail."""
        self.length[mask] = 0
        self._moving[mask] = False

    def update(
        self, xy: FloatArray, moving: NDArray[np.bool_], frame: int
    ) -> tuple[F32, NDArray[np.int64], NDArray[np.int64]] | None:
        """Take this frame's positions; return the strips when a point was added, else None.

        Args:
            xy: (count, 2) m, world frame.
            moving: (count,) bool; agents in the scene (their trails grow).
            frame: the frame number; every ``stride``-th frame is a sample.

        Returns:
            (points (P, 3) float32, lengths (S,) int64, agent index of each strip (S,)) of the
            strips with at least two points, in agent order; None when nothing changed.
        """
        sample = frame % self.stride == 0
        if not sample and np.array_equal(moving, self._moving):
            return None  # most frames: no sample, nobody entered or left
        entered = moving & ~self._moving
        left = self._moving & ~moving
        add = entered | left | (moving if sample else False)
        self._moving = moving.copy()
        if not np.any(add):
            return None
        keep = self.max_points // 2
        for a in np.nonzero(add & (self.length >= self.max_points))[0]:  # rare: once per max_points / 2
            self.points[a, :keep] = self.points[a, self.max_points - keep : self.max_points]
            self.length[a] = keep
        rows = np.nonzero(add)[0]
        self.points[rows, self.length[rows], :2] = xy[rows]
        self.length[rows] += 1
        shown = self.length >= 2
        mask = (np.arange(self.max_points + 1)[None, :] < self.length[:, None]) & shown[:, None]
        return self.points[mask], self.length[shown], np.nonzero(shown)[0]


def debug_arrows(
    behaviors: Mapping[str, Behavior], state: WorldState, env: int, force_scale: float
) -> dict[str, tuple[FloatArray, FloatArray]]:
    """Arrows from every behaviour's ``debug_info()`` vectors of environment ``env``.

    Every (E, N, 2) entry becomes arrows at the positions of the pedestrians that behaviour drives;
    entries of other shapes (counts, flags) are skipped. Keys naming a velocity are drawn at 1 m per
    m/s, all others (forces, accelerations) at ``force_scale`` m per unit.

    Returns:
        {key: (origins (n, 2), vectors (n, 2))} float64, m, world frame.
    """
    p = state.pedestrians
    out: dict[str, tuple[FloatArray, FloatArray]] = {}
    for name, behavior in behaviors.items():
        info = behavior.debug_info()
        if not info:
            continue
        mine = state.strategy_mask(name)[env]
        origins = p.position[env, mine]
        for key, value in info.items():
            arr = np.asarray(value)
            if arr.ndim != 3 or arr.shape[-1] != 2 or arr.shape[:2] != p.valid.shape:
                continue
            scale = 1.0 if "velocity" in key else force_scale
            out[key] = (origins, arr[env, mine] * scale)
    return out


def robot_color_rgba(alpha: int = 255) -> np.uint32:
    """The robot colour, packed."""
    return np.uint32(pack_rgba(ROBOT_COLOR, alpha))


def strategy_colors(names: list[str], alpha: int = 255) -> NDArray[np.uint32]:
    """(S,) packed colours of the strategies ``names``."""
    return pack_rgba(np.array([strategy_color(n) for n in names], dtype=np.uint32).reshape(-1, 3), alpha)
