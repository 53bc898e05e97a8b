"""A trained map-based PPO policy: its compact file, loading, and deployment export.

Policy files (``policy.pt``) hold the actor's weights (and optionally the critic's) with the run's
resolved config and observation shapes, saved as plain tensors and JSON-able values so that
they load with ``torch.load(weights_only=True)``. A training checkpoint (``model_<it>.pt``) loads
the same way.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from tensordict import TensorDict
from torch import nn

from pedsimkit._atomic import atomic_write
from pedsimkit.envs.actions import DISCRETE_ACTIONS
from pedsimkit.errors import ConfigError, DataError
from pedsimkit.policies.config import TrainConfig, build_rsl_config
from pedsimkit.policies.rsl import MapNavModel, load_checkpoint_dict, load_network_state, resolve_class

__all__ = ["ExportedPolicy", "LoadedPolicy", "load_policy", "write_policy_file"]

POLICY_FORMAT = "pedsimkit-policy-v1"


def write_policy_file(checkpoint: str | Path, out: str | Path, with_critic: bool = False, half: bool = True) -> Path:
    """Write the compact inference file from a training checkpoint (atomically)."""
    data = load_checkpoint_dict(checkpoint)
    infos = data.get("infos") or {}
    if "pedsimkit_config" not in infos:
        raise DataError(f"{checkpoint}: checkpoint has no pedsimkit config")

    def pack(state: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        return {k: (v.half() if half and v.is_floating_point() else v).contiguous() for k, v in state.items()}

    payload: dict[str, Any] = {
        "format": POLICY_FORMAT,
        "actor_state_dict": pack(data["actor_state_dict"]),
        "iter": int(data.get("iter", 0)),
        "infos": infos,
    }
    if with_critic:
        payload["critic_state_dict"] = pack(data["critic_state_dict"])
    return atomic_write(out, lambda tmp: torch.save(payload, tmp))


class LoadedPolicy:
    """A policy (and value, when stored) rebuilt from a policy file or checkpoint.

    Attributes:
        config: the run's :class:`TrainConfig`.
        actor: the rsl-rl actor model in eval mode (CPU).
        critic: the critic model, or None when the file holds no critic.
        groups: observation keys the networks read, in order.
        shapes: per-agent shape of each observation key.
    """

    def __init__(self, path: str | Path, device: str = "cpu") -> None:
        data = load_checkpoint_dict(path, device)
        infos = data.get("infos") or {}
        try:
            self.config = TrainConfig.model_validate(infos["pedsimkit_config"])
            self.shapes = {k: tuple(v) for k, v in infos["observation_shapes"].items()}
        except Exception as exc:
            raise DataError(f"{path}: checkpoint metadata is missing or invalid ({type(exc).__name__})") from None
        self.path = Path(path)
        self.device = torch.device(device)
        self.groups = self.config.observation_groups
        self.discrete = self.config.policy.variant in ("psd", "sd")
        self.critic_groups = self.config.critic_groups
        missing = [k for k in self.config.training_groups if k not in self.shapes]
        if missing:
            raise DataError(f"{path}: checkpoint metadata has no observation shape for {missing}")
        dummy = TensorDict(
            {k: torch.zeros((1, *self.shapes[k])) for k in self.config.training_groups}, batch_size=[1]
        )
        rsl = build_rsl_config(self.config, num_agents=1)
        obs_groups = rsl["obs_groups"]
        actor_cfg = {k: v for k, v in rsl["actor"].items() if k != "class_name"}
        self.actor = MapNavModel(dummy, obs_groups, "actor", 1 if self.discrete else 2, **actor_cfg)
        self._load(self.actor, data["actor_state_dict"], path, "actor")
        self.critic: nn.Module | None = None
        if "critic_state_dict" in data:
            critic_class, critic_cfg = resolve_class(dict(rsl["critic"]))
            self.critic = critic_class(dummy, obs_groups, "critic", 1, **critic_cfg)
            self._load(self.critic, data["critic_state_dict"], path, "critic")
        self.iteration = int(data.get("iter", 0))

    def _load(self, model: nn.Module, state: dict[str, torch.Tensor], path: str | Path, what: str) -> None:
        load_network_state(model, state, path, what)
        model.to(self.device).eval()

    def tensors(self, observation: Mapping[str, NDArray[np.float32]], keys: list[str] | None = None) -> TensorDict:
        """(B, *shape) numpy observations -> a TensorDict of ``keys`` (default: the groups the actor reads)."""
        keys = self.groups if keys is None else keys
        missing = [k for k in keys if k not in observation]
        if missing:
            raise ConfigError(
                f"{self.path}: the policy needs observations {missing} that the environment does not produce"
            )
        batch = len(observation[keys[0]])
        return TensorDict(
            {k: torch.as_tensor(np.asarray(observation[k]), dtype=torch.float32, device=self.device) for k in keys},
            batch_size=[batch],
        )

    @torch.inference_mode()
    def actions(self, observation: Mapping[str, NDArray[np.float32]], stochastic: bool = False) -> NDArray[np.float64]:
        """Per-agent actions for (B, ...) observations: (B,) indices (discrete) or (B, 2) (v, w)."""
        out = self.actor(self.tensors(observation), stochastic_output=stochastic).cpu().numpy()
        return out[:, 0].astype(np.float64) if self.discrete else out.astype(np.float64)

    @torch.inference_mode()
    def probabilities(self, observation: Mapping[str, NDArray[np.float32]]) -> NDArray[np.float64]:
        """(B, 28) probabilities of the discrete actions for (B, ...) observations (the actor only)."""
        if not self.discrete:
            raise ValueError(f"{self.path}: a continuous policy has no action probabilities")
        self.actor(self.tensors(observation), stochastic_output=True)
        return self.actor.distribution.probabilities.cpu().numpy().astype(np.float64)

    @torch.inference_mode()
    def details(self, observation: Mapping[str, NDArray[np.float32]]) -> dict[str, NDArray[np.float64]]:
        """Action distribution (``probabilities`` (B, 28) or ``mean``/``std`` (B, 2)) and ``value`` (B,) when known."""
        out: dict[str, NDArray[np.float64]] = {}
        if self.discrete:
            out["probabilities"] = self.probabilities(observation)
        else:
            self.actor(self.tensors(observation), stochastic_output=True)
            dist = self.actor.distribution
            out["mean"] = dist.mean.cpu().numpy().astype(np.float64)
            out["std"] = dist.std.cpu().numpy().astype(np.float64)
        # A privileged critic reads the crowd-state vector, which evaluation environments do not compute.
        if self.critic is not None and all(k in observation for k in self.critic_groups):
            value = self.critic(self.tensors(observation, self.critic_groups))
            out["value"] = value.cpu().numpy()[:, 0].astype(np.float64)
        return out

    def commands(self, actions: NDArray[np.float64]) -> NDArray[np.float64]:
        """Actions -> (B, 2) (v m/s, w rad/s) robot commands, clipped like the environment does."""
        if self.discrete:
            return DISCRETE_ACTIONS[np.asarray(actions, dtype=np.int64)]
        w = self.config.env.world
        return np.stack(
            [
                np.clip(actions[:, 0], 0.0, w.max_linear_speed),
                np.clip(actions[:, 1], -w.max_angular_speed, w.max_angular_speed),
            ],
            axis=-1,
        )


def load_policy(path: str | Path, device: str = "cpu") -> LoadedPolicy:
    """Load a policy file or a training checkpoint."""
    return LoadedPolicy(path, device)


class ExportedPolicy(nn.Module):
    """Deterministic policy for deployment: (sensor_map, ped_map, goal) -> (B, 2) (v m/s, w rad/s).

    Holds copies of the actor's layers only (no rsl-rl distribution object), so it scripts and
    exports cleanly. ``ped_map`` is ignored by PPO-SD (pass zeros). Discrete policies pick the most
    probable of the 28 actions; continuous ones clip the mean to the limits.
    """

    def __init__(self, loaded: LoadedPolicy) -> None:
        super().__init__()
        actor = loaded.actor
        self.encoder = copy.deepcopy(actor.map_encoder)
        self.normalizer = copy.deepcopy(actor.obs_normalizer)
        projection = actor.goal_projection  # nn.Linear, or None without vector observations
        self.has_goal = projection is not None
        self.goal_projection = copy.deepcopy(projection) if projection is not None else nn.Identity()
        self.head = copy.deepcopy(actor.mlp)
        self.discrete = loaded.discrete
        self.use_ped_map = "ped_map" in loaded.groups
        self.register_buffer("table", torch.as_tensor(DISCRETE_ACTIONS, dtype=torch.float32))
        w = loaded.config.env.world
        self.register_buffer("low", torch.tensor([0.0, -w.max_angular_speed]))
        self.register_buffer("high", torch.tensor([w.max_linear_speed, w.max_angular_speed]))

    def forward(self, sensor_map: torch.Tensor, ped_map: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        if self.use_ped_map:
            features = self.encoder([sensor_map, ped_map])
        else:
            features = self.encoder([sensor_map])
        if self.has_goal:
            features = torch.cat([features, self.goal_projection(self.normalizer(goal))], dim=-1)
        out = self.head(features)
        # Buffers read as Tensor | Module to mypy; jit.annotate says Tensor to both it and TorchScript
        # (which parses comments in forward, so no type: ignore can stand here).
        if self.discrete:
            table = torch.jit.annotate(torch.Tensor, self.table)
            return table[out.argmax(dim=-1)]
        low, high = torch.jit.annotate(torch.Tensor, self.low), torch.jit.annotate(torch.Tensor, self.high)
        return torch.maximum(torch.minimum(out, high), low)
