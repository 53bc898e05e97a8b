"""Parameter models of the stock sensors (documented in docs/sensors.md).

Every model forbids unknown keys and non-finite numbers, so a typo or a NaN is a
:class:`~pedsimkit.errors.ConfigError` naming the setting rather than a silent default.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal, TypeVar

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from pedsimkit.core.params import PluginParams
from pedsimkit.core.plugins import format_validation_error
from pedsimkit.errors import ConfigError
from pedsimkit.sensors.maps import MapGeometry

__all__ = ["LaserParams", "LegParams", "MapParams", "TrackerParams", "validate_params"]

_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False)

ModelT = TypeVar("ModelT", bound=BaseModel)


def validate_params(model: type[ModelT], params: Mapping[str, Any] | BaseModel | None, sensor: str) -> ModelT:
    """Validate ``params`` against ``model``; a ConfigError ``sensor 'x': field: problem`` otherwise."""
    if isinstance(params, model):
        return params
    if isinstance(params, BaseModel):
        params = params.model_dump()
    try:
        return model.model_validate(dict(params or {}))
    except ValidationError as exc:
        raise ConfigError(f"sensor {sensor!r}: {format_validation_error(exc)}") from None


class LegParams(BaseModel):
    """How the laser sees a pedestrian: two legs that swing with a walking gait (Guldenring et al.).

    The legs stand ``spacing`` apart across the walking direction; each is pushed forward or back
    along it by ``swing = min(gait_gain * speed, max_swing) * sin(gait_phase)`` (left leg +swing,
    right leg -swing), so a pedestrian standing still has its legs side by side.
    """

    model_config = _STRICT

    radius: float = Field(0.1, gt=0.0, description="leg disc radius, m")
    spacing: float = Field(0.38, ge=0.0, description="distance between the leg centres across the walking direction, m")
    gait_gain: float = Field(0.3, ge=0.0, description="swing amplitude per unit speed, s (0.15 m at 0.5 m/s)")
    max_swing: float = Field(0.25, ge=0.0, description="largest swing amplitude, m")
    standing_speed: float = Field(
        0.05, ge=0.0, description="below this speed, m/s, a pedestrian faces its goal instead of its velocity"
    )


class LaserParams(PluginParams):
    """A planar laser scanner (defaults: the authors' simulator, 180 degrees, 960 beams, 10 m)."""

    model_config = _STRICT

    fov_deg: float = Field(180.0, gt=0.0, le=360.0, description="field of view, degrees, centred on the sensor heading")
    beams: int = Field(960, ge=1, le=100_000, description="number of beams")
    max_range: float = Field(10.0, gt=0.0, description="beams with no nearer hit read this, m")
    min_range: float = Field(0.0, ge=0.0, description="hits nearer than this read this, m")
    noise_std: float = Field(0.0, ge=0.0, description="std of gaussian noise added to every return, m")
    mount: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="sensor pose in the robot frame: x m, y m, yaw degrees"
    )
    pedestrians: Literal["legs", "disc", "none"] = Field(
        "legs", description="pedestrians as two swinging legs, as their body disc, or invisible"
    )
    legs: LegParams = Field(default_factory=LegParams, description="leg model (with pedestrians = legs)")
    see_robots: bool = Field(True, description="other robots in the scene block beams (as discs of their radius)")

    @field_validator("min_range")
    @classmethod
    def _below_max_range(cls, value: float, info: ValidationInfo) -> float:
        max_range = info.data.get("max_range")  # absent when max_range itself was invalid
        if max_range is not None and value >= max_range:
            raise ValueError(f"must be below max_range ({max_range}), got {value}")
        return value


class MapParams(BaseModel):
    """Geometry of an egocentric grid map; see :class:`pedsimkit.sensors.maps.MapGeometry`."""

    model_config = _STRICT

    size: int = Field(48, ge=1, le=1024, description="cells per side")
    resolution: float = Field(0.125, gt=0.0, description="cell side, m")
    center: tuple[float, float] = Field((0.0, 0.0), description="robot-frame position of the grid centre, m")
    orientation: Literal["forward-up", "ros"] = Field("forward-up", description="row/column convention")

    @model_validator(mode="after")
    def _robot_inside(self) -> MapParams:
        half = 0.5 * self.size * self.resolution
        if abs(self.center[0]) >= half or abs(self.center[1]) >= half:
            raise ValueError(
                f"center {self.center} puts the robot outside the {2 * half:g} m map "
                f"(size {self.size} x resolution {self.resolution}); keep |center| below {half:g} m"
            )
        return self

    def geometry(self) -> MapGeometry:
        """The frozen geometry these parameters describe."""
        return MapGeometry(self.size, self.resolution, self.center, self.orientation)


class TrackerParams(BaseModel):
    """An imperfect pedestrian tracker between ground truth and the pedestrian map (all off by default)."""

    model_config = _STRICT

    position_noise_std: float = Field(0.0, ge=0.0, description="gaussian noise on each track's position, m")
    velocity_noise_std: float = Field(0.0, ge=0.0, description="gaussian noise on each track's velocity, m/s")
    drop_probability: float = Field(0.0, ge=0.0, le=1.0, description="chance a track is missing in a step")
    fov_deg: float = Field(
        360.0, gt=0.0, le=360.0, description="tracked field of view, degrees, centred on the heading"
    )
    max_range: float | None = Field(None, gt=0.0, description="pedestrians farther than this are not tracked, m")

    @property
    def enabled(self) -> bool:
        """Whether the tracker changes anything."""
        return (
            self.position_noise_std > 0.0
            or self.velocity_noise_std > 0.0
            or self.drop_probability > 0.0
            or self.fov_deg < 360.0
            or self.max_range is not None
        )
