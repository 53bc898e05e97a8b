"""The machinery behind :mod:`pedsimkit.testing.conformance`: scenes, worlds and instrumented runs.

A run builds a real :class:`~pedsimkit.core.world.World` from generated scenes and steps it with a
fixed pattern of robot commands; the behaviour under test is wrapped by a :class:`Recorder` that
checks and keeps every output. Nothing here is public API.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.behavior import Behavior, StepContext
from pedsimkit.core.hookspecs import hookimpl
from pedsimkit.core.plugins import PluginRegistry, get_registry, load_registry
from pedsimkit.core.scenarios import make_scene
from pedsimkit.core.scene import PedestrianSpec, Scene
from pedsimkit.core.state import GoalMode, WorldState
from pedsimkit.core.world import World, WorldConfig
from pedsimkit.errors import PluginError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

SPEED_TOLERANCE = 1e-9
"""m/s a returned speed may exceed ``max_speed`` by (rounding of a normalisation)."""


@dataclass(frozen=True)
class SceneRecipe:
    """How the kit generates one environment of its batch.

    Attributes:
        scenario: a :func:`~pedsimkit.core.scenarios.make_scene` name (``"random"``, ``"circular"``...).
        mixed: True: pedestrians draw their strategy from {tested: 0.5, constant-velocity: 0.25,
            static: 0.25}, so the behaviour shares the scene with other strategies; False: all
            pedestrians use the tested behaviour.
        params: scenario parameters (``{"pedestrians": 7, "obstacles": 6}``).
    """

    scenario: str
    mixed: bool = False
    params: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def of(cls, value: str | SceneRecipe) -> SceneRecipe:
        """A recipe from itself or from a scenario name (all pedestrians use the tested behaviour)."""
        return value if isinstance(value, SceneRecipe) else cls(str(value))


PARTNER_NAMES = ("constant-velocity", "static")
"""Strategies the tested behaviour shares mixed scenes with (pedsimkit's simple built-ins)."""


class _Provider:
    """An in-process plug-in object providing fixed behaviour classes."""

    def __init__(self, classes: Sequence[type[Behavior]]) -> None:
        self._classes = list(classes)

    @hookimpl
    def pedsimkit_behaviors(self) -> list[type[Behavior]]:
        return list(self._classes)


def kit_registry(behavior_cls: type[Behavior]) -> tuple[PluginRegistry, list[str]]:
    """A registry holding the tested class and the mixing partners, and its load failures.

    The tested class goes through the same validation as an installed plug-in; the partners are
    taken from the installed registry (the kit imports no concrete plug-in), and the tested class
    is not, so an installed copy of the plug-in cannot clash with it here (``registers`` checks
    the installed environment separately).
    """
    name = getattr(behavior_cls, "name", "")
    installed = get_registry()
    partners = [installed.info("behavior", p).cls for p in PARTNER_NAMES if p != name]
    registry = load_registry(
        entry_points=False,
        extra_plugins=[
            (f"pedsimkit.testing:{getattr(behavior_cls, '__name__', behavior_cls)!s}", _Provider([behavior_cls])),
            ("pedsimkit.testing:partners", _Provider(partners)),
        ],
    )
    return registry, [str(f.error) for f in registry.failures]


def installed_problem(behavior_cls: type[Behavior], require_entry_point: bool) -> tuple[str, str]:
    """``(problem, note)`` about ``behavior_cls`` in the installed environment (fresh scan of the entry points).

    A problem: two installed plug-ins claim one name; another installed class holds this name; or,
    with ``require_entry_point``, no installed entry point provides the class. The note says
    which entry point and distribution do provide it.
    """
    name = str(getattr(behavior_cls, "name", ""))
    try:
        installed = load_registry()
    except PluginError as exc:  # a duplicate among the installed plug-ins
        return f"the installed plug-ins do not load: {exc}", ""
    info = installed.plugins["behavior"].get(name)
    if info is None:
        if not require_entry_point:
            return "", "no installed entry point checked (installed=False)"
        failed = [str(f) for f in installed.failures if f.may_provide(name)]
        return (
            f"no installed entry point provides behavior {name!r}: declare it in your pyproject.toml under "
            f"[project.entry-points.pedsimkit] and install the distribution (pip install -e .); for a class "
            f"that is not meant to be installed, pass installed=False" + (f"; {failed[0]}" if failed else ""),
            "",
        )
    if info.cls is not behavior_cls:
        theirs = f"{info.cls.__module__}.{info.cls.__qualname__}"
        ours = f"{behavior_cls.__module__}.{behavior_cls.__qualname__}"
        return (
            f"the name {name!r} is taken: the installed entry point {info.entry_point!r} from {info.origin} "
            f"registers {theirs}, not the tested {ours}; rename one of them",
            "",
        )
    return "", f"entry point {info.entry_point!r} from {info.origin}"


GOAL_DISTANCE = 2.5
"""m from start to goal in the goal-arrival scene."""

GOAL_SLACK = 3.0
"""The goal-arrival run lasts this many times the straight walk at ``max_speed``, plus :data:`SETTLE_TIME`."""

SETTLE_TIME = 2.0
"""s the goal-arrival run goes on after the straight walk would have ended: pedestrians stand at their goals."""


def goal_scene(name: str, params: Mapping[str, Any] | None = None) -> Scene:
    """An open walled room: four pedestrians of strategy ``name`` on lanes 1.5 m apart, walking
    :data:`GOAL_DISTANCE` m (alternate lanes in opposite directions) and stopping at their goals."""
    scene = Scene(name="conformance-goals", bounds=(0.0, 0.0, 2.0 + GOAL_DISTANCE + 2.0, 7.5))
    for lane in range(4):
        y = 1.5 + 1.5 * lane
        start, goal = (2.0, y), (2.0 + GOAL_DISTANCE, y)
        if lane % 2:
            start, goal = goal, start
        scene.pedestrians.append(PedestrianSpec(start, goal, name, on_goal=GoalMode.STOP))
    if params:
        scene.behavior_params[name] = dict(params)
    return scene


def goal_steps(scene: Scene, dt: float) -> int:
    """Steps of the goal-arrival run: :data:`GOAL_SLACK` x the slowest straight walk, then :data:`SETTLE_TIME`."""
    walk = max(
        float(np.hypot(p.goal[0] - p.position[0], p.goal[1] - p.position[1])) / p.max_speed for p in scene.pedestrians
    )
    return int(np.ceil((GOAL_SLACK * walk + SETTLE_TIME) / dt))


@dataclass
class Batch:
    """Everything needed to rebuild identical worlds: seeds per environment and the recipes."""

    name: str
    recipes: list[SceneRecipe]
    seed: int
    registry: PluginRegistry
    params: Mapping[str, Any] | None
    config: WorldConfig

    def __post_init__(self) -> None:
        scene_seq, world_seq, reset_seq = np.random.SeedSequence(self.seed).spawn(3)
        self._scene_seeds = scene_seq.spawn(len(self.recipes))
        self._world_seeds = world_seq.spawn(len(self.recipes))
        # SeedSequence.spawn is stateful: spawn every child once, here.
        self._reset_seeds = reset_seq.spawn(len(self.recipes))

    def mixture(self, recipe: SceneRecipe) -> str | dict[str, float]:
        """The strategy choice of a recipe."""
        if not recipe.mixed:
            return self.name
        partners = [p for p in PARTNER_NAMES if p != self.name]
        return {self.name: 0.5, **{p: 0.5 / len(partners) for p in partners}}

    def scene(self, env: int) -> Scene:
        """A fresh copy of environment ``env``'s scene (same generator state, same scene)."""
        recipe = self.recipes[env]
        rng = np.random.default_rng(self._scene_seeds[env])
        return make_scene(recipe.scenario, rng, self.mixture(recipe), dict(recipe.params))

    def reset_scene(self, env: int, pedestrians: int) -> Scene:
        """The scene environment ``env`` is reset to mid-run: more pedestrians than any before."""
        recipe = self.recipes[env]
        rng = np.random.default_rng(self._reset_seeds[env])
        params = {**dict(recipe.params), "pedestrians": pedestrians}
        return make_scene("random", rng, self.name, params)

    def world(self, envs: Sequence[int]) -> World:
        """A fresh world of environments ``envs`` with their own generators."""
        return World(
            [self.scene(e) for e in envs],
            config=self.config,
            rngs=[np.random.default_rng(self._world_seeds[e]) for e in envs],
            registry=self.registry,
            behavior_params={self.name: dict(self.params or {})},
        )


def robot_commands(world: World, step: int) -> FloatArray:
    """A fixed command pattern (E, R, 2): (v, w) = (0.2 + 0.1 r, 0.5 sin(0.3 step + r)), same in every env."""
    count = world.state.robots.count
    r = np.arange(count, dtype=np.float64)
    commands = np.stack([0.2 + 0.1 * r, 0.5 * np.sin(0.3 * step + r)], axis=-1)
    return np.broadcast_to(commands, (world.num_envs, count, 2)).copy()


class StopRun(Exception):
    """Raised by the recorder to end a run whose output cannot be used."""


@dataclass
class Problem:
    """The first failure of one check in a run."""

    check: str
    message: str


@dataclass
class Recorder:
    """Wraps a behaviour's ``compute_velocities``: checks each output, keeps a copy, times the call."""

    behavior: Behavior
    check_outputs: bool = True
    outputs: list[tuple[FloatArray, BoolArray]] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    problems: dict[str, Problem] = field(default_factory=dict)
    error: BaseException | None = None

    def __post_init__(self) -> None:
        self._inner: Callable[..., Any] = self.behavior.compute_velocities
        # An instance attribute shadows the method: the world calls the recorder.
        self.behavior.compute_velocities = self  # type: ignore[method-assign]  # the probe wraps the method on this instance

    def _flag(self, check: str, message: str) -> None:
        self.problems.setdefault(check, Problem(check, f"call {len(self.outputs)}: {message}"))

    def __call__(self, world: WorldState, controlled: BoolArray, ctx: StepContext) -> Any:
        before = snapshot(world) if self.check_outputs else None
        mask = np.array(controlled, dtype=bool, copy=True)
        start = time.perf_counter()
        try:
            out = self._inner(world, controlled, ctx)
        except Exception as exc:
            self.error = exc
            raise
        self.times.append(time.perf_counter() - start)
        if before is not None:
            changed = compare_snapshot(before, world)
            if changed:
                self._flag("read_only", f"compute_velocities changed the world state it reads: {changed}")
        if self.check_outputs:
            self._check_output(world, mask, out)
        self.outputs.append((np.array(out, dtype=np.float64, copy=True), mask))
        return out

    def _check_output(self, world: WorldState, mask: BoolArray, out: Any) -> None:
        expected = world.pedestrians.velocity.shape
        if not isinstance(out, np.ndarray):
            self._flag("output", f"returned {type(out).__name__}, expected a numpy array {expected} float64")
            raise StopRun
        if out.shape != expected or out.dtype != np.float64:
            self._flag("output", f"returned shape {out.shape} {out.dtype}, expected {expected} float64")
            raise StopRun
        chosen = out[mask]
        bad = ~np.all(np.isfinite(chosen), axis=-1)
        if bad.any():
            e, i = (int(k[bad.argmax()]) for k in np.nonzero(mask))
            self._flag(
                "finite",
                f"non-finite velocity for {int(bad.sum())} controlled pedestrian(s), first env {e} "
                f"pedestrian {i}: {out[e, i].tolist()}",
            )
            raise StopRun
        limit = world.pedestrians.max_speed[mask]
        speed = np.linalg.norm(chosen, axis=-1)
        over = speed > limit + SPEED_TOLERANCE
        if over.any():
            k = int(np.argmax(speed - limit))
            env, ped = (int(a[k]) for a in np.nonzero(mask))
            self._flag(
                "max_speed",
                f"{int(over.sum())} controlled pedestrian(s) faster than their max_speed, worst env {env} "
                f"pedestrian {ped}: {speed[k]:.6g} m/s > {limit[k]:.6g} m/s",
            )


def snapshot(world: WorldState) -> dict[str, Any]:
    """Copies of every array and scalar of the state, by dotted field name."""
    out: dict[str, Any] = {}

    def visit(prefix: str, obj: Any) -> None:
        for f in fields(obj):
            value = getattr(obj, f.name)
            key = f"{prefix}{f.name}"
            if is_dataclass(value):
                visit(f"{key}.", value)
            elif isinstance(value, np.ndarray):
                out[key] = value.copy()
            else:
                out[key] = list(value) if isinstance(value, list) else value

    visit("", world)
    return out


def compare_snapshot(before: Mapping[str, Any], world: WorldState) -> str:
    """Names of the fields that differ from ``before`` (comma separated), ``""`` when none."""
    after = snapshot(world)
    changed = []
    for key, old in before.items():
        new = after.get(key)
        if isinstance(old, np.ndarray):
            same = (
                isinstance(new, np.ndarray)
                and new.shape == old.shape
                and new.dtype == old.dtype
                and np.array_equal(new, old, equal_nan=new.dtype.kind in "fc")
            )
        else:
            same = bool(new == old)
        if not same:
            changed.append(key)
    return ", ".join(changed)


@dataclass
class RunResult:
    """What one run of a world gave."""

    recorder: Recorder | None
    error: str = ""
    """Why the run stopped early (the behaviour raised, or the world refused its output)."""


def run_world(
    world: World,
    name: str,
    steps: int,
    check_outputs: bool = True,
    reset_at: int | None = None,
    reset: Callable[[World], None] | None = None,
    after_step: Callable[[World], None] | None = None,
) -> RunResult:
    """Step ``world`` ``steps`` times with :func:`robot_commands`, recording behaviour ``name``.

    ``reset(world)`` is called before step ``reset_at``, ``after_step(world)`` after every step. An
    error of the behaviour, or of the world because of it, ends the run and is described in
    :attr:`RunResult.error`.
    """
    behavior = world.behaviors.get(name)
    if behavior is None:
        return RunResult(None, "no scene of the batch holds a pedestrian of this strategy")
    recorder = Recorder(behavior, check_outputs)
    for step in range(steps):
        if reset is not None and step == reset_at:
            try:
                reset(world)
            except Exception as exc:
                return RunResult(recorder, f"reset raised {type(exc).__name__}: {exc}")
        try:
            world.step(robot_commands(world, step))
        except Exception as exc:
            # The world wraps a plug-in's exception in a PluginError; report the original.
            inner = recorder.error
            if isinstance(exc, StopRun) or isinstance(exc.__cause__, StopRun):
                return RunResult(recorder, "stopped: unusable output")
            if inner is not None:
                kind = type(inner).__name__
                return RunResult(recorder, f"step {step}: compute_velocities raised {kind}: {inner}")
            return RunResult(recorder, f"step {step}: the world raised {type(exc).__name__}: {exc}")
        if after_step is not None:
            after_step(world)
    if not recorder.outputs:
        return RunResult(recorder, "never called: no scene holds a pedestrian of this strategy")
    return RunResult(recorder)
