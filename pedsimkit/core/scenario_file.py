"""Scenario files (YAML): one scene, metres and seconds (format in docs/scenario-format.md).

Example::

    dt: 0.1
    obstacles:
      - [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]]
    pedestrians:
      - {position: [-4.0, 0.0], goal: [4.0, 0.0], behavior: orca}
    robots:
      - {position: [0.0, -4.0], goal: [0.0, 4.0], heading: 1.5708}
    behaviors:
      orca: {neighbor_dist: 10.0, max_neighbors: 10, time_horizon: 5.0, time_horizon_obst: 5.0}

For large crowds ``pedestrians`` may name a table file instead (``pedestrians: crowd.csv``, or
``.npz``, relative to the scenario file; :mod:`pedsimkit.core.pedestrian_table`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from pedsimkit._inputs import MAX_SCENARIO_BYTES, load_yaml_text, read_input_text
from pedsimkit.core.behavior_choice import check_behavior_name, check_behavior_params
from pedsimkit.core.pedestrian_table import read_pedestrian_table
from pedsimkit.core.scene import (
    DEFAULT_PEDESTRIAN_MAX_SPEED,
    DEFAULT_PEDESTRIAN_RADIUS,
    DEFAULT_ROBOT_RADIUS,
    PedestrianSpec,
    RobotSpec,
    Scene,
)
from pedsimkit.core.state import GoalMode
from pedsimkit.errors import ConfigError, PedsimkitError, ScenarioError

__all__ = ["ScenarioFile", "load_scenario_file", "parse_scenario"]

Coordinate = Annotated[float, Field(ge=-1e6, le=1e6)]
"""A position in m: finite, within 1000 km of the origin (1e308 would overflow every distance)."""
Point = tuple[Coordinate, Coordinate]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=False, allow_inf_nan=False)


class PedestrianEntry(_Strict):
    position: Point
    goal: Point
    behavior: str = "orca"
    radius: float = Field(DEFAULT_PEDESTRIAN_RADIUS, gt=0)
    max_speed: float = Field(DEFAULT_PEDESTRIAN_MAX_SPEED, gt=0)
    velocity: Point = (0.0, 0.0)
    on_goal: Literal["stop", "return", "new_goal"] = "stop"
    appear_time: float = Field(0.0, ge=0)
    leave_time: float = Field(float("inf"), gt=0, allow_inf_nan=True)


class RobotEntry(_Strict):
    position: Point
    goal: Point
    heading: float = 0.0
    radius: float = Field(DEFAULT_ROBOT_RADIUS, gt=0)
    goal_heading: float | None = None


class CircleEntry(_Strict):
    center: Point
    radius: float = Field(gt=0)


class ScenarioFile(_Strict):
    """Schema of a scenario file; every field but ``pedestrians`` is optional."""

    dt: float = Field(0.1, gt=0, le=10.0)
    bounds: tuple[float, float, float, float] | None = None
    obstacles: list[list[Point]] = Field(default_factory=list)
    circles: list[CircleEntry] = Field(default_factory=list)
    pedestrians: list[PedestrianEntry]
    robots: list[RobotEntry] = Field(default_factory=list)
    behaviors: dict[str, dict[str, Any]] = Field(default_factory=dict)
    goal_region: tuple[float, float, float, float] | None = None
    min_goal_distance: float = Field(3.0, ge=0)


def _location(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "<root>"


def parse_scenario(data: Any, source: str) -> tuple[Scene, float]:
    """Validate parsed YAML ``data`` into a scene and its time step.

    Raises:
        ScenarioError: ``"<source>: <field>: <problem>"``.
    """
    if not isinstance(data, dict):
        raise ScenarioError(
            f"{source}: a scenario file is a mapping with at least `pedestrians`, got {type(data).__name__}"
        )
    table = data.get("pedestrians")
    if isinstance(table, str):  # a pedestrian table file, read after the rest is valid
        if Path(table).suffix.lower() not in (".csv", ".npz"):  # named here: "" would be the scenario's directory
            raise ScenarioError(f"{source}: pedestrians: a pedestrian table is a .csv or .npz file, got {table!r}")
        data = {**data, "pedestrians": []}
    try:
        parsed = ScenarioFile.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        got = err.get("input")
        shown = "" if isinstance(got, dict | list) else f" (got {got!r})"
        more = f" (and {len(exc.errors()) - 1} more problems)" if len(exc.errors()) > 1 else ""
        raise ScenarioError(f"{source}: {_location(err['loc'])}: {err['msg']}{shown}{more}") from None
    # Every section is checked, used or not: a misspelt name or key would otherwise be ignored silently.
    try:
        check_behavior_params(parsed.behaviors)
    except ConfigError as exc:
        raise ScenarioError(f"{source}: behaviors.{exc}") from None
    if isinstance(table, str):
        table_path = Path(table) if Path(table).is_absolute() else Path(source).parent / table
        pedestrians = read_pedestrian_table(table_path, shown=str(table_path))
    else:
        pedestrians = [
            PedestrianSpec(
                p.position,
                p.goal,
                p.behavior,
                p.radius,
                p.max_speed,
                p.velocity,
                GoalMode[p.on_goal.upper()],
                p.appear_time,
                p.leave_time,
            )
            for p in parsed.pedestrians
        ]
    _check_pedestrian_behaviors(pedestrians, source)
    scene = Scene(
        name=Path(source).stem,
        pedestrians=pedestrians,
        robots=[RobotSpec(r.position, r.goal, r.heading, r.radius, r.goal_heading) for r in parsed.robots],
        polygons=[np.asarray(poly, dtype=np.float64) for poly in parsed.obstacles],
        circles=[(c.center[0], c.center[1], c.radius) for c in parsed.circles],
        bounds=parsed.bounds,
        goal_region=parsed.goal_region,
        min_goal_distance=parsed.min_goal_distance,
        behavior_params=parsed.behaviors,
    )
    scene.validate(source)
    return scene, parsed.dt


def _check_pedestrian_behaviors(pedestrians: list[PedestrianSpec], source: str) -> None:
    """Each strategy named by a pedestrian is registered; the error names the first pedestrian using it."""
    first_use: dict[str, int] = {}
    for index, ped in enumerate(pedestrians):
        first_use.setdefault(ped.behavior, index)
    for name, index in first_use.items():
        try:
            check_behavior_name(name)
        except PedsimkitError as exc:
            raise ScenarioError(f"{source}: pedestrians[{index}].behavior: {exc}") from None


def load_scenario_file(path: str | Path) -> tuple[Scene, float]:
    """Read and validate a scenario file; returns (scene, dt in s).

    Raises:
        ScenarioError: unreadable file, YAML syntax error, or an invalid field (named).
    """
    path = Path(path)
    # A regular file of bounded size (no FIFO, no /dev/urandom), nesting and duplicate keys checked;
    # libyaml when installed, PyYAML's own wording for errors (pedsimkit/_inputs.py).
    text = read_input_text(path, "scenario file", MAX_SCENARIO_BYTES, ScenarioError)
    return parse_scenario(load_yaml_text(text, str(path), ScenarioError), str(path))
