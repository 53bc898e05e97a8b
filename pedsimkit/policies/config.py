"""Training configuration: one YAML file describes a run (docs/training.md).

Validated on load; an error names the file and the field path, e.g.
``configs/x.yaml: algorithm.learning_rate: Input should be greater than 0 (got -1)``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from pedsimkit._inputs import MAX_CONFIG_BYTES, load_yaml_file
from pedsimkit._limits import check_path_component
from pedsimkit.core.plugins import format_validation_error
from pedsimkit.envs.config import DEFAULT_SENSORS, EnvConfig
from pedsimkit.errors import ConfigError
from pedsimkit.policies.mirror import mirror_check
from pedsimkit.policies.network import NetworkConfig
from pedsimkit.policies.pretrain import PretrainConfig
from pedsimkit.policies.shield import mover_velocity_scale

__all__ = [
    "PAPER_TRAINING",
    "VARIANTS",
    "AlgorithmConfig",
    "PolicyConfig",
    "RunnerConfig",
    "ShieldVetoConfig",
    "TrainConfig",
    "build_rsl_config",
    "load_train_config",
    "training_departures",
]

VARIANTS: dict[str, dict[str, Any]] = {
    "psd": {"action": "discrete", "groups": ["sensor_map", "ped_map", "goal"]},
    "psc": {"action": "continuous", "groups": ["sensor_map", "ped_map", "goal"]},
    "sd": {"action": "discrete", "groups": ["sensor_map", "goal"]},
}
"""The paper's variants: PPO-PSD (discrete, both maps), PPO-PSC (continuous, both maps), PPO-SD
(discrete, sensor map only)."""

PRIVILEGED_KEY = "crowd_state"
"""Observation key of the ``crowd-state`` sensor that a privileged critic reads."""


class PolicyConfig(BaseModel):
    """Which variant and the open details of its network."""

    model_config = ConfigDict(extra="forbid")

    variant: Literal["psd", "psc", "sd"] = "psd"
    network: NetworkConfig = Field(default_factory=NetworkConfig)
    init_std: float = Field(0.3, gt=0, description="continuous head: initial action std (v m/s, w rad/s)")
    goal_normalization: bool = Field(True, description="running mean/std normalisation of the target pose")
    critic: Literal["paper", "privileged"] = Field(
        "paper",
        description="paper: the value network is the actor's architecture on the same maps; privileged: an MLP "
        "over the crowd-state sensor (exact pedestrian states and a 360-degree obstacle scan), used in training "
        "only (an asymmetric critic; the actor is unchanged)",
    )
    critic_hidden_dims: tuple[int, ...] = Field(
        (256, 256), min_length=1, description="privileged critic: hidden layers of its MLP"
    )
    critic_state: dict[str, Any] = Field(
        default_factory=dict,
        description="privileged critic: crowd-state sensor parameters (neighbors, scan_beams, ...)",
    )


class ShieldVetoConfig(BaseModel):
    """``algorithm.shield_veto``: PPO's loss also holds ``coef`` x -log(probability of the actions the
    action shield lets through), the shield of :mod:`pedsimkit.policies.shield` checked on every
    mini-batch's own maps, so that the network learns to stop proposing what the shield would refuse
    (experiment X learned part of it: docs/training.md, "The shield's vetoes in PPO's loss")."""

    model_config = ConfigDict(extra="forbid")

    coef: float = Field(1.0, gt=0, description="the term's weight against PPO's surrogate loss")
    horizon: float = Field(0.6, gt=0, description="s each action is held in the shield's check")
    margin: float = Field(0.05, ge=0, description="m added to the robot's radius")
    radius: float = Field(0.17, gt=0, description="m, the robot's radius (the scenarios': 0.17)")
    movers: bool = Field(
        True, description="predict the pedestrian map's movers at their velocity (needs an absolute-velocity ped-map)"
    )


class AlgorithmConfig(BaseModel):
    """PPO hyper-parameters (rsl-rl's names); defaults from the paper's Table I where it gives them."""

    model_config = ConfigDict(extra="forbid")

    learning_rate: float = Field(5e-5, gt=0, description="policy learning rate (paper: 5e-5)")
    critic_learning_rate: float | None = Field(
        1e-3, gt=0, description="value learning rate (paper: 1e-3); None: one rate"
    )
    reward_scale: float = Field(
        0.01,
        gt=0,
        description="the learner sees reward x this (the paper is silent on normalisation): 0.01 keeps value "
        "targets near +-10 instead of +-1000; logged returns stay in the paper's units",
    )
    gamma: float = Field(0.99, gt=0, le=1, description="discount (paper: 0.99)")
    lam: float = Field(0.95, ge=0, le=1, description="GAE lambda")
    clip_param: float = Field(0.2, gt=0)
    num_learning_epochs: int = Field(5, ge=1)
    num_mini_batches: int = Field(4, ge=1)
    entropy_coef: float = Field(0.01, ge=0)
    value_loss_coef: float = Field(1.0, ge=0)
    max_grad_norm: float = Field(1.0, gt=0)
    use_clipped_value_loss: bool = Field(
        False, description="rsl-rl clips value updates to +-clip_param, far too tight for the paper's +-500 rewards"
    )
    schedule: Literal["fixed", "adaptive"] = "fixed"
    desired_kl: float = Field(0.01, gt=0)
    mirror: bool = Field(
        False,
        description="every PPO mini-batch also learns its samples mirrored left-right (rsl-rl's symmetry data "
        "augmentation, Mittal et al. 2024): twice the samples per update, at about twice the update's cost; "
        "on the paper's mixture it lowered success (docs/training.md, experiment K)",
    )
    clone_kl: float = Field(
        0.0,
        ge=0,
        description="> 0: PPO's loss also holds this x KL(pi || pi_start), pi_start the actor PPO started from "
        "(the clone of pretrain.expert, or runner.init_from's), frozen: PPO stays near it where it was sure, "
        "such as off an action it learned collides (discrete variants; 0: off)",
    )
    shield_veto: ShieldVetoConfig | None = Field(
        None,
        description="PPO's loss also penalises the probability of the actions an action shield over the "
        "observation's maps would veto (discrete variants; not with clone_kl: one extra-loss hook)",
    )

    @model_validator(mode="after")
    def _split_needs_fixed(self) -> AlgorithmConfig:
        if self.critic_learning_rate is not None and self.schedule != "fixed":
            raise ValueError("schedule 'adaptive' uses one learning rate: set critic_learning_rate to null")
        return self


class RunnerConfig(BaseModel):
    """Iterations, rollout size, checkpoints."""

    model_config = ConfigDict(extra="forbid")

    iterations: int = Field(500, ge=1, description="PPO updates in the whole run")
    transitions_per_update: int = Field(2048, ge=1, description="paper's buffer size: rollout = this many robot steps")
    save_interval: int = Field(25, ge=1, description="checkpoint every this many iterations (and at the end)")
    keep_checkpoints: int = Field(5, ge=1, description="older checkpoints are deleted beyond this many")
    rollout_threads: int | None = Field(
        1,
        ge=1,
        description="torch threads while collecting (small batches: 1 thread is fastest, and much faster "
        "on a busy machine); None: torch's default",
    )
    learn_threads: int | None = Field(
        None, ge=1, description="torch threads during the PPO update; None: torch's default"
    )
    init_from: str | None = Field(
        None,
        description="a checkpoint or policy file whose networks start the run (fine-tuning, or several PPO "
        "settings from one clone); the optimiser and the iteration count start afresh; with pretrain.expert the "
        "demonstration pretraining starts from these networks instead of random ones (distilling a teacher "
        "into a trained policy); pretrain.critic_only_iterations applies either way",
    )
    rank_environments: Literal["split", "copy"] = Field(
        "split",
        description="under torchrun: split deals the config's environments (and demonstrations) out to the "
        "ranks, so an update sees transitions_per_update robot steps as in one process (the same algorithm, "
        "faster); copy gives every rank all of them (rsl-rl's convention: world_size times the batch)",
    )


class LoggingConfig(BaseModel):
    """Where logs go."""

    model_config = ConfigDict(extra="forbid")

    tensorboard: bool = True
    git_diff: bool = Field(
        False,
        description="let rsl-rl store tensorboard/git/<repo>.diff, a diff of the working tree (opt-in: a shared "
        "run directory would publish uncommitted work)",
    )
    progress_bar: bool = True
    rrd: str | None = Field(None, description="rerun recording of the training curves (and evaluation episodes)")
    rrd_episode_every: int = Field(
        0, ge=0, description="record one evaluation episode (random-orca) at every n-th checkpoint; 0: none"
    )


class TrainConfig(BaseModel):
    """A training run: environments, policy, algorithm, runner, seed, device, logging."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field("run", description="run directory name under runs/ (one path component)")
    seed: int = Field(0, ge=0, le=2**32 - 1, description="unsigned 32-bit seed of every random stream")
    device: str = Field("cpu", description="cpu or cuda[:k]; under torchrun each rank uses cuda:LOCAL_RANK")
    env: EnvConfig = Field(default_factory=EnvConfig)
    policy: PolicyConfig = Field(default_factory=PolicyConfig)
    algorithm: AlgorithmConfig = Field(default_factory=AlgorithmConfig)
    runner: RunnerConfig = Field(default_factory=RunnerConfig)
    pretrain: PretrainConfig = Field(default_factory=PretrainConfig)
    logging: LoggingConfig = Field(default_factory=LoggingConfig)

    @field_validator("name")
    @classmethod
    def _one_path_component(cls, name: str) -> str:
        try:
            return check_path_component(name, "name")
        except ConfigError:  # pydantic names the field and the value
            raise ValueError("must be one directory name: no '/', no leading '.' (--run-dir goes elsewhere)") from None

    @model_validator(mode="after")
    def _anchor_has_a_start(self) -> TrainConfig:
        if self.algorithm.clone_kl > 0:
            if self.pretrain.expert is None and self.runner.init_from is None:
                raise ValueError(
                    "algorithm.clone_kl keeps PPO near the actor it starts from: set pretrain.expert or "
                    "runner.init_from (from random weights there is nothing to stay near)"
                )
            if VARIANTS[self.policy.variant]["action"] != "discrete":
                raise ValueError("algorithm.clone_kl is for the discrete variants (psd, sd)")
        return self

    @model_validator(mode="after")
    def _shield_veto_possible(self) -> TrainConfig:
        veto = self.algorithm.shield_veto
        if veto is None:
            return self
        if VARIANTS[self.policy.variant]["action"] != "discrete":
            raise ValueError("algorithm.shield_veto: the shield vetoes among the 28 discrete actions (psd, sd)")
        if self.algorithm.clone_kl > 0:
            raise ValueError("algorithm.shield_veto and algorithm.clone_kl share rsl-rl's one extra-loss hook")
        try:
            scale = mover_velocity_scale(self.env.sensors, self.observation_groups, veto.movers)
        except ValueError as error:
            raise ValueError(f"algorithm.shield_veto: {error}") from None
        if veto.movers and scale is None:
            raise ValueError(
                "algorithm.shield_veto.movers: needs the variant to read a ped-map with absolute velocities on the "
                "sensor map's grid (set movers: false to check the sensor map as it is)"
            )
        return self

    @model_validator(mode="after")
    def _mirror_possible(self) -> TrainConfig:
        for field, wanted in (("pretrain.mirror", self.pretrain.mirror), ("algorithm.mirror", self.algorithm.mirror)):
            if wanted:
                try:
                    mirror_check(self.env.sensors, self.training_groups, field)
                except ConfigError as exc:
                    raise ValueError(str(exc)) from None
        return self

    @model_validator(mode="after")
    def _variant_consistent(self) -> TrainConfig:
        variant = VARIANTS[self.policy.variant]
        if self.env.action != variant["action"]:
            raise ValueError(
                f"policy.variant {self.policy.variant!r} needs env.action {variant['action']!r}, "
                f"got {self.env.action!r}"
            )
        return self

    def num_steps_per_env(self, num_agents: int) -> int:
        """Rollout length per agent so that one update sees >= ``transitions_per_update`` robot steps."""
        return max(1, math.ceil(self.runner.transitions_per_update / num_agents))

    @property
    def observation_groups(self) -> list[str]:
        """Observation keys the variant's network (the actor) reads."""
        groups: list[str] = VARIANTS[self.policy.variant]["groups"]
        return groups

    @property
    def critic_groups(self) -> list[str]:
        """Observation keys the value network reads: the actor's, or the privileged ``crowd_state``."""
        return [PRIVILEGED_KEY] if self.policy.critic == "privileged" else self.observation_groups

    @property
    def training_groups(self) -> list[str]:
        """Every key the actor or the critic reads (what a rollout or a demonstration must store)."""
        return list(dict.fromkeys([*self.observation_groups, *self.critic_groups]))


PAPER_TRAINING: dict[str, float] = {
    "algorithm.learning_rate": 5e-5,
    "algorithm.critic_learning_rate": 1e-3,
    "algorithm.gamma": 0.99,
    "runner.transitions_per_update": 2048,
    "env.max_episode_steps": 200,
}
"""The paper's Table I values of the training procedure, by config field."""


def _field(config: BaseModel, dotted: str) -> Any:
    value: Any = config
    for part in dotted.split("."):
        value = getattr(value, part)
    return value


def training_departures(config: TrainConfig) -> list[str]:
    """How a training config departs from the paper's procedure, one short phrase each (empty: none).

    Compared: the Table I values (:data:`PAPER_TRAINING`); the reward, world, network and sensor
    settings against their defaults (the paper's as pedsimkit reads it; PPO-SD without the
    pedestrian map); the resets, which the paper leaves open, against pedsimkit's defaults; the
    critic; and the starting point (the paper trains from scratch). The environment mixture is not
    compared: PPO-ORCA and PPO-SFM train on one strategy by design.
    """
    out = [
        f"{name} {_field(config, name):g} (paper {paper:g})"
        for name, paper in PAPER_TRAINING.items()
        if _field(config, name) != paper
    ]
    sections: tuple[tuple[str, BaseModel], ...] = (
        ("env.reward", config.env.reward),
        ("env.world", config.env.world),
        ("policy.network", config.policy.network),
    )
    for section, model in sections:
        defaults = type(model)()
        out += [
            f"{section}.{k} {getattr(model, k)!r} (default {getattr(defaults, k)!r})"
            for k in type(model).model_fields
            if getattr(model, k) != getattr(defaults, k)
        ]
    # How training resets and respawns: the paper does not say, so these are choices, named when
    # they differ from pedsimkit's defaults (they change what training sees as much as a reward does).
    env_defaults = type(config.env)()
    out += [
        f"env.{k} {getattr(config.env, k)!r} (default {getattr(env_defaults, k)!r}; the paper does not say)"
        for k in ("robot_reset", "scene_max_steps", "spawn_clearance", "behavior_params")
        if getattr(config.env, k) != getattr(env_defaults, k)
    ]
    paper_sensors = {k: v for k, v in DEFAULT_SENSORS.items() if config.policy.variant != "sd" or k != "ped-map"}
    if config.env.sensors not in (DEFAULT_SENSORS, paper_sensors):
        for name in sorted(set(config.env.sensors) | set(paper_sensors)):
            if config.env.sensors.get(name) != paper_sensors.get(name):
                shown = config.env.sensors.get(name, "not used")
                out.append(f"env.sensors.{name}: {shown} (paper: {paper_sensors.get(name, 'not used')})")
    if config.policy.critic != "paper":
        out.append(f"policy.critic {config.policy.critic} (paper: the actor's network)")
    if config.algorithm.mirror:
        out.append("algorithm.mirror: PPO also learns every rollout sample mirrored left-right")
    if config.algorithm.shield_veto is not None:
        veto = config.algorithm.shield_veto
        out.append(
            f"algorithm.shield_veto {veto.coef:g}: PPO's loss penalises the probability of the actions a "
            f"{veto.horizon:g} s action shield over the maps vetoes"
        )
    if config.algorithm.clone_kl > 0:
        kl = config.algorithm.clone_kl
        out.append(f"algorithm.clone_kl {kl:g}: PPO's loss holds KL to the actor it started from")
    pretrain = config.pretrain
    if pretrain.expert is not None:
        clone = f"starts by cloning {pretrain.expert} ({pretrain.transitions:,} demonstrations"
        if pretrain.expert_params:
            settings = ", ".join(f"{k} {v}" for k, v in sorted(pretrain.expert_params.items()))
            clone += f", expert with {settings}"
        if pretrain.dagger_rounds:
            clone += f", {pretrain.dagger_rounds} DAgger rounds of {pretrain.dagger_transitions:,}"
        out.append(clone + "; the paper trains from scratch)")
        # One phrase per cloning option, so that two recipes that differ in one option show that
        # option alone in the report's list of what else differs.
        if pretrain.mirror:
            out.append("pretrain.mirror: every demonstration is also learned mirrored left-right")
        if pretrain.soft_label_temperature > 0:
            out.append(
                f"pretrain.soft_label_temperature {pretrain.soft_label_temperature:g}: the clone learns soft labels "
                f"at {pretrain.soft_label_temperature:g} s over the expert's action costs (discrete actions only)"
            )
        if pretrain.regret_weight > 0:
            out.append(
                f"pretrain.regret_weight {pretrain.regret_weight:g}: the expected regret in the loss "
                f"at {pretrain.regret_weight:g}/s"
            )
        if pretrain.weight_decay > 0:
            out.append(f"pretrain.weight_decay {pretrain.weight_decay:g} (AdamW)")
        if pretrain.vetoed_state_weight > 1:
            out.append(
                f"pretrain.vetoed_state_weight {pretrain.vetoed_state_weight:g}: states where the teacher's shield "
                "vetoed an action weighted up"
            )
        if pretrain.near_obstacle_weight > 1:
            out.append(
                f"pretrain.near_obstacle_weight {pretrain.near_obstacle_weight:g}: states near obstacles weighted "
                f"up to {pretrain.near_obstacle_weight:g}x within {pretrain.near_obstacle_gap:g} m"
            )
    if config.runner.init_from is not None:
        out.append(f"starts from the networks of {config.runner.init_from} (the paper trains from scratch)")
        if config.pretrain.expert is not None:
            out.append(f"pretrain.expert {config.pretrain.expert!r} is imitated from those networks on")
    return out


def load_train_config(path: str | Path, overrides: dict[str, Any] | None = None) -> TrainConfig:
    """Read a YAML training config with ``yaml.safe_load`` and validate it.

    Raises:
        ConfigError: unreadable file, YAML error, or invalid field (named with its path).
    """
    path = Path(path)
    # A regular file of at most 1 MiB, nesting and duplicate keys checked (pedsimkit/_inputs.py).
    data = load_yaml_file(path, "training config", MAX_CONFIG_BYTES, ConfigError)
    if data is None:
        raise ConfigError(f"{path}: the training config is empty (start from configs/smoke.yaml)")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a training config is a mapping, got {type(data).__name__}")
    for key, value in (overrides or {}).items():
        node = data
        *parents, leaf = key.split(".")
        for part in parents:
            if not isinstance(node.get(part), dict):
                node[part] = {}  # an empty or scalar section is replaced by the override's mapping
            node = node[part]
        node[leaf] = value
    try:
        config = TrainConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(f"{path}: {format_validation_error(exc)}") from None
    config.env.check_strategies(f"{path}: env")  # strategy names and parameters, against the installed plug-ins
    return config


def build_rsl_config(config: TrainConfig, num_agents: int) -> dict[str, Any]:
    """The rsl-rl runner dict, built here and nowhere else (STYLE: config at the boundary)."""
    algo = config.algorithm
    policy = config.policy
    groups = config.observation_groups
    if policy.variant in ("psd", "sd"):
        distribution: dict[str, Any] = {
            "class_name": "pedsimkit.policies.rsl:CategoricalDistribution",
            "num_categories": 28,
        }
    else:
        distribution = {"class_name": "GaussianDistribution", "init_std": policy.init_std, "std_type": "log"}
    model = {
        "class_name": "pedsimkit.policies.rsl:MapNavModel",
        "network": policy.network.model_dump(mode="json"),
        "activation": policy.network.activation,
        "obs_normalization": policy.goal_normalization,
    }
    critic: dict[str, Any] = dict(model)
    if policy.critic == "privileged":
        # An MLP over the normalised crowd-state vector: no conv trunk, a fraction of the update cost.
        critic = {
            "class_name": "rsl_rl.models:MLPModel",
            "hidden_dims": list(policy.critic_hidden_dims),
            "activation": "elu",
            "obs_normalization": True,
        }
    algorithm: dict[str, Any] = {
        "class_name": "pedsimkit.policies.rsl:SplitLRPPO" if algo.critic_learning_rate is not None else "PPO",
        "learning_rate": algo.learning_rate,
        "gamma": algo.gamma,
        "lam": algo.lam,
        "clip_param": algo.clip_param,
        "num_learning_epochs": algo.num_learning_epochs,
        "num_mini_batches": algo.num_mini_batches,
        "entropy_coef": algo.entropy_coef,
        "value_loss_coef": algo.value_loss_coef,
        "max_grad_norm": algo.max_grad_norm,
        "use_clipped_value_loss": algo.use_clipped_value_loss,
        "schedule": algo.schedule,
        "desired_kl": algo.desired_kl,
    }
    if algo.critic_learning_rate is not None:
        algorithm["critic_learning_rate"] = algo.critic_learning_rate
    if algo.mirror:
        # rsl-rl's Symmetry extension appends the mirrored samples to every mini-batch; NavRunner
        # swaps in RolloutMirror, which logs the policy's asymmetry without a second forward pass.
        algorithm["symmetry_cfg"] = {
            "data_augmentation_func": "pedsimkit.policies.rsl:mirror_rollout_batch",
            "use_data_augmentation": True,
            "use_mirror_loss": False,
        }
    return {
        "num_steps_per_env": config.num_steps_per_env(num_agents),
        "save_interval": config.runner.save_interval,
        "obs_groups": {"actor": groups, "critic": config.critic_groups},
        "algorithm": algorithm,
        "actor": {**model, "distribution_cfg": distribution},
        "critic": critic,
        "logger": "tensorboard",
        "check_for_nan": True,
        "store_code_state": config.logging.git_diff,  # rsl-rl's git/<repo>.diff: opt-in (NavRunner)
    }
