"""The paper's policy/value network (Fig. 2), in plain torch.

    sensor map (1, 48, 48) ─┐
    pedestrian map (3, 48, 48) ─┴─ 3 x [conv -> ReLU -> max-pool 2] -> flatten -> FC 512 ─┐
    target pose (3,) ───────────────────────────────────── linear 3 -> 3 ───────────────────┴─ concat (515)
        -> FC 512 -> FC 512 -> head (28 logits | 2 means | 1 value)

What the figure leaves open is a :class:`NetworkConfig` field (documented in docs/policy.md):
kernel sizes and channels (default 3/3/3 with 16/32/32 channels, "same" padding, so the 48x48
input becomes 32 x 6 x 6 after the three pools; chosen to make CPU training affordable: 32/64/64
with 5/3/3 costs 3.6x more per update here), and whether the two maps are stacked into one
4-channel trunk (``fusion="stack"``, default, half the convolution cost) or go through separate
trunks whose features are concatenated before the FC 512 (``fusion="separate"``).
"""

from __future__ import annotations

from typing import Literal

import torch
from pydantic import BaseModel, ConfigDict, Field, model_validator
from torch import nn

__all__ = ["MapEncoder", "NetworkConfig"]


class NetworkConfig(BaseModel):
    """Open details of the paper's architecture."""

    model_config = ConfigDict(extra="forbid")

    channels: tuple[int, int, int] = Field((16, 32, 32), description="output channels of the three conv layers")
    kernel_sizes: tuple[int, int, int] = Field((3, 3, 3), description="odd kernel sizes ('same' padding)")
    feature_dim: int = Field(512, ge=1, description="units of the FC layer after the conv trunk")
    goal_dim: int = Field(3, ge=1, description="the target pose is projected to this many units")
    hidden_dims: tuple[int, ...] = Field((512, 512), description="FC layers after the concatenation")
    fusion: Literal["stack", "separate"] = Field("stack", description="one trunk over stacked maps, or one per map")
    activation: Literal["relu", "elu", "tanh"] = "relu"

    @model_validator(mode="after")
    def _odd_kernels(self) -> NetworkConfig:
        if any(k % 2 == 0 or k < 1 for k in self.kernel_sizes):
            raise ValueError(f"kernel_sizes must be odd and positive, got {self.kernel_sizes}")
        return self


def activation_module(name: str) -> nn.Module:
    """``"relu"`` -> ``nn.ReLU()`` etc."""
    return {"relu": nn.ReLU, "elu": nn.ELU, "tanh": nn.Tanh}[name]()


def _trunk(in_channels: int, config: NetworkConfig) -> nn.Sequential:
    layers: list[nn.Module] = []
    for out_channels, kernel in zip(config.channels, config.kernel_sizes, strict=True):
        layers += [
            nn.Conv2d(in_channels, out_channels, kernel, padding=kernel // 2),
            activation_module(config.activation),
            nn.MaxPool2d(2),
        ]
        in_channels = out_channels
    layers.append(nn.Flatten())
    return nn.Sequential(*layers)


class MapEncoder(nn.Module):
    """Maps (B, C_i, H, W) for each map group -> (B, feature_dim) features.

    Args:
        map_channels: channels of each map group, in order (e.g. [1, 3] for sensor and pedestrian map).
        map_size: H = W of the maps (48); must be divisible by 8 for the three pools.
        config: the open architecture details.
    """

    def __init__(self, map_channels: list[int], map_size: int, config: NetworkConfig) -> None:
        super().__init__()
        if map_size % 8:
            raise ValueError(f"map size {map_size} must be divisible by 8 (three 2x2 max-pools)")
        self.fusion = config.fusion
        cells = (map_size // 8) ** 2 * config.channels[-1]
        if config.fusion == "stack":
            self.trunks = nn.ModuleList([_trunk(sum(map_channels), config)])
            flat = cells
        else:
            self.trunks = nn.ModuleList([_trunk(c, config) for c in map_channels])
            flat = cells * len(map_channels)
        self.fc = nn.Sequential(nn.Linear(flat, config.feature_dim), activation_module(config.activation))

    def forward(self, maps: list[torch.Tensor]) -> torch.Tensor:
        """``maps``: one (B, C_i, H, W) tensor per group -> (B, feature_dim)."""
        # Written for TorchScript: a loop over the ModuleList, no zip.
        if self.fusion == "stack":
            stacked = torch.cat(maps, dim=1)
            parts = [trunk(stacked) for trunk in self.trunks]
        else:
            parts = [trunk(maps[i]) for i, trunk in enumerate(self.trunks)]
        features: torch.Tensor = self.fc(torch.cat(parts, dim=1))
        return features
