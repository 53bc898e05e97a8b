"""The policy (robot controller) plug-in interface.

A policy maps the observations of every robot of every environment to velocity commands. A learned
policy reads only ``observation``; a classical baseline with perfect sensing (ORCA) may read
``world`` as well and says so with ``uses_world_state = True``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel

from pedsimkit.core.behavior import NoParams
from pedsimkit.core.state import WorldState

__all__ = ["Kinematics", "Policy"]

Kinematics = Literal["unicycle", "holonomic"]


class Policy(ABC):
    """A robot navigation policy.

    Class attributes (set in every subclass):
        name: registered name (``"orca"``); ``pedsimkit evaluate NAME`` finds it.
        description: one line for ``pedsimkit plugins``.
        kinematics: ``"unicycle"``: commands are (v m/s, w rad/s); ``"holonomic"``: commands are a
            world-frame velocity (vx, vy) m/s.
        uses_world_state: True when :meth:`act` reads ``world`` (perfect sensing).
        Params: pydantic model of the parameters.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    kinematics: ClassVar[Kinematics] = "unicycle"
    uses_world_state: ClassVar[bool] = False
    Params: ClassVar[type[BaseModel]] = NoParams

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        self.params = self.Params.model_validate(dict(params or {}))

    def reset(self, env_mask: NDArray[np.bool_]) -> None:
        """Forget internal state (recurrent memory) of the environments in ``env_mask`` (E,)."""

    @abstractmethod
    def act(self, observation: Mapping[str, NDArray[np.float32]], world: WorldState) -> NDArray[np.float64]:
        """Return one command per robot slot: (E, R, 2) float64, in the units of ``kinematics``.

        ``observation[key]`` has shape ``(E, R, *shape)`` for every sensor key of the environment.
        Commands for padding or parked robots are ignored.
        """
