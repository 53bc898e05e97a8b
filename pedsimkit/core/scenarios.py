"""Scenario generators: seeded functions from a ``numpy.random.Generator`` to a :class:`Scene`.

Same generator state, same scene. Defaults follow the paper and, where it is silent, the authors'
own simulator (DRL-Navigation/img_env): an 11 m x 11 m walled room, robot starts and targets in
[2.5, 8.5]^2, obstacles in [1.5, 9.5]^2, circle radius in [1.8, 3.2] m (docs/scenario-format.md, "Generated scenarios").

Built-in scenarios: ``random``, ``circular``, ``robots-circular``, ``corridor``, ``empty``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from pedsimkit.core.geometry import rotate
from pedsimkit.core.plugins import format_validation_error
from pedsimkit.core.scene import (
    DEFAULT_PEDESTRIAN_MAX_SPEED,
    DEFAULT_PEDESTRIAN_RADIUS,
    DEFAULT_ROBOT_RADIUS,
    PedestrianSpec,
    RobotSpec,
    Scene,
)
from pedsimkit.core.state import GoalMode
from pedsimkit.errors import ConfigError, ScenarioError, did_you_mean

__all__ = [
    "SCENARIOS",
    "BehaviorChoice",
    "ScenarioParams",
    "StrategyMixture",
    "make_scene",
    "scenario_names",
]

BehaviorChoice = str | Mapping[str, float]
"""A strategy name (``"orca"``) or a mixture of strategy weights (``{"orca": 0.5, "sfm": 0.5}``)."""


class ScenarioParams(BaseModel):
    """Parameters of the generated scenarios; each scenario reads the ones it needs."""

    model_config = ConfigDict(extra="forbid")

    room_size: float = Field(11.0, gt=2.0, description="side of the square walled room, m")
    robots: int | None = Field(None, ge=0, description="robot count (scenario default when None)")
    pedestrians: int | None = Field(None, ge=0, description="pedestrian count (scenario default when None)")
    obstacles: int | None = Field(None, ge=0, description="static obstacle count (scenario default when None)")
    start_margin: float = Field(
        2.5, ge=0.0, description="robot/pedestrian starts and goals keep this far from the walls, m"
    )
    obstacle_margin: float = Field(1.5, ge=0.0, description="obstacle centres keep this far from the walls, m")
    min_start_goal_distance: float = Field(3.0, ge=0.0, description="start-goal distance at least, m")
    circle_radius: tuple[float, float] = Field((1.8, 3.2), description="circle radius range, m")
    obstacle_circle_radius: tuple[float, float] = Field((0.3, 0.9), description="circular obstacle radius range, m")
    box_size: tuple[float, float] = Field((0.9, 0.5), description="largest box obstacle half-extents (x, y), m")
    pedestrian_radius: float = Field(DEFAULT_PEDESTRIAN_RADIUS, gt=0)
    pedestrian_max_speed: float = Field(DEFAULT_PEDESTRIAN_MAX_SPEED, gt=0)
    robot_radius: float = Field(DEFAULT_ROBOT_RADIUS, gt=0)
    on_goal: GoalMode = Field(GoalMode.RETURN, description="what generated pedestrians do at their goal")
    clearance: float = Field(0.1, ge=0.0, description="extra gap between generated starts, m")
    corridor_width: float = Field(2.4, gt=0.5, description="corridor scenario width, m")
    corridor_length: float = Field(11.0, gt=2.0, description="corridor scenario length, m")
    goal_distance: tuple[float, float] = Field((1.5, 3.0), description="empty scenario: start-goal distance range, m")
    heading_noise: float = Field(
        math.pi,
        ge=0.0,
        le=math.pi,
        description="empty scenario: start heading = goal direction + U(-noise, noise), rad",
    )

    @field_validator("on_goal", mode="before")
    @classmethod
    def _goal_mode_by_name(cls, value: Any) -> Any:
        if isinstance(value, str):
            key = value.strip().upper().replace("-", "_")
            if key not in GoalMode.__members__:
                raise ValueError(f"must be one of {', '.join(m.lower() for m in GoalMode.__members__)}")
            return GoalMode[key]
        return value


@dataclass(frozen=True)
class StrategyMixture:
    """Draws a strategy per pedestrian from weights (a single name means weight 1)."""

    names: tuple[str, ...]
    weights: NDArray[np.float64]

    @classmethod
    def of(cls, choice: BehaviorChoice) -> StrategyMixture:
        """From a name or a ``{name: weight}`` mapping; weights must be >= 0 and not all zero."""
        if isinstance(choice, str):
            return cls((choice,), np.ones(1))
        names = tuple(choice)
        weights = np.asarray([float(choice[n]) for n in names], dtype=np.float64)
        if not names or np.any(weights < 0) or not np.isfinite(weights).all() or weights.sum() <= 0:
            raise ConfigError(f"strategy mixture {dict(choice)!r}: weights must be >= 0 and sum to > 0")
        return cls(names, weights / weights.sum())

    def draw(self, rng: np.random.Generator) -> str:
        """One strategy name (uses no randomness for a single strategy)."""
        if len(self.names) == 1:
            return self.names[0]
        return self.names[int(rng.choice(len(self.names), p=self.weights))]


def _pedestrian(
    start: NDArray[np.float64], goal: NDArray[np.float64], behavior: str, params: ScenarioParams
) -> PedestrianSpec:
    """A generated pedestrian with the scenario's radius, speed and goal mode."""
    return PedestrianSpec(
        tuple(start),
        tuple(goal),
        behavior,
        radius=params.pedestrian_radius,
        max_speed=params.pedestrian_max_speed,
        on_goal=params.on_goal,
    )


def _room(params: ScenarioParams) -> tuple[float, float, float, float]:
    return (0.0, 0.0, params.room_size, params.room_size)


def _draw_free(
    rng: np.random.Generator,
    scene: Scene,
    low: float,
    high: float,
    radius: float,
    others: list[tuple[NDArray[np.float64], float]],
    what: str,
    away_from: NDArray[np.float64] | None = None,
    min_distance: float = 0.0,
    tries: int = 500,
) -> NDArray[np.float64]:
    """Uniform point in [low, high]^2 clear of obstacles and ``others``; ScenarioError after ``tries``."""
    for _ in range(tries):
        point = rng.uniform(low, high, size=2)
        if away_from is not None and np.linalg.norm(point - away_from) < min_distance:
            continue
        if scene.is_free(point, radius, others):
            return point
    raise ScenarioError(
        f"scenario {scene.name!r}: could not place {what} after {tries} tries; the scene is too crowded"
    )


def _random_obstacles(rng: np.random.Generator, scene: Scene, params: ScenarioParams, count: int) -> None:
    low, high = params.obstacle_margin, params.room_size - params.obstacle_margin
    for _ in range(count):
        centre = rng.uniform(low, high, size=2)
        if rng.random() < 0.5:
            r = rng.uniform(*params.obstacle_circle_radius)
            scene.circles.append((float(centre[0]), float(centre[1]), float(r)))
        else:
            half = rng.uniform(0.2, 1.0, size=2) * np.asarray(params.box_size)
            corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64) * half
            scene.polygons.append(centre + rotate(corners, np.full(4, rng.uniform(-np.pi, np.pi))))


def random_scenario(rng: np.random.Generator, behavior: BehaviorChoice, params: ScenarioParams) -> Scene:
    """The paper's random scenario: 2 robots, 4 pedestrians, 4 static obstacles, random starts and goals."""
    mixture = StrategyMixture.of(behavior)
    scene = Scene(name="random", bounds=_room(params), min_goal_distance=params.min_start_goal_distance)
    lo, hi = params.start_margin, params.room_size - params.start_margin
    scene.goal_region = (lo, lo, hi, hi)
    _random_obstacles(rng, scene, params, 4 if params.obstacles is None else params.obstacles)
    starts: list[tuple[NDArray[np.float64], float]] = []
    goals: list[tuple[NDArray[np.float64], float]] = []
    gap = params.clearance
    for i in range(2 if params.robots is None else params.robots):
        radius = params.robot_radius + gap
        start = _draw_free(rng, scene, lo, hi, radius, starts, f"robot {i}")
        goal = _draw_free(rng, scene, lo, hi, radius, goals, f"robot {i} goal", start, params.min_start_goal_distance)
        starts.append((start, radius))
        goals.append((goal, radius))
        scene.robots.append(
            RobotSpec(tuple(start), tuple(goal), heading=float(rng.uniform(-np.pi, np.pi)), radius=params.robot_radius)
        )
    for i in range(4 if params.pedestrians is None else params.pedestrians):
        radius = params.pedestrian_radius + gap
        start = _draw_free(rng, scene, lo, hi, radius, starts, f"pedestrian {i}")
        goal = _draw_free(
            rng,
            scene,
            lo,
            hi,
            params.pedestrian_radius,
            [],
            f"pedestrian {i} goal",
            start,
            params.min_start_goal_distance,
        )
        starts.append((start, radius))
        scene.pedestrians.append(_pedestrian(start, goal, mixture.draw(rng), params))
    return scene


def _circle_positions(rng: np.random.Generator, count: int, radius: float, spacing: float) -> NDArray[np.float64]:
    """``count`` angles on a circle whose chord gaps are all at least ``spacing`` (rejection sampled)."""
    if count == 0:
        return np.zeros(0)
    min_angle = 2.0 * np.arcsin(min(1.0, spacing / (2.0 * radius)))
    if count * min_angle > 2.0 * np.pi:
        raise ScenarioError(f"circle of radius {radius:.2f} m cannot hold {count} agents {spacing:.2f} m apart")
    for _ in range(1000):
        angles = np.sort(rng.uniform(-np.pi, np.pi, size=count))
        gaps = np.diff(np.concatenate([angles, angles[:1] + 2.0 * np.pi]))
        if np.all(gaps >= min_angle):
            return angles
    # Dense circles: evenly spaced with a random rotation always fits.
    return rng.uniform(-np.pi, np.pi) + 2.0 * np.pi * np.arange(count) / count


def circular_scenario(rng: np.random.Generator, behavior: BehaviorChoice, params: ScenarioParams) -> Scene:
    """The paper's circular scenario: 2 robots and 4 pedestrians on a circle of random radius, goals opposite."""
    robots = 2 if params.robots is None else params.robots
    pedestrians = 4 if params.pedestrians is None else params.pedestrians
    return _circle_scene(rng, behavior, params, robots, pedestrians, "circular")


def robots_circular_scenario(rng: np.random.Generator, behavior: BehaviorChoice, params: ScenarioParams) -> Scene:
    """The paper's "PPO-circular": 5 robots on a circle of random radius, goals opposite, no pedestrians."""
    robots = 5 if params.robots is None else params.robots
    pedestrians = 0 if params.pedestrians is None else params.pedestrians
    return _circle_scene(rng, behavior, params, robots, pedestrians, "robots-circular")


def _circle_scene(
    rng: np.random.Generator, behavior: BehaviorChoice, params: ScenarioParams, robots: int, pedestrians: int, name: str
) -> Scene:
    mixture = StrategyMixture.of(behavior)
    centre = np.full(2, params.room_size / 2.0)
    radius = rng.uniform(*params.circle_radius)
    spacing = 2.0 * max(params.pedestrian_radius, params.robot_radius) + params.clearance
    angles = _circle_positions(rng, robots + pedestrians, radius, spacing)
    kinds = rng.permutation(np.array([True] * robots + [False] * pedestrians, dtype=bool))
    scene = Scene(name=name, bounds=_room(params), min_goal_distance=params.min_start_goal_distance)
    lo, hi = params.start_margin, params.room_size - params.start_margin
    scene.goal_region = (lo, lo, hi, hi)
    scene.start_circle = (float(centre[0]), float(centre[1]), float(radius))
    for angle, is_robot in zip(angles, kinds, strict=True):
        direction = np.array([np.cos(angle), np.sin(angle)])
        start, goal = centre + radius * direction, centre - radius * direction
        if is_robot:
            scene.robots.append(
                RobotSpec(tuple(start), tuple(goal), heading=float(angle + np.pi), radius=params.robot_radius)
            )
        else:
            scene.pedestrians.append(_pedestrian(start, goal, mixture.draw(rng), params))
    return scene


def corridor_scenario(rng: np.random.Generator, behavior: BehaviorChoice, params: ScenarioParams) -> Scene:
    """A narrow corridor (the paper's real-robot corridor): one robot walks it, pedestrians come towards it."""
    mixture = StrategyMixture.of(behavior)
    length, width = params.corridor_length, params.corridor_width
    scene = Scene(name="corridor", bounds=(0.0, 0.0, length, width), min_goal_distance=params.min_start_goal_distance)
    scene.goal_region = (0.5, 0.4, length - 0.5, width - 0.4)
    margin = params.robot_radius + 0.1
    for i in range(1 if params.robots is None else params.robots):
        y = rng.uniform(margin, width - margin)
        start = np.array([0.6 + 1.0 * i, y])
        goal = np.array([length - 0.6, rng.uniform(margin, width - margin)])
        scene.robots.append(RobotSpec(tuple(start), tuple(goal), heading=0.0, radius=params.robot_radius))
    others = [(np.asarray(r.position), r.radius + params.clearance) for r in scene.robots]
    pr = params.pedestrian_radius
    for i in range(4 if params.pedestrians is None else params.pedestrians):
        for _ in range(500):
            start = np.array([rng.uniform(length * 0.45, length - 0.5), rng.uniform(pr + 0.05, width - pr - 0.05)])
            if scene.is_free(start, pr + params.clearance, others):
                break
        else:
            raise ScenarioError(f"scenario 'corridor': could not place pedestrian {i}; the corridor is too crowded")
        goal = np.array([rng.uniform(0.5, 1.5), rng.uniform(pr + 0.05, width - pr - 0.05)])
        others.append((start, pr + params.clearance))
        scene.pedestrians.append(_pedestrian(start, goal, mixture.draw(rng), params))
    return scene


def empty_scenario(rng: np.random.Generator, behavior: BehaviorChoice, params: ScenarioParams) -> Scene:
    """An empty room with one robot and its goal 1.5-3 m away (``goal_distance``): the easy scene of smoke tests."""
    mixture = StrategyMixture.of(behavior)
    scene = Scene(name="empty", bounds=_room(params), min_goal_distance=params.goal_distance[0])
    lo, hi = params.start_margin, params.room_size - params.start_margin
    scene.goal_region = (lo, lo, hi, hi)
    for _ in range(1 if params.robots is None else params.robots):
        start = rng.uniform(lo + 1.0, hi - 1.0, size=2)
        angle = rng.uniform(-np.pi, np.pi)
        goal = start + rng.uniform(*params.goal_distance) * np.array([np.cos(angle), np.sin(angle)])
        goal = np.clip(goal, lo, hi)
        heading = float(np.arctan2(goal[1] - start[1], goal[0] - start[0]))
        heading += float(rng.uniform(-params.heading_noise, params.heading_noise))
        scene.robots.append(RobotSpec(tuple(start), tuple(goal), heading=heading, radius=params.robot_radius))
    others = [(np.asarray(r.position), r.radius + 0.5) for r in scene.robots]
    for i in range(0 if params.pedestrians is None else params.pedestrians):
        start = _draw_free(rng, scene, lo, hi, params.pedestrian_radius + params.clearance, others, f"pedestrian {i}")
        goal = _draw_free(rng, scene, lo, hi, params.pedestrian_radius, [], "goal", start, 1.5)
        others.append((start, params.pedestrian_radius + params.clearance))
        scene.pedestrians.append(_pedestrian(start, goal, mixture.draw(rng), params))
    return scene


ScenarioFn = Callable[[np.random.Generator, BehaviorChoice, ScenarioParams], Scene]

SCENARIOS: dict[str, ScenarioFn] = {
    "random": random_scenario,
    "circular": circular_scenario,
    "robots-circular": robots_circular_scenario,
    "corridor": corridor_scenario,
    "empty": empty_scenario,
}
"""Generated scenarios by name."""


def scenario_names() -> list[str]:
    """Names of the built-in generated scenarios."""
    return sorted(SCENARIOS)


def make_scene(
    name: str,
    rng: np.random.Generator,
    behavior: BehaviorChoice = "orca",
    params: ScenarioParams | Mapping[str, Any] | None = None,
) -> Scene:
    """Generate one scene of scenario ``name``.

    Raises:
        ConfigError: unknown scenario (the message lists the known ones) or invalid parameters.
    """
    if name not in SCENARIOS:
        raise ConfigError(
            f"unknown scenario {name!r}{did_you_mean(name, SCENARIOS)}; known: {', '.join(scenario_names())}, "
            "or a path to a scenario file (.yaml)"
        )
    if not isinstance(params, ScenarioParams):
        try:
            params = ScenarioParams.model_validate(dict(params or {}))
        except ValidationError as exc:
            raise ConfigError(f"scenario {name!r} parameters: {format_validation_error(exc)}") from None
    return SCENARIOS[name](rng, behavior, params)
