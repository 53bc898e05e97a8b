"""The default rerun layout of a pedsimkit recording.

Per recorded environment: the top-down world view on the left; on the right each robot's maps in
a grid, its plots (action, reward, policy value) and bar chart (action distribution), and the
event log. Training curves, when logged, get a tab of their own.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import rerun.blueprint as rrb

__all__ = ["Layout", "default_blueprint"]


@dataclass(frozen=True)
class Layout:
    """What a recording holds, as far as the layout cares.

    Attributes:
        roots: entity root per recorded environment (``"env0"``).
        bounds: per root, (x_min, y_min, x_max, y_max) m of the scene, for the top-down camera.
        robots: per root, the robot slots that have panels.
        maps: per root, the map image entities below ``<root>/robot<r>/`` (``"ped_map/vx"``).
        policy: whether action distributions are logged.
        training: whether training curves (``/train``) are logged.
    """

    roots: tuple[str, ...]
    bounds: tuple[tuple[float, float, float, float], ...]
    robots: tuple[tuple[int, ...], ...]
    maps: tuple[tuple[str, ...], ...] = field(default=())
    policy: bool = False
    training: bool = False


def _world_view(root: str, bounds: tuple[float, float, float, float]) -> rrb.Spatial3DView:
    x0, y0, x1, y1 = bounds
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    height = 1.2 * max(x1 - x0, y1 - y0, 4.0)
    return rrb.Spatial3DView(
        origin=f"/{root}/world",
        name=f"{root} world",
        # Straight down on the scene, +y up on screen, +x to the right.
        eye_controls=rrb.EyeControls3D(position=(cx, cy, height), look_target=(cx, cy, 0.0), eye_up=(0.0, 1.0, 0.0)),
        line_grid=rrb.LineGrid3D(visible=True, spacing=1.0),
    )


def _robot_panel(root: str, robot: int, maps: tuple[str, ...], policy: bool) -> rrb.Vertical:
    base = f"/{root}/robot{robot}"
    parts: list[rrb.Container | rrb.View] = []
    if maps:
        parts.append(
            rrb.Grid(
                *[rrb.Spatial2DView(origin=f"{base}/{m}", name=m) for m in maps],
                grid_columns=min(len(maps), 4),
            )
        )
    parts.append(rrb.TimeSeriesView(origin=f"{base}/action", name=f"robot {robot}: v, w"))
    parts.append(
        rrb.TimeSeriesView(
            origin=base,
            contents=["$origin/reward", "$origin/reward_terms", "$origin/policy/value"],
            name="reward, value",
        )
    )
    if policy:
        parts.append(rrb.BarChartView(origin=f"{base}/policy/action_probs", name="action distribution"))
    return rrb.Vertical(*parts, name=f"robot {robot}")


def default_blueprint(layout: Layout) -> rrb.Blueprint:
    """The layout described in the module docstring."""
    tabs: list[rrb.Container | rrb.View] = []
    maps = layout.maps or tuple(() for _ in layout.roots)
    for root, bounds, robots, root_maps in zip(layout.roots, layout.bounds, layout.robots, maps, strict=True):
        panels: list[rrb.Container | rrb.View] = [_robot_panel(root, r, root_maps, layout.policy) for r in robots]
        side = rrb.Vertical(
            rrb.Tabs(*panels)
            if len(panels) > 1
            else (panels[0] if panels else rrb.TextLogView(origin=f"/{root}/events")),
            rrb.TextLogView(origin=f"/{root}/events", name="events"),
            row_shares=[4, 1],
        )
        tabs.append(rrb.Horizontal(_world_view(root, bounds), side, column_shares=[3, 2], name=root))
    if layout.training:
        tabs.append(rrb.TimeSeriesView(origin="/train", name="training"))
    body = tabs[0] if len(tabs) == 1 else rrb.Tabs(*tabs)
    return rrb.Blueprint(body, collapse_panels=True)
