"""Small hand-built worlds for the sensor tests (imported by the test modules beside it)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pedsimkit.core import World
from pedsimkit.core.scene import PedestrianSpec, RobotSpec, Scene


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    """Axis-aligned rectangle as a counter-clockwise polygon (4, 2), m."""
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)


def scene(
    robots: Sequence[tuple[tuple[float, float], float]] = (((0.0, 0.0), 0.0),),
    pedestrians: Sequence[tuple[tuple[float, float], tuple[float, float]]] = (),
    polygons: Sequence[np.ndarray] = (),
    circles: Sequence[tuple[float, float, float]] = (),
    bounds: tuple[float, float, float, float] | None = None,
) -> Scene:
    """A scene of robots ((x, y), heading) with goals 3 m ahead, static pedestrians ((x, y), goal)."""
    s = Scene(polygons=list(polygons), circles=list(circles), bounds=bounds, name="test")
    for pos, heading in robots:
        goal = (pos[0] + 3.0 * np.cos(heading), pos[1] + 3.0 * np.sin(heading))
        s.robots.append(RobotSpec(pos, goal, heading=heading, radius=0.17))
    for pos, goal in pedestrians:
        s.pedestrians.append(PedestrianSpec(pos, goal, "static"))
    return s


def world(*scenes: Scene, seed: int = 0, rngs: list[np.random.Generator] | None = None) -> World:
    return World(list(scenes), seed=seed, rngs=rngs)
