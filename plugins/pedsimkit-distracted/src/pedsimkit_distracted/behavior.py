"""``distracted``: a pedestrian looking at their phone.

Each pedestrian of this strategy runs a two-state machine, *attentive* and *distracted*, and
stays in a state for an exponentially distributed time (means ``mean_attentive_time`` and
``mean_distracted_time``). The first state is drawn with the stationary probability
``mean_distracted / (mean_attentive + mean_distracted)``. All draws come from the world's
generator of the pedestrian's environment (``ctx.rngs[e]``), in slot order, and only in
:meth:`Distracted.compute_velocities`, so that a batch equals its environments run alone and a
second reset changes nothing.

The avoidance itself is delegated to a *base* strategy, any registered behaviour (``sfm`` by
default). The base sees a view of the world in which every pedestrian of this strategy has
``max_speed`` × ``speed_factor``; while a pedestrian is distracted the view also has no robot
present (and, with ``ignore_pedestrians``, no other pedestrian: the pedestrian is handed to the
base alone in a copy of its environment).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, field_validator

from pedsimkit.core.behavior import Behavior, StepContext
from pedsimkit.core.params import PluginParams
from pedsimkit.core.plugins import get_registry
from pedsimkit.core.state import PedestrianState, RobotState, WorldState

__all__ = ["Distracted", "DistractedParams"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class DistractedParams(PluginParams):
    """Parameters of ``distracted``."""

    base: str = Field("sfm", description="registered behaviour that does the avoiding")
    base_params: dict[str, Any] = Field(default_factory=dict, description="parameters of the base behaviour")
    speed_factor: float = Field(0.7, gt=0, le=1, description="walks at this fraction of its max speed")
    mean_attentive_time: float = Field(4.0, gt=0, description="mean length of an attentive stretch, s")
    mean_distracted_time: float = Field(3.0, gt=0, description="mean length of a distracted stretch, s")
    ignore_pedestrians: bool = Field(False, description="while distracted, also ignore the other pedestrians")

    @field_validator("base")
    @classmethod
    def _not_itself(cls, value: str) -> str:
        if value == "distracted":
            raise ValueError("the base cannot be 'distracted' itself")
        return value


class Distracted(Behavior[DistractedParams]):
    """A phone user: slower, and blind to the robot for random stretches of time."""

    name = "distracted"
    description = "looks at their phone: walks slower and ignores the robot for random stretches"

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(params)
        registry = get_registry()
        # One base instance per kind of call, so a stateful base sees one consistent batch each.
        self._attentive_base = registry.behavior(self.params.base, self.params.base_params)
        self._distracted_base = registry.behavior(self.params.base, self.params.base_params)
        self._solo_base = registry.behavior(self.params.base, self.params.base_params)
        self._distracted = np.zeros((0, 0), dtype=bool)
        """(E, N) bool: the state of each pedestrian."""
        self._time_left = np.zeros((0, 0))
        """(E, N) s until the state flips; NaN: not drawn yet."""

    # --- state machine ------------------------------------------------------------------------

    def _fit(self, shape: tuple[int, int]) -> None:
        """Grow the state arrays when the world grew (new slots start undrawn)."""
        if self._time_left.shape == shape:
            return
        distracted = np.zeros(shape, dtype=bool)
        time_left = np.full(shape, np.nan)
        e, n = (min(a, b) for a, b in zip(shape, self._time_left.shape, strict=True))
        distracted[:e, :n] = self._distracted[:e, :n]
        time_left[:e, :n] = self._time_left[:e, :n]
        self._distracted, self._time_left = distracted, time_left

    def reset(self, world: WorldState, env_mask: BoolArray, ctx: StepContext) -> None:
        """Forget the states of the environments in ``env_mask``; they are drawn again on the next call."""
        self._fit(world.pedestrians.valid.shape)
        self._distracted[env_mask] = False
        self._time_left[env_mask] = np.nan
        self._attentive_base.reset(world, env_mask, ctx)
        self._distracted_base.reset(world, env_mask, ctx)

    def _draw(self, mask: BoolArray, ctx: StepContext, first: bool) -> None:
        """Draw the state (``first``) and stretch length of the ``mask`` pedestrians, env by env."""
        prm = self.params
        p_distracted = prm.mean_distracted_time / (prm.mean_attentive_time + prm.mean_distracted_time)
        for e in np.flatnonzero(mask.any(axis=1)):
            slots = np.flatnonzero(mask[e])
            rng = ctx.rngs[e]
            if first:
                self._distracted[e, slots] = rng.random(slots.size) < p_distracted
            mean = np.where(self._distracted[e, slots], prm.mean_distracted_time, prm.mean_attentive_time)
            self._time_left[e, slots] = rng.exponential(size=slots.size) * mean

    def _advance(self, controlled: BoolArray, ctx: StepContext) -> None:
        """Count the stretches down by dt; flip the states whose stretch ended and draw new lengths."""
        self._time_left[controlled] -= ctx.dt
        ended = controlled & (self._time_left <= 0.0)
        if ended.any():
            self._distracted[ended] = ~self._distracted[ended]
            self._draw(ended, ctx, first=False)

    # --- decisions ----------------------------------------------------------------------------

    def compute_velocities(self, world: WorldState, controlled: BoolArray, ctx: StepContext) -> FloatArray:
        """(E, N, 2) m/s: the base's velocities in the attentive or distracted view."""
        self._fit(controlled.shape)
        fresh = controlled & np.isnan(self._time_left)
        if fresh.any():
            self._draw(fresh, ctx, first=True)
        slow = _slowed(world, controlled, self.params.speed_factor)
        attentive = controlled & ~self._distracted
        distracted = controlled & self._distracted
        out = np.zeros_like(world.pedestrians.velocity)
        if attentive.any():
            out[attentive] = self._attentive_base.compute_velocities(slow, attentive, ctx)[attentive]
        if distracted.any():
            if self.params.ignore_pedestrians:
                out[distracted] = self._alone(slow, distracted, ctx)
            else:
                blind = _without_robots(slow)
                out[distracted] = self._distracted_base.compute_velocities(blind, distracted, ctx)[distracted]
        self._advance(controlled, ctx)
        return out

    def _alone(self, world: WorldState, mask: BoolArray, ctx: StepContext) -> FloatArray:
        """(K, 2) velocities of the K ``mask`` pedestrians, each alone in a copy of its environment."""
        envs, slots = np.nonzero(mask)
        solo = _solo_view(world, envs, slots)
        solo_ctx = StepContext(dt=ctx.dt, rngs=[ctx.rngs[e] for e in envs])
        controlled = np.ones((envs.size, 1), dtype=bool)
        return self._solo_base.compute_velocities(solo, controlled, solo_ctx)[:, 0]

    def debug_info(self) -> dict[str, FloatArray]:
        """``distracted/state`` (E, N) 1.0 while distracted; ``distracted/time_left`` (E, N) s."""
        return {
            "distracted/state": self._distracted.astype(np.float64),
            "distracted/time_left": np.nan_to_num(self._time_left.copy(), nan=0.0),
        }


# --- views: new WorldState objects sharing the world's arrays except the ones replaced ----------


def _slowed(world: WorldState, controlled: BoolArray, factor: float) -> WorldState:
    """The world with the ``controlled`` pedestrians' max speed multiplied by ``factor``."""
    p = world.pedestrians
    max_speed = np.where(controlled, p.max_speed * factor, p.max_speed)
    return dataclasses.replace(world, pedestrians=dataclasses.replace(p, max_speed=max_speed))


def _without_robots(world: WorldState) -> WorldState:
    """The world with no robot present (``active`` all False)."""
    r = world.robots
    return dataclasses.replace(world, robots=dataclasses.replace(r, active=np.zeros_like(r.active)))


def _solo_view(world: WorldState, envs: NDArray[np.int64], slots: NDArray[np.int64]) -> WorldState:
    """K environments of one pedestrian each: pedestrian ``slots[k]`` of environment ``envs[k]``.

    Obstacles, time and step count are those of its environment; there are no robots.
    """
    p, r, o = world.pedestrians, world.robots, world.obstacles
    peds = PedestrianState(**{
        f.name: getattr(p, f.name)[envs, slots][:, None] for f in dataclasses.fields(PedestrianState)
    })
    robots = RobotState(**{
        f.name: getattr(r, f.name)[envs][:, :0] for f in dataclasses.fields(RobotState)
    })
    obstacles = dataclasses.replace(o, **{f.name: getattr(o, f.name)[envs] for f in dataclasses.fields(o)})
    return dataclasses.replace(
        world, pedestrians=peds, robots=robots, obstacles=obstacles,
        time=world.time[envs], step_count=world.step_count[envs],
    )
