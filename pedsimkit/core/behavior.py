"""The behaviour (pedestrian strategy) plug-in interface.

A behaviour decides the velocity of the pedestrians it drives. Once per world step the world calls
:meth:`Behavior.compute_velocities` **once** for each strategy, with all of its pedestrians in all
environments; every strategy reads the same state (the state before the step), and only after all
of them have answered does the world commit the velocities and integrate positions (RVO2's
two-phase ``doStep``).

Writing one::

    from pydantic import Field
    from pedsimkit.core.behavior import Behavior, StepContext
    from pedsimkit.core.params import PluginParams

    class HurryParams(PluginParams):                    # unknown keys are errors
        speed_factor: float = Field(1.0, gt=0, description="times the preferred speed")

    class Hurry(Behavior[HurryParams]):                 # Hurry.Params is HurryParams
        name = "hurry"
        description = "walks straight at its goal, faster than it should"

        def compute_velocities(self, world, controlled, ctx):
            to_goal = world.pedestrians.goal - world.pedestrians.position      # (E, N, 2)
            factor = self.params.speed_factor                                  # typed: float
            ...
            return velocities                                                  # (E, N, 2)

and register it from a module named in your distribution's ``pedsimkit`` entry-point group::

    from pedsimkit.core.hookspecs import hookimpl

    @hookimpl
    def pedsimkit_behaviors():
        return [Hurry]

Then run ``pedsimkit.testing.check_behavior(Hurry)`` in your tests (the conformance kit).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.params import Configurable, NoParams, ParamsT
from pedsimkit.core.state import WorldState

__all__ = ["Behavior", "NoParams", "StepContext"]


@dataclass(frozen=True)
class StepContext:
    """What a plug-in gets besides the state on every call.

    Attributes:
        dt: the time step, s.
        rngs: one ``numpy.random.Generator`` per environment (length E). Draw the random numbers
            of environment ``e`` from ``rngs[e]`` only, so that a batch gives the same result as
            its environments run one at a time.
    """

    dt: float
    rngs: Sequence[np.random.Generator]


class Behavior(Configurable[ParamsT], ABC):
    """A pedestrian collision-avoidance strategy, generic in its parameter model
    (``class Orca(Behavior[OrcaParams])``).

    Class attributes (set in every subclass):
        name: the registered name (``"orca"``), used in scenario files and configs.
        description: one line for ``pedsimkit plugins``.
        Params: the pydantic model of the parameters, taken from the type argument; derive it from
            :class:`~pedsimkit.core.params.PluginParams` (unknown keys rejected), every field with
            a default. :class:`NoParams` when the class has no type argument.

    Instance attributes:
        params: the validated parameters, typed as the model (``ParamsT``).

    .. versionchanged:: 0.2
       Generic in ``Params``; ``Params`` need not be set when the type argument names it.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""

    def reset(self, world: WorldState, env_mask: NDArray[np.bool_], ctx: StepContext) -> None:
        """Forget any internal state of the environments in ``env_mask`` (E,) after they were reset.

        Called after the world has written the new scene into ``world``. Stateless behaviours need not
        override it. Must be idempotent: two resets in a row equal one.
        """

    @abstractmethod
    def compute_velocities(
        self, world: WorldState, controlled: NDArray[np.bool_], ctx: StepContext
    ) -> NDArray[np.float64]:
        """Return the new velocity of every pedestrian this strategy drives.

        Args:
            world: the state before the step; read only.
            controlled: (E, N) bool, the pedestrians this strategy drives (valid slots only).
            ctx: time step and per-environment random generators.

        Returns:
            (E, N, 2) float64, m/s, world frame. Only the ``controlled`` entries are used; they must be
            finite and no faster than ``world.pedestrians.max_speed`` (the world checks, and stops
            the run with an error naming the plug-in if they are not finite).
        """

    def debug_info(self) -> dict[str, NDArray[np.float64]]:
        """Internals of the last call for visualisation, e.g. ``{"force/social": (E, N, 2)}``.

        Optional. Keys are slash-separated names, values arrays whose first two axes are (E, N).
        """
        return {}
