"""Settings of a :class:`~pedsimkit.viz.Recorder` (validated, every field documented)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["RecorderConfig"]


class RecorderConfig(BaseModel):
    """What a recorder logs and how often it sends.

    The defaults record environment 0 of a batch with every layer on. Training configs can embed
    this model (``viz: RecorderConfig``); unknown keys are rejected.
    """

    model_config = ConfigDict(extra="forbid")

    envs: list[int] = Field(
        default_factory=lambda: [0], min_length=1, description="environments of the batch to record"
    )
    maps: bool = Field(True, description="each robot's map observations as images (when observations are given)")
    scans: bool = Field(True, description="laser returns as points (from sensors that keep a laser scanner)")
    legs: bool = Field(True, description="each pedestrian's two legs (the laser's leg model)")
    debug: bool = Field(True, description="the strategies' internals from Behavior.debug_info() as arrows")
    trails: bool = Field(True, description="trajectories as growing line strips")
    trail_stride: int = Field(
        5, ge=1, description="keep one trail point every this many frames (the tip is always live)"
    )
    trail_max_points: int = Field(200, ge=2, description="trail points kept per agent; older halves are dropped")
    force_scale: float = Field(0.25, gt=0, description="m drawn per unit of non-velocity debug vectors (forces)")
    flush_every: int = Field(1000, ge=1, description="frames buffered before sending; 1 for a live viewer")
    flush_mb: float = Field(32.0, gt=0, description="also send once this many MB of frames are buffered")
    blueprint: bool = Field(True, description="send the default layout (world view, maps, plots, events)")
