"""The paper's policy/value network (Fig. 2), in plain torch.

    sensor map (1, 48, 48) ─┐
    pedestrian map (3, 48, 48) ─┴─ 3 x [conv -> ReLU -> max-pool 2] -> flatten -> FC 512 ─┐
    target pose (3,) ───────────────────────────────────── linear 3 -> 3 ───────────────────┴─ concat (515)
        -> FC 512 -> FC 512 -> head (28 logits | 2 means | 1 value)

What the figure leaves open is a :class:`NetworkConfig` field (documented in docs/training.md):
kernel sizes, channels and strides (default 3/3/3 kernels with 16/32/32 channels, stride 1, "same"
padding, so the 48x48 input becomes 32 x 6 x 6 after the three pools; the shipped configs use a
stride-2 first conv, 32 x 3 x 3, which makes a PPO update about 5x cheaper on CPU; ``pools`` can
drop a pool, e.g. the last one to keep 6 x 6 after a stride-2 first conv), and whether the
two maps are stacked into one 4-channel trunk (``fusion="stack"``, default, half the convolution
cost) or go through separate trunks whose features are concatenated before the FC 512
(``fusion="separate"``).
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
    strides: tuple[int, int, int] = Field(
        (1, 1, 1), description="conv strides; (2, 1, 1) makes the first, full-resolution conv 4x cheaper"
    )
    pools: tuple[bool, bool, bool] = Field(
        (True, True, True),
        description="whether each conv is followed by a 2x2 max-pool (the paper: all three); "
        "(True, True, False) with strides (2, 1, 1) keeps the paper's 6 x 6 output cells of 1 m",
    )
    feature_dim: int = Field(512, ge=1, description="units of the FC layer after the conv trunk")
    goal_dim: int = Field(3, ge=1, description="the target pose is projected to this many units")
    hidden_dims: tuple[int, ...] = Field((512, 512), description="FC layers after the concatenation")
    fusion: Literal["stack", "separate"] = Field("stack", description="one trunk over stacked maps, or one per map")
    activation: Literal["relu", "elu", "tanh"] = "relu"

    @model_validator(mode="after")
    def _odd_kernels(self) -> NetworkConfig:
        if any(k % 2 == 0 or k < 1 for k in self.kernel_sizes):
            raise ValueError(f"kernel_sizes must be odd and positive, got {self.kernel_sizes}")
        if any(s < 1 for s in self.strides):
            raise ValueError(f"strides must be positive, got {self.strides}")
        return self

    def output_side(self, map_size: int) -> int:
        """Side of the last conv trunk feature map for a ``map_size`` input (0: the map is too small)."""
        side = map_size
        for stride, pool in zip(self.strides, self.pools, strict=True):
            side = (side - 1) // stride + 1  # "same"-padded conv with this stride
            if pool:
                side //= 2  # max-pool 2
        return side


def activation_module(name: str) -> nn.Module:
    """``"relu"`` -> ``nn.ReLU()`` etc."""
    return {"relu": nn.ReLU, "elu": nn.ELU, "tanh": nn.Tanh}[name]()


def _trunk(in_channels: int, config: NetworkConfig) -> nn.Sequential:
    layers: list[nn.Module] = []
    for out_channels, kernel, stride, pool in zip(
        config.channels, config.kernel_sizes, config.strides, config.pools, strict=True
    ):
        layers += [
            nn.Conv2d(in_channels, out_channels, kernel, stride=stride, padding=kernel // 2),
            activation_module(config.activation),
        ]
        if pool:
            layers.append(nn.MaxPool2d(2))
        in_channels = out_channels
    layers.append(nn.Flatten())
    return nn.Sequential(*layers)


class MapEncoder(nn.Module):
    """Maps (B, C_i, H, W) for each map group -> (B, feature_dim) features.

    Args:
        map_channels: channels of each map group, in order (e.g. [1, 3] for sensor and pedestrian map).
        map_size: H = W of the maps (48); must survive the strides and the 2x2 pools.
        config: the open architecture details.
    """

    def __init__(self, map_channels: list[int], map_size: int, config: NetworkConfig) -> None:
        super().__init__()
        side = config.output_side(map_size)
        if side < 1:
            raise ValueError(
                f"map size {map_size} is too small for strides {config.strides} and max-pools {config.pools}"
            )
        self.fusion = config.fusion
        cells = side**2 * config.channels[-1]
        if config.fusion == "stack":
            self.trunks = nn.ModuleList([_trunk(sum(map_channels), config)])
            flat = cells
        else:
            self.trunks = nn.ModuleList([_trunk(c, config) for c in map_channels])
            flat = cells * len(map_channels)
        self.fc = nn.Sequential(nn.Linear(flat, config.feature_dim), activation_module(config.activation))

    def forward(self, maps: list[torch.Tensor]) -> torch.Tensor:
        """``maps``: one (B, C_i, H, W) tensor per group -> (B, feature_dim)."""
        # Written for TorchScript: a loop over the ModuleList, no zip. Channels-last halves the
        # convolution time on CPU (measured with oneDNN, 1 thread); the values are the same.
        if self.fusion == "stack":
            stacked = torch.cat(maps, dim=1).contiguous(memory_format=torch.channels_last)
            parts = [trunk(stacked) for trunk in self.trunks]
        else:
            parts = [
                trunk(maps[i].contiguous(memory_format=torch.channels_last)) for i, trunk in enumerate(self.trunks)
            ]
        features: torch.Tensor = self.fc(torch.cat(parts, dim=1))
        return features
