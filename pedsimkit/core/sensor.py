"""The sensor plug-in interface.

A sensor turns the world state into one observation per robot: an array of shape
``(E, R, *spec.shape)``. The environment asks every configured sensor once per step, after the world
has moved, and hands the results to the policy under the sensor's observation key.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.behavior import StepContext
from pedsimkit.core.params import Configurable, ParamsT
from pedsimkit.core.state import WorldState

__all__ = ["Sensor", "SensorSpec"]


@dataclass(frozen=True)
class SensorSpec:
    """Shape and range of one robot's observation from a sensor.

    Attributes:
        key: the observation key (``"sensor_map"``), unique among the sensors of an environment.
        shape: shape per robot, e.g. ``(1, 48, 48)``.
        low: smallest value an element can take.
        high: largest value an element can take.
        dtype: numpy dtype name of the observation (``"float32"``).
    """

    key: str
    shape: tuple[int, ...]
    low: float
    high: float
    dtype: str = "float32"


class Sensor(Configurable[ParamsT], ABC):
    """A robot sensor, generic in its parameter model (``class Laser(Sensor[LaserParams])``).

    Class attributes (set in every subclass):
        name: registered name (``"sensor-map"``).
        description: one line for ``pedsimkit plugins``.
        Params: pydantic model of the parameters, taken from the type argument (derive it from
            :class:`~pedsimkit.core.params.PluginParams`: unknown keys rejected); invalid settings
            raise :class:`pedsimkit.errors.ConfigError` naming the setting.

    Instance attributes:
        params: the validated parameters, typed as the model (``ParamsT``).

    .. versionchanged:: 0.2
       Generic in ``Params``.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""

    @abstractmethod
    def spec(self) -> SensorSpec:
        """Key, per-robot shape and value range of the observation."""

    def reset(self, world: WorldState, env_mask: NDArray[np.bool_], ctx: StepContext) -> None:
        """Forget internal state (e.g. a tracker's tracks) of the environments in ``env_mask`` (E,)."""

    @abstractmethod
    def observe(self, world: WorldState, ctx: StepContext) -> NDArray[np.float32]:
        """Return the observation of every robot slot: ``(E, R, *spec().shape)``.

        Slots of padding or parked robots may hold anything finite (zeros by convention).
        """

    def debug_info(self) -> dict[str, NDArray[np.float64]]:
        """Internals of the last call for visualisation (e.g. laser end points (E, R, B, 2))."""
        return {}
