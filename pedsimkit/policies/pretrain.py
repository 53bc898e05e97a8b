"""Demonstration pretraining: behaviour cloning from an expert policy before PPO.

A fresh run with ``pretrain.expert`` set first drives its own training environments with the
expert (any registered unicycle policy; ``orca-unicycle`` by default: ORCA with perfect sensing,
steered by a differential-drive robot). Discrete variants execute and learn the nearest of the 28
(v, w) actions, so the recorded states are the ones the student's own actions lead to; continuous
variants learn the expert's commands as the Gaussian mean. The actor is fitted by cross-entropy
(mean squared error for continuous), the critic to the discounted returns of the demonstrations in
the learner's reward units; then PPO starts from these weights. The idea is CrowdNav's imitation
warm start (Chen et al. 2019); the paper trains from scratch, so this is off unless a config
turns it on.

Everything here runs on the run's device; observations are kept in float16 (the maps are 0/1 and
velocities below 2 m/s, so nothing is lost that matters), about 18 KB per transition.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
import torch
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field
from tensordict import TensorDict
from torch import nn
from tqdm import tqdm

from pedsimkit.envs.actions import DISCRETE_ACTIONS, nearest_discrete_action
from pedsimkit.errors import ConfigError
from pedsimkit.policies.distributed import average_gradients, global_sums
from pedsimkit.policies.lookahead import rollout_clearance
from pedsimkit.policies.mirror import mirror_costs, mirror_demonstrations
from pedsimkit.policies.shield import VETOED_COST

if TYPE_CHECKING:
    from pedsimkit.envs.batched import CrowdNavVecEnv

__all__ = [
    "Demonstrations",
    "PretrainConfig",
    "ScoresDiscreteActions",
    "ScoresObservedActions",
    "collect_demonstrations",
    "greedy_student",
    "held_out_fit",
    "merge_demonstrations",
    "near_obstacle_weights",
    "pretrain",
    "require_unicycle",
    "static_gap",
    "truncate_demonstrations",
]


class PretrainConfig(BaseModel):
    """``pretrain`` section of a training config; ``expert: null`` (the default) turns it off."""

    model_config = ConfigDict(extra="forbid")

    expert: str | None = Field(None, description="registered unicycle policy to imitate, e.g. orca-unicycle")
    expert_params: dict[str, Any] = Field(default_factory=dict, description="the expert's parameters")
    transitions: int = Field(60_000, ge=1, description="robot steps of demonstrations")
    epochs: int = Field(8, ge=1, description="passes over the demonstrations")
    batch_size: int = Field(256, ge=1)
    learning_rate: float = Field(1e-3, gt=0, description="Adam learning rate of the cloning (actor and critic)")
    weight_decay: float = Field(
        0.0, ge=0, description="> 0: AdamW with this decoupled weight decay instead of Adam (regularises the clone)"
    )
    fit_critic: bool = Field(True, description="also fit the critic to the demonstrations' discounted returns")
    dagger_rounds: int = Field(
        0, ge=0, description="DAgger rounds after the first cloning: the student drives, the expert labels"
    )
    dagger_transitions: int = Field(50_000, ge=1, description="robot steps collected per DAgger round")
    dagger_epochs: int = Field(4, ge=1, description="passes over all demonstrations after each DAgger round")
    critic_only_iterations: int = Field(
        5, ge=0, description="first PPO iterations after cloning that update the critic only"
    )
    seed_offset: int = Field(1_000_003, description="the demonstration scenes use seed + this")
    validation_transitions: int = Field(
        0,
        ge=0,
        description="robot steps of expert-driven demonstrations on scenes of their own, never learned from: "
        "pretrain.csv gives the clone's loss and accuracy on them after every epoch (0: none)",
    )
    soft_label_temperature: float = Field(
        0.0,
        ge=0,
        description="s; > 0: the discrete actor learns softmax(-cost / T) over the expert's action costs "
        "instead of its one best action (needs an expert that scores actions: lookahead-unicycle, whose costs "
        "are seconds, or ppo, whose costs are -log of its probabilities, so that T = 1 teaches them as they are)",
    )
    mirror: bool = Field(
        False,
        description="also learn every demonstration mirrored left-right (every other epoch): maps flipped "
        "across the heading, goal y and alpha and the turn rate negated",
    )
    regret_weight: float = Field(
        0.0,
        ge=0,
        description="1/s; > 0: the discrete actor's loss also holds this times its expected regret, the expert's "
        "cost (s) above the best action averaged over the actor's action probabilities, so it learns most where "
        "an action the expert sees colliding is likely (needs an expert with action_costs; 0: off)",
    )
    near_obstacle_weight: float = Field(
        1.0,
        ge=1.0,
        description="weight in the actor's cloning loss of a demonstration whose robot touches an obstacle or "
        "wall; it falls linearly to 1 at a gap of near_obstacle_gap (1: every state weighs the same)",
    )
    near_obstacle_gap: float = Field(
        1.0,
        gt=0,
        description="m; gap between the robot's disc and the nearest obstacle or wall from which on a "
        "demonstration weighs 1 (see near_obstacle_weight)",
    )
    vetoed_state_weight: float = Field(
        1.0,
        ge=1.0,
        description="weight in the actor's cloning loss of a demonstration in which a shielded ppo teacher "
        "vetoed some action (an action cost of VETOED_COST or more; 1: every state weighs the same); "
        "multiplies near_obstacle_weight's",
    )


@runtime_checkable
class ScoresDiscreteActions(Protocol):
    """An expert that scores the 28 discrete actions (``lookahead-unicycle`` does); its ``act`` must
    command ``DISCRETE_ACTIONS[argmin(costs)]`` for present robots (and zero for absent ones), which
    is what demonstrations then record without calling ``act``."""

    def action_costs(self, world: Any) -> NDArray[np.float64]:
        """(E, R, 28) s, lower is better, for every robot slot of every environment."""
        ...


@runtime_checkable
class ScoresObservedActions(Protocol):
    """An expert that scores the 28 discrete actions from the observation (the ``ppo`` policy does:
    -log of its action probabilities, the shield's vetoes excluded); its choice is the argmin."""

    def observed_action_costs(self, observation: Mapping[str, NDArray[np.float32]]) -> NDArray[np.float64]:
        """(E, R, 28) costs, lower is better, for (E, R, ...) per-slot observations."""
        ...


def scores_actions(expert: Any) -> bool:
    """Whether ``expert`` scores the 28 discrete actions (from the world state or the observation;
    an expert whose ``scores_discrete_actions`` is False, such as a continuous ``ppo`` policy, does not)."""
    if not getattr(expert, "scores_discrete_actions", True):
        return False
    return isinstance(expert, ScoresDiscreteActions | ScoresObservedActions)


@dataclass
class Demonstrations:
    """Recorded expert transitions.

    Attributes:
        observations: {key: (N, *shape) float16}, the groups the networks read.
        actions: (N,) int64 action indices (discrete) or (N, 2) float32 (v, w) commands.
        returns: (N,) float32 discounted return from each state, in the learner's reward units;
            NaN where the episode had not ended when collection stopped.
        success_rate: share of the finished demonstration episodes that reached the goal.
        episodes: finished demonstration episodes.
        action_costs: (N, 28) float32 s, the expert's cost of every discrete action in each state
            (lower is better), when the expert scores them (:class:`ScoresDiscreteActions`); else None.
        obstacle_gap: (N,) float32 m, the gap between the robot's disc and the nearest static
            obstacle or wall in each state (negative: overlapping; inf: none in the scene), or None
            where it was not recorded.
    """

    observations: dict[str, NDArray[np.float16]]
    actions: NDArray[Any]
    returns: NDArray[np.float32]
    success_rate: float
    episodes: int
    action_costs: NDArray[np.float32] | None = None
    obstacle_gap: NDArray[np.float32] | None = None


def _joined(first: NDArray[Any] | None, second: NDArray[Any] | None) -> NDArray[Any] | None:
    """Both arrays end to end, or None where either set lacks them."""
    return None if first is None or second is None else np.concatenate([first, second])


def merge_demonstrations(first: Demonstrations, second: Demonstrations) -> Demonstrations:
    """Both sets in one (DAgger aggregates every round's data)."""
    total = first.episodes + second.episodes
    rates = [(r, n) for r, n in ((first.success_rate, first.episodes), (second.success_rate, second.episodes)) if n]
    return Demonstrations(
        observations={k: np.concatenate([v, second.observations[k]]) for k, v in first.observations.items()},
        actions=np.concatenate([first.actions, second.actions]),
        returns=np.concatenate([first.returns, second.returns]),
        success_rate=sum(r * n for r, n in rates) / total if total else math.nan,
        episodes=total,
        action_costs=_joined(first.action_costs, second.action_costs),
        obstacle_gap=_joined(first.obstacle_gap, second.obstacle_gap),
    )


def truncate_demonstrations(demos: Demonstrations, count: int) -> Demonstrations:
    """The first ``count`` transitions (data-parallel ranks clone on sets of one size)."""
    if count >= len(demos.returns):
        return demos
    return Demonstrations(
        observations={k: v[:count] for k, v in demos.observations.items()},
        actions=demos.actions[:count],
        returns=demos.returns[:count],
        success_rate=demos.success_rate,
        episodes=demos.episodes,
        action_costs=None if demos.action_costs is None else demos.action_costs[:count],
        obstacle_gap=None if demos.obstacle_gap is None else demos.obstacle_gap[:count],
    )


def require_unicycle(expert: Any) -> None:
    """Raise ConfigError unless ``expert`` commands (v, w) like the robot it teaches."""
    if expert.kinematics != "unicycle":
        raise ConfigError(f"pretrain.expert {expert.name!r} is {expert.kinematics}; it must be a unicycle policy")


def collect_demonstrations(
    env: CrowdNavVecEnv,
    expert: Any,
    groups: list[str],
    transitions: int,
    discrete: bool,
    gamma: float,
    reward_scale: float,
    student: Callable[[dict[str, NDArray[np.float32]]], NDArray[Any]] | None = None,
    progress: str | None = None,
) -> Demonstrations:
    """Label about ``transitions`` robot steps of ``env`` with ``expert``'s actions.

    The expert also drives, unless ``student`` is given (DAgger): then ``student(observation)``,
    (A,) indices or (A, 2) commands, picks the executed actions, and the returns are the student's.
    ``success_rate`` is that of whoever drove. ``progress``: the label of a progress bar over the
    steps (the driver's success rate so far, ETA), or None for none.

    Raises:
        ConfigError: the expert is not a unicycle policy, or returned NaN/inf or a wrong shape.
    """
    require_unicycle(expert)
    steps = max(1, math.ceil(transitions / env.num_agents))
    agents = env.num_agents
    observation = env.observe()
    stored = {k: np.empty((steps, agents, *observation[k].shape[1:]), np.float16) for k in groups}
    actions = np.empty((steps, agents), np.int64) if discrete else np.empty((steps, agents, 2), np.float32)
    # An expert that scores the 28 actions is asked for the scores, and its choice is their argmin.
    scored = discrete and scores_actions(expert)
    costs = np.empty((steps, agents, len(DISCRETE_ACTIONS)), np.float32) if scored else None
    rewards = np.empty((steps, agents), np.float32)
    dones = np.empty((steps, agents), bool)
    present = np.empty((steps, agents), bool)
    gaps = np.empty((steps, agents), np.float32)
    successes: list[bool] = []
    per_slot_shape = (env.config.num_envs, env.world.state.robots.count)
    bar = tqdm(total=steps * agents, desc=progress, unit="step", disable=progress is None)
    for t in range(steps):
        for k in groups:
            stored[k][t] = observation[k]
        present[t] = env.world.state.robots.present[env.agent_env, env.agent_robot]
        gaps[t] = static_gap(env.world.state)[env.agent_env, env.agent_robot]
        # As in evaluation, a policy that reads the world state gets an empty observation.
        per_slot: dict[str, NDArray[np.float32]] = {}
        if not expert.uses_world_state:
            for k, v in observation.items():
                per_slot[k] = np.zeros((*per_slot_shape, *v.shape[1:]), np.float32)
                per_slot[k][env.agent_env, env.agent_robot] = v
        if costs is not None:
            scores = np.asarray(
                expert.action_costs(env.world.state)
                if isinstance(expert, ScoresDiscreteActions)
                else expert.observed_action_costs(per_slot),
                dtype=np.float64,
            )
            if scores.shape != (*per_slot_shape, len(DISCRETE_ACTIONS)) or not np.all(np.isfinite(scores)):
                raise ConfigError(
                    f"pretrain.expert {expert.name!r} returned action costs of shape {scores.shape} or a "
                    f"NaN/inf; expected finite (E, R, 28) = {(*per_slot_shape, len(DISCRETE_ACTIONS))}"
                )
            commands = DISCRETE_ACTIONS[scores.argmin(axis=-1)]
            commands[~env.world.state.robots.present] = 0.0
            costs[t] = scores[env.agent_env, env.agent_robot]
        else:
            commands = np.asarray(expert.act(per_slot, env.world.state), dtype=np.float64)
        if commands.shape != (*per_slot_shape, 2) or not np.all(np.isfinite(commands)):
            raise ConfigError(
                f"pretrain.expert {expert.name!r} returned shape {commands.shape} or a NaN/inf; "
                f"expected finite (E, R, 2) = {(*per_slot_shape, 2)} commands"
            )
        per_agent = commands[env.agent_env, env.agent_robot]
        labels = nearest_discrete_action(per_agent) if discrete else per_agent
        actions[t] = labels
        executed = labels if student is None else student(observation)
        observation, reward, terminated, truncated, info = env.step(executed)
        rewards[t] = reward * reward_scale
        dones[t] = terminated | truncated
        successes.extend(info.arrived[info.finished].tolist())  # a cut episode neither succeeded nor failed
        bar.update(agents)
        if successes and (t % 20 == 0 or t == steps - 1):
            bar.set_postfix(success=f"{np.mean(successes):.2f}", episodes=len(successes))
    bar.close()
    # Discounted returns, backwards; a time-out ends the sum (its tail is unknown: the critic is
    # taught the truncated value there, as PPO's bootstrapping would); unfinished tails are NaN.
    returns = np.full((steps, agents), np.nan, np.float32)
    running = np.full(agents, np.nan, np.float32)
    for t in range(steps - 1, -1, -1):
        running = np.where(dones[t], rewards[t], rewards[t] + gamma * running)
        returns[t] = running
    # A robot waiting for a free spot to respawn sees zeros: not a demonstration.
    keep = present.reshape(-1)
    return Demonstrations(
        observations={k: v.reshape(steps * agents, *v.shape[2:])[keep] for k, v in stored.items()},
        actions=actions.reshape(steps * agents, *actions.shape[2:])[keep],
        returns=returns.reshape(-1)[keep],
        success_rate=float(np.mean(successes)) if successes else math.nan,
        episodes=len(successes),
        action_costs=None if costs is None else costs.reshape(steps * agents, -1)[keep],
        obstacle_gap=gaps.reshape(-1)[keep],
    )


def static_gap(world: Any) -> NDArray[np.float64]:
    """(E, R) m: the gap between each robot's disc and the nearest static obstacle or room wall now
    (negative where they overlap, inf where the scene has none)."""
    poses = world.robots.position[:, :, None, None, :]  # (E, R, 1, 1, 2): one sample at t = 0
    return rollout_clearance(world, poses, np.zeros(1))[1][..., 0, 0]


def near_obstacle_weights(gap: torch.Tensor, config: PretrainConfig) -> torch.Tensor:
    """(N,) cloning-loss weights for demonstrations at ``gap`` (N,) m from the static world:
    ``near_obstacle_weight`` at contact (or overlap), falling linearly to 1 at ``near_obstacle_gap``."""
    closeness = (1.0 - gap / config.near_obstacle_gap).clamp(0.0, 1.0)
    return 1.0 + (config.near_obstacle_weight - 1.0) * closeness


def greedy_student(
    actor: nn.Module, groups: list[str], device: torch.device, discrete: bool
) -> Callable[[dict[str, NDArray[np.float32]]], NDArray[Any]]:
    """The actor's most probable action (discrete, (A,)) or mean command ((A, 2)) for an observation."""

    def act(observation: dict[str, NDArray[np.float32]]) -> NDArray[Any]:
        batch = TensorDict(
            {k: torch.from_numpy(observation[k]).to(device) for k in groups}, batch_size=[len(observation[groups[0]])]
        )
        was_training = actor.training
        actor.eval()
        with torch.inference_mode():
            out = actor(batch).cpu().numpy()
        actor.train(was_training)
        return out[:, 0].astype(np.int64) if discrete else out.astype(np.float64)

    return act


def _head(model: nn.Module, batch: TensorDict) -> torch.Tensor:
    """The model's raw output (logits, Gaussian mean or value) for a batch."""
    out: torch.Tensor = model.mlp(model.get_latent(batch))  # type: ignore[operator]  # nn.Module attributes type as Tensor | Module
    return out


def _batch(observations: dict[str, NDArray[np.float16]], rows: NDArray[np.int64], device: torch.device) -> TensorDict:
    """The stored (float16) observations of ``rows`` as a float32 TensorDict on ``device`` (a copy)."""
    return TensorDict(
        {k: torch.from_numpy(v[rows].astype(np.float32)).to(device) for k, v in observations.items()},
        batch_size=[len(rows)],
    )


def held_out_fit(
    actor: nn.Module, validation: Demonstrations | None, discrete: bool, device: torch.device
) -> dict[str, float]:
    """``val_actor_loss`` (cross-entropy with the expert's best action, or squared error of the
    mean), ``val_accuracy`` and ``val_regret`` (s: the expert's cost of the actor's most probable
    action minus that of its own, where the expert scores actions) of the actor on ``validation``,
    in eval mode; NaN for what cannot be measured."""
    if validation is None:
        return {"val_actor_loss": math.nan, "val_accuracy": math.nan, "val_regret": math.nan}
    was_training = actor.training
    actor.eval()
    loss_sum, hits, regret, n = 0.0, 0.0, 0.0, len(validation.returns)
    scored = discrete and validation.action_costs is not None
    with torch.inference_mode():
        for rows in np.array_split(np.arange(n), max(1, math.ceil(n / 2048))):
            batch = _batch(validation.observations, rows, device)
            target = torch.from_numpy(validation.actions[rows]).to(device)
            out = _head(actor, batch)
            if discrete:
                loss_sum += float(nn.functional.cross_entropy(out, target, reduction="sum"))
                hits += float((out.argmax(-1) == target).sum())
                if scored:
                    assert validation.action_costs is not None
                    cost = torch.from_numpy(validation.action_costs[rows]).to(device)
                    chosen = cost.gather(1, out.argmax(-1, keepdim=True))[:, 0]
                    regret += float((chosen - cost.min(dim=-1).values).sum())
            else:
                loss_sum += float(nn.functional.mse_loss(out, target, reduction="sum")) / target.shape[-1]
    actor.train(was_training)
    loss_sum, hits, regret, total = global_sums([loss_sum, hits, regret, float(n)])  # over every rank's share
    return {
        "val_actor_loss": loss_sum / total,
        "val_accuracy": hits / total if discrete else math.nan,
        "val_regret": regret / total if scored else math.nan,
    }


@dataclass
class PretrainResult:
    """What cloning achieved: per epoch the actor loss, action accuracy (discrete) and critic loss;
    and the seconds it took."""

    epochs: list[dict[str, float]]
    seconds: float


def pretrain(
    actor: nn.Module,
    critic: nn.Module | None,
    demos: Demonstrations,
    config: PretrainConfig,
    discrete: bool,
    device: torch.device,
    generator: torch.Generator,
    epochs: int | None = None,
    new_from: int = 0,
    progress: str | None = None,
    validation: Demonstrations | None = None,
) -> PretrainResult:
    """Fit ``actor`` (and ``critic``) to ``demos`` in place for ``epochs`` (default
    ``config.epochs``); see the module docstring. The goal normaliser is updated with the
    demonstrations from index ``new_from`` on (the ones it has not seen). ``progress``: the label of
    a progress bar over the mini-batches (accuracy, ETA), or None for none. After every epoch the
    actor's fit to ``validation`` (never learned from) joins the epoch's record: ``val_actor_loss``,
    ``val_accuracy`` and ``val_regret`` of :func:`held_out_fit`.

    Raises:
        ConfigError: ``soft_label_temperature`` or ``regret_weight`` is set but ``demos`` hold no
            action costs."""
    start = time.time()
    n = len(demos.returns)
    epochs = config.epochs if epochs is None else epochs

    def batch_of(index: torch.Tensor) -> TensorDict:
        return _batch(demos.observations, index.numpy(), device)

    actor.train()
    if critic is not None:
        critic.train()
    # The goal normaliser first sees the whole demonstration set, so cloning fits normalised inputs.
    for model in (actor, critic):
        if model is not None:
            for chunk in torch.arange(new_from, n).split(4096):
                model.update_normalization(batch_of(chunk))  # type: ignore[operator]  # a MapNavModel method, typed via nn.Module
    params = list(actor.parameters())
    fit_critic = config.fit_critic and critic is not None
    if fit_critic:
        assert critic is not None
        params += list(critic.parameters())
    optimizer = (
        torch.optim.AdamW(params, lr=config.learning_rate, weight_decay=config.weight_decay)
        if config.weight_decay > 0
        else torch.optim.Adam(params, lr=config.learning_rate)
    )
    actions = torch.from_numpy(demos.actions).to(device)
    returns = torch.from_numpy(demos.returns).to(device)
    temperature = config.soft_label_temperature if discrete else 0.0
    regret_weight = config.regret_weight if discrete else 0.0
    for field, setting in (("soft_label_temperature", temperature), ("regret_weight", regret_weight)):
        if setting > 0 and demos.action_costs is None:
            raise ConfigError(
                f"pretrain.{field} needs an expert that scores the 28 actions (action_costs), "
                f"which {config.expert!r} does not"
            )
    costs = torch.from_numpy(demos.action_costs).to(device) if temperature > 0 or regret_weight > 0 else None
    weights = None
    if config.near_obstacle_weight > 1.0:
        if demos.obstacle_gap is None:
            raise ConfigError("pretrain.near_obstacle_weight needs demonstrations that record the obstacle gap")
        weights = near_obstacle_weights(torch.from_numpy(demos.obstacle_gap).to(device), config)
    if config.vetoed_state_weight > 1.0:
        if demos.action_costs is None:
            raise ConfigError("pretrain.vetoed_state_weight needs an expert that scores the 28 actions (a ppo teacher)")
        vetoed = torch.from_numpy(demos.action_costs.max(axis=1) >= VETOED_COST).to(device)
        boost = 1.0 + (config.vetoed_state_weight - 1.0) * vetoed.float()
        weights = boost if weights is None else weights * boost
    history: list[dict[str, float]] = []
    bar = tqdm(total=epochs * math.ceil(n / config.batch_size), desc=progress, unit="batch", disable=progress is None)
    for epoch in range(epochs):
        order = torch.randperm(n, generator=generator)
        totals = {"actor_loss": 0.0, "accuracy": 0.0, "critic_loss": 0.0}
        batches = 0
        for index in order.split(config.batch_size):
            batch = batch_of(index)
            target = actions[index.to(device)]
            cost = None if costs is None else costs[index.to(device)]
            if config.mirror:  # each sample alternates between as recorded and mirrored, epoch by epoch
                flip = ((index + epoch) % 2 == 1).to(device)
                target = mirror_demonstrations(batch, target, flip)
                cost = None if cost is None else mirror_costs(cost, flip)
            out = _head(actor, batch)
            if discrete:
                if temperature <= 0:
                    per_sample = nn.functional.cross_entropy(out, target, reduction="none")
                else:  # the expert's preference over all 28 actions, not only its best one
                    assert cost is not None
                    soft = torch.softmax(-cost / temperature, dim=-1)
                    per_sample = nn.functional.cross_entropy(out, soft, reduction="none")
                if regret_weight > 0:
                    # Cross-entropy barely notices a little probability on a disastrous action; the
                    # expected regret weighs it by how disastrous (a predicted collision: 20-40 s).
                    assert cost is not None
                    regret = cost - cost.min(dim=-1, keepdim=True).values
                    per_sample = per_sample + regret_weight * (torch.softmax(out, dim=-1) * regret).sum(dim=-1)
                totals["accuracy"] += float((out.argmax(-1) == target).float().mean())
            else:
                per_sample = nn.functional.mse_loss(out, target, reduction="none").mean(dim=-1)
            if weights is None:
                loss = per_sample.mean()
            else:  # a weighted mean: the batch's loss scale stays that of unweighted cloning
                weight = weights[index.to(device)]
                loss = (weight * per_sample).sum() / weight.sum()
            totals["actor_loss"] += loss.item()
            if fit_critic:
                assert critic is not None
                value_target = returns[index.to(device)]
                known = torch.isfinite(value_target)
                if bool(known.any()):
                    value = _head(critic, batch)[:, 0]
                    critic_loss = nn.functional.mse_loss(value[known], value_target[known])
                    loss = loss + critic_loss
                    totals["critic_loss"] += critic_loss.item()
            optimizer.zero_grad()
            loss.backward()
            average_gradients(params)  # data-parallel ranks: one step on the mean gradient
            optimizer.step()
            batches += 1
            bar.update()
            if batches % 50 == 0 and discrete:
                bar.set_postfix(epoch=epoch, accuracy=f"{totals['accuracy'] / batches:.3f}")
            elif batches % 50 == 0:  # a continuous head has no accuracy: its bar shows the squared error
                bar.set_postfix(epoch=epoch, loss=f"{totals['actor_loss'] / batches:.3f}")
        record = {"epoch": float(epoch), **{k: v / max(batches, 1) for k, v in totals.items()}}
        if not discrete:
            record["accuracy"] = math.nan  # as held_out_fit's val_accuracy
        history.append({**record, **held_out_fit(actor, validation, discrete, device)})
    bar.close()
    return PretrainResult(history, time.time() - start)
