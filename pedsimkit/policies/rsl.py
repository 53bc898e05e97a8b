"""All rsl-rl glue in one place (rsl-rl-lib >= 5.5): model, categorical head, split-LR PPO, runner.

Behaviour and sensor plug-ins never import rsl_rl; only this module and the VecEnv adapter
(:mod:`pedsimkit.envs.rsl_vecenv`, which implements ``rsl_rl.env.VecEnv``) do (docs/architecture.md).

- :class:`MapNavModel`: the paper's network (:mod:`pedsimkit.policies.network`) as an rsl-rl model:
  4-D observation groups (the maps) go through the conv trunk, 2-D groups (the target pose) through
  the optional empirical normaliser and a linear projection; rsl-rl's MLP is the FC 512 x 2 + head.
- :class:`CategoricalDistribution`: rsl-rl ships Gaussian and Beta only; a discrete head plugs in
  through ``distribution_cfg`` with ``num_actions = 1`` (the index travels as a float).
- :class:`SplitLRPPO`: PPO with the paper's separate policy (5e-5) and value (1e-3) learning rates.
- :func:`mirror_rollout_batch` and :class:`RolloutMirror`: left-right mirrored PPO samples
  (``algorithm.mirror``) through rsl-rl's ``Symmetry`` extension.
- :class:`CloneAnchor`: a KL term toward the actor PPO started from (``algorithm.clone_kl``),
  through the same extension's loss hook.
- :class:`ShieldVeto`: a term against the probability of the actions an action shield vetoes
  (``algorithm.shield_veto``), through the same hook.
- :class:`NavRunner`: ``OnPolicyRunner`` with atomic checkpoints, safe (``weights_only``) loading,
  a tqdm progress bar and per-iteration callbacks.
"""

from __future__ import annotations

import collections
import contextlib
import copy
import io
import pickle
import statistics
import time
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from rsl_rl.algorithms import PPO
from rsl_rl.extensions import Symmetry
from rsl_rl.models import MLPModel
from rsl_rl.modules.distribution import Distribution
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils import check_nan, resolve_class
from tensordict import TensorDict
from torch import nn
from torch.distributions import Categorical
from tqdm import tqdm

from pedsimkit._atomic import atomic_write
from pedsimkit._inputs import check_input_file
from pedsimkit.errors import DataError
from pedsimkit.policies.distributed import init_process_group, process_ranks
from pedsimkit.policies.mirror import MIRRORED_ACTION, mirror_actions, mirror_observations
from pedsimkit.policies.network import MapEncoder, NetworkConfig
from pedsimkit.policies.shield import SensorMapShield

__all__ = [
    "CategoricalDistribution",
    "CloneAnchor",
    "MapNavModel",
    "NavRunner",
    "RolloutMirror",
    "ShieldVeto",
    "SplitLRPPO",
    "load_checkpoint_dict",
    "load_network_state",
    "mirror_rollout_batch",
    "resolve_class",
]


class CategoricalDistribution(Distribution):
    """A categorical action head over ``num_categories`` choices (rsl-rl ``Distribution`` API).

    The actor's MLP outputs ``num_categories`` logits; an action is the chosen index as a float
    tensor of shape (B, 1) (rsl-rl stores actions as floats of ``env.num_actions = 1``).
    """

    def __init__(self, output_dim: int, num_categories: int = 28) -> None:
        super().__init__(output_dim)
        if output_dim != 1:
            raise ValueError(f"a categorical head needs env.num_actions == 1, got {output_dim}")
        self.num_categories = num_categories
        self._distribution: Categorical | None = None

    def update(self, mlp_output: torch.Tensor) -> None:
        self._distribution = Categorical(logits=mlp_output, validate_args=False)

    def sample(self) -> torch.Tensor:
        assert self._distribution is not None
        return self._distribution.sample().unsqueeze(-1).float()

    def deterministic_output(self, mlp_output: torch.Tensor) -> torch.Tensor:
        return mlp_output.argmax(dim=-1, keepdim=True).float()

    def as_deterministic_output_module(self) -> nn.Module:
        return _ArgmaxIndex()

    @property
    def input_dim(self) -> int:
        return self.num_categories

    @property
    def probabilities(self) -> torch.Tensor:
        """(B, num_categories) action probabilities of the last update."""
        assert self._distribution is not None
        return self._distribution.probs

    @property
    def mean(self) -> torch.Tensor:
        # The expected index; only used for logging.
        index = torch.arange(self.num_categories, device=self.probabilities.device, dtype=torch.float32)
        return (self.probabilities * index).sum(-1, keepdim=True)

    @property
    def std(self) -> torch.Tensor:
        # rsl-rl logs "mean action std"; the entropy is the meaningful spread of a categorical.
        return self.entropy.unsqueeze(-1)

    @property
    def entropy(self) -> torch.Tensor:
        assert self._distribution is not None
        return self._distribution.entropy()

    @property
    def params(self) -> tuple[torch.Tensor, ...]:
        assert self._distribution is not None
        return (self._distribution.logits,)

    def log_prob(self, outputs: torch.Tensor) -> torch.Tensor:
        assert self._distribution is not None
        return self._distribution.log_prob(outputs.squeeze(-1).long())

    def kl_divergence(self, old_params: tuple[torch.Tensor, ...], new_params: tuple[torch.Tensor, ...]) -> torch.Tensor:
        return torch.distributions.kl_divergence(
            Categorical(logits=old_params[0], validate_args=False),
            Categorical(logits=new_params[0], validate_args=False),
        )

    def init_mlp_weights(self, mlp: nn.Module) -> None:
        # Small last layer: a near-uniform first policy over the 28 actions.
        last = [m for m in mlp.modules() if isinstance(m, nn.Linear)][-1]
        nn.init.orthogonal_(last.weight, gain=0.01)
        nn.init.zeros_(last.bias)


class _ArgmaxIndex(nn.Module):
    def forward(self, logits: torch.Tensor) -> torch.Tensor:
        return logits.argmax(dim=-1, keepdim=True).float()


class MapNavModel(MLPModel):
    """rsl-rl model for map observations (actor or critic).

    Observation groups of the model's set with 4 dims (B, C, H, W) are maps; groups with 2 dims
    (B, D) are vectors (the target pose). Extra keyword ``network`` takes a :class:`NetworkConfig`
    dict; ``hidden_dims`` default to the network's (512, 512).
    """

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        network: dict[str, Any] | None = None,
        hidden_dims: tuple[int, ...] | list[int] | None = None,
        activation: str = "relu",
        obs_normalization: bool = True,
        distribution_cfg: dict[str, Any] | None = None,
    ) -> None:
        net = NetworkConfig.model_validate(network or {})
        object.__setattr__(self, "_net_config", net)
        super().__init__(
            obs,
            obs_groups,
            obs_set,
            output_dim,
            hidden_dims=tuple(hidden_dims) if hidden_dims is not None else net.hidden_dims,
            activation=activation,
            obs_normalization=obs_normalization,
            distribution_cfg=distribution_cfg,
        )

    def _get_obs_dim(self, obs: TensorDict, obs_groups: dict[str, list[str]], obs_set: str) -> tuple[list[str], int]:
        groups = list(obs_groups[obs_set])
        self.map_groups = [g for g in groups if obs[g].dim() == 4]
        self.vector_groups = [g for g in groups if obs[g].dim() == 2]
        other = [g for g in groups if g not in self.map_groups and g not in self.vector_groups]
        if other or not self.map_groups:
            raise ValueError(f"MapNavModel needs >= 1 map group (B, C, H, W) and vector groups (B, D); got {groups}")
        net: NetworkConfig = self._net_config
        size = int(obs[self.map_groups[0]].shape[-1])
        self.map_encoder = MapEncoder([int(obs[g].shape[1]) for g in self.map_groups], size, net)
        vector_dim = sum(int(obs[g].shape[-1]) for g in self.vector_groups)
        self.goal_projection = nn.Linear(vector_dim, net.goal_dim) if vector_dim else None
        return self.vector_groups, vector_dim

    def _get_latent_dim(self) -> int:
        net: NetworkConfig = self._net_config
        return net.feature_dim + (net.goal_dim if self.goal_projection is not None else 0)

    def get_latent(self, obs: TensorDict, masks: torch.Tensor | None = None, hidden_state: Any = None) -> torch.Tensor:
        features = self.map_encoder([obs[g] for g in self.map_groups])
        if self.goal_projection is None:
            return features
        vectors = self.obs_normalizer(torch.cat([obs[g] for g in self.vector_groups], dim=-1))
        return torch.cat([features, self.goal_projection(vectors)], dim=-1)

    def update_normalization(self, obs: TensorDict) -> None:
        if self.obs_normalization and self.vector_groups:
            self.obs_normalizer.update(torch.cat([obs[g] for g in self.vector_groups], dim=-1))


class SplitLRPPO(PPO):
    """PPO with separate learning rates for the policy and the value network (paper, Table I).

    ``learning_rate`` is the actor's; ``critic_learning_rate`` the critic's. Parameters shared by
    both (a shared encoder) stay in the actor's group only. Needs ``schedule="fixed"``: rsl-rl's
    adaptive schedule writes one rate into every group.
    """

    def __init__(self, *args: Any, critic_learning_rate: float = 1e-3, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if self.schedule != "fixed":
            raise ValueError("SplitLRPPO needs schedule='fixed' (the adaptive schedule uses one learning rate)")
        actor_params = list(self.actor.parameters())
        seen = {id(p) for p in actor_params}
        critic_params = [p for p in self.critic.parameters() if id(p) not in seen]
        optimizer_class: Any = type(self.optimizer)  # rsl-rl's choice (Adam, SGD, ...), rebuilt with two groups
        self.optimizer: torch.optim.Optimizer = optimizer_class(
            [
                {"params": actor_params, "lr": self.learning_rate},
                {"params": critic_params, "lr": critic_learning_rate},
            ]
        )
        self.critic_learning_rate = critic_learning_rate


def mirror_rollout_batch(
    env: Any = None, obs: TensorDict | None = None, actions: torch.Tensor | None = None
) -> tuple[TensorDict | None, torch.Tensor | None]:
    """rsl-rl's symmetry ``data_augmentation_func``: each batch followed by its left-right mirror.

    Args:
        env: unused (rsl-rl passes the VecEnv).
        obs: (B,) TensorDict of the paper's observations (see :func:`mirror_observations`), or None.
        actions: (B, 1) float action indices or (B, 2) (v, w) commands, or None.

    Returns:
        (2B,) observations and (2B, ...) actions, the originals first; None where the input was None.
    """
    out_obs: TensorDict | None = None
    if obs is not None:
        mirrored = obs.clone()
        mirror_observations(mirrored, torch.ones(obs.batch_size[0], dtype=torch.bool, device=obs.device))
        out_obs = torch.cat([obs, mirrored], dim=0)  # type: ignore[assignment]  # TensorDict overloads torch.cat
    out_actions = None
    if actions is not None:
        rows = torch.ones(actions.shape[0], dtype=torch.bool, device=actions.device)
        out_actions = torch.cat([actions, mirror_actions(actions, rows)], dim=0)
    return out_obs, out_actions


class RolloutMirror(Symmetry):
    """rsl-rl's ``Symmetry`` data augmentation with :func:`mirror_rollout_batch` (``algorithm.mirror``).

    Every PPO mini-batch of B samples is followed by their B mirrored copies, with the same advantages,
    returns and old log-probabilities (the task is symmetric, so a mirrored state is worth the same).
    The logged ``symmetry`` loss is the policy's asymmetry, read from the update's own forward pass
    over the 2B samples instead of rsl-rl's second one: for a discrete head, the mean total-variation
    distance between pi(. | s) and the mirror of pi(. | mirror(s)) (0: symmetric, 1: disjoint); for a
    Gaussian head, the mean squared difference of the (v, w) means. Never a term of the loss.
    """

    def __init__(self, env: Any) -> None:
        super().__init__(env, mirror_rollout_batch, use_data_augmentation=True, use_mirror_loss=False)

    def compute_loss(self, actor: MLPModel, batch: Any, original_batch_size: int) -> torch.Tensor:
        head = actor.distribution
        with torch.no_grad():
            if isinstance(head, CategoricalDistribution):
                probs = head.probabilities
                seen, mirrored = probs[:original_batch_size], probs[original_batch_size:]
                mirrored = mirrored[:, MIRRORED_ACTION.to(probs.device)]
                return 0.5 * (seen - mirrored).abs().sum(-1).mean()
            means = head.mean
            seen, mirrored = means[:original_batch_size], means[original_batch_size:]
            rows = torch.ones(mirrored.shape[0], dtype=torch.bool, device=mirrored.device)
            return (seen - mirror_actions(mirrored, rows)).pow(2).mean()


class CloneAnchor(Symmetry):
    """``algorithm.clone_kl``: PPO's loss also holds ``coef`` x KL(pi || pi_start), pi_start a frozen
    copy of the actor PPO started from (a clone of the expert, or ``runner.init_from``'s actor).

    rsl-rl 5.5's ``PPO.update`` adds exactly one caller-supplied term to its loss, the ``Symmetry``
    extension's ``mirror_loss_coeff`` x ``compute_loss``, so the anchor rides on that hook; with
    ``algorithm.mirror`` it also does that extension's data augmentation (and the KL covers the
    mirrored samples). KL(pi || pi_start) rather than the reverse: it is large where the policy puts
    probability on an action the start gave almost none (an action the clone learned collides),
    and small where the start was unsure. The value is logged as ``clone_kl`` (nats per sample).

    Args:
        env: the rsl-rl VecEnv (the Symmetry extension passes it to the augmentation).
        actor: the actor PPO trains; a frozen copy of it is the anchor (:meth:`reset` re-copies it).
        coef: the term's weight.
        mirror: also append every mini-batch's mirrored samples (``algorithm.mirror``).
    """

    def __init__(self, env: Any, actor: MLPModel, coef: float, mirror: bool) -> None:
        super().__init__(
            env, mirror_rollout_batch, use_data_augmentation=mirror, use_mirror_loss=True, mirror_loss_coeff=coef
        )
        # The last update's Categorical holds autograd tensors, which deepcopy refuses: copy without it.
        head = actor.distribution
        cached = head._distribution if isinstance(head, CategoricalDistribution) else None
        if isinstance(head, CategoricalDistribution):
            head._distribution = None
        try:
            self.reference: MLPModel = copy.deepcopy(actor)
        finally:
            if isinstance(head, CategoricalDistribution):
                head._distribution = cached
        self.reference.eval()
        for parameter in self.reference.parameters():
            parameter.requires_grad_(False)

    def reset(self, actor: MLPModel) -> None:
        """Anchor to ``actor``'s current weights (and input normaliser)."""
        self.reference.load_state_dict(actor.state_dict())

    def compute_loss(self, actor: MLPModel, batch: Any, original_batch_size: int) -> torch.Tensor:
        head = actor.distribution
        if not isinstance(head, CategoricalDistribution):
            raise TypeError("algorithm.clone_kl needs a categorical actor (psd, sd)")
        logits = head.params[0]  # this update's forward pass over the (possibly augmented) batch
        with torch.no_grad():
            start = self.reference.mlp(self.reference.get_latent(batch.observations))
        log_now = torch.log_softmax(logits, dim=-1)
        log_start = torch.log_softmax(start, dim=-1)
        return (log_now.exp() * (log_now - log_start)).sum(dim=-1).mean()


class ShieldVeto(Symmetry):
    """``algorithm.shield_veto``: PPO's loss also holds ``coef`` x mean over the mini-batch of
    -log(sum of pi(a | s) over the actions a the shield lets through in s).

    The vetoes are :meth:`SensorMapShield.effective_vetoes` of the mini-batch's own sensor and
    pedestrian maps (so mirrored samples get their own), the ones an inference-time shield would
    apply. The term is the KL from pi renormalised over the allowed actions to pi: it moves
    probability off vetoed actions and keeps the ratios among the allowed ones; a state with
    nothing vetoed adds 0. It rides on rsl-rl 5.5's one extra-loss hook (see :class:`CloneAnchor`),
    logged as ``shield_veto`` (nats per sample).

    Args:
        env: the rsl-rl VecEnv (the Symmetry extension passes it to the augmentation).
        shield: the shield over the policy's maps.
        coef: the term's weight.
        mirror: also append every mini-batch's mirrored samples (``algorithm.mirror``).
    """

    def __init__(self, env: Any, shield: SensorMapShield, coef: float, mirror: bool) -> None:
        super().__init__(
            env, mirror_rollout_batch, use_data_augmentation=mirror, use_mirror_loss=True, mirror_loss_coeff=coef
        )
        self.shield = shield

    def vetoed(self, observations: TensorDict) -> torch.Tensor:
        """(B, 28) bool vetoes of a batch of observations (``sensor_map``, and ``ped_map`` if read)."""
        sensor = observations["sensor_map"].detach().cpu().numpy()
        peds = observations["ped_map"].detach().cpu().numpy() if "ped_map" in observations else None
        return torch.from_numpy(self.shield.effective_vetoes(sensor, peds))

    def compute_loss(self, actor: MLPModel, batch: Any, original_batch_size: int) -> torch.Tensor:
        head = actor.distribution
        if not isinstance(head, CategoricalDistribution):
            raise TypeError("algorithm.shield_veto needs a categorical actor (psd, sd)")
        logits = head.params[0]  # this update's forward pass over the (possibly augmented) batch
        vetoed = self.vetoed(batch.observations).to(logits.device)
        allowed = torch.logsumexp(logits.masked_fill(vetoed, float("-inf")), dim=-1)
        return (torch.logsumexp(logits, dim=-1) - allowed).mean()


MAX_CHECKPOINT_BYTES = 4 << 30
"""Largest checkpoint read (4 GiB; pedsimkit's are a few MB)."""


def load_checkpoint_dict(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Load a checkpoint with ``weights_only=True`` (no arbitrary unpickling).

    Raises:
        DataError: missing, truncated, corrupt or not a pedsimkit checkpoint (names the file).
    """
    path = Path(path)
    if not path.exists():
        # A relative path is read from the working directory: say which, since the shipped configs
        # name the shipped files relative to the repository's root.
        where = "" if path.is_absolute() else f" (relative to the working directory {Path.cwd()})"
        raise DataError(f"{path}: checkpoint not found{where}")
    check_input_file(path, "checkpoint", MAX_CHECKPOINT_BYTES)  # not a FIFO, a device or a 100 GB file
    try:
        data = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:
        # Random bytes also fail torch's weights-only unpickler: "refused" is only for real archives.
        refused = isinstance(exc, pickle.UnpicklingError) and "weights only" in str(exc).lower()
        if refused and zipfile.is_zipfile(path):
            # Not torch's advice to load with weights_only=False: that would run whatever the file holds.
            raise DataError(
                f"{path}: refused: holds Python objects other than tensors, numbers and strings "
                "(pedsimkit never unpickles code from a checkpoint; re-create it with pedsimkit)"
            ) from None
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DataError(f"{path}: not a readable checkpoint ({type(exc).__name__}: {first[:200]})") from None
    if not isinstance(data, dict) or "actor_state_dict" not in data:
        raise DataError(f"{path}: not a pedsimkit checkpoint (no actor_state_dict)")
    iteration = data.get("iter", 0)
    if isinstance(iteration, bool) or not isinstance(iteration, int) or iteration < 0:
        raise DataError(f"{path}: damaged checkpoint: 'iter' is {iteration!r}, not an iteration number")
    if not isinstance(data.get("infos") or {}, dict):
        raise DataError(f"{path}: damaged checkpoint: 'infos' is a {type(data['infos']).__name__}, not a mapping")
    return data


def load_network_state(model: nn.Module, state: dict[str, torch.Tensor], path: str | Path, what: str) -> None:
    """Load ``state`` into ``model``, widening half-precision tensors (policy files) to float32.

    Raises:
        DataError: the weights do not fit the model (names the file and which network).
    """
    try:
        model.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in state.items()})
    except (RuntimeError, KeyError) as exc:
        raise DataError(
            f"{path}: {what} weights do not match the config's network ({str(exc).splitlines()[0][:160]})"
        ) from None


class NavRunner(OnPolicyRunner):
    """``OnPolicyRunner`` with atomic, safely loaded checkpoints and a progress bar.

    Args:
        env, train_cfg, log_dir, device: as rsl-rl's runner.
        checkpoint_extra: JSON-able data stored in every checkpoint (the resolved config).
    """

    def __init__(
        self,
        env: Any,
        train_cfg: dict[str, Any],
        log_dir: str | None,
        device: str = "cpu",
        checkpoint_extra: dict[str, Any] | None = None,
        clone_kl: float = 0.0,
        shield_veto: tuple[SensorMapShield, float] | None = None,
    ) -> None:
        self.checkpoint_extra = checkpoint_extra or {}
        self.next_iteration = 0
        # rsl-rl prints the model summaries; keep them out of the user's terminal.
        with contextlib.redirect_stdout(io.StringIO()):
            super().__init__(env, train_cfg, log_dir=log_dir, device=device)
        self.anchor: CloneAnchor | None = None
        if clone_kl > 0:  # anchored to the actor as it is now; reset_anchor() once the start is loaded
            self.anchor = CloneAnchor(env, self.alg.actor, clone_kl, mirror=self.alg.symmetry is not None)
            self.alg.symmetry = self.anchor
        elif shield_veto is not None:
            shield, coef = shield_veto
            self.alg.symmetry = ShieldVeto(env, shield, coef, mirror=self.alg.symmetry is not None)
        elif self.alg.symmetry is not None:  # algorithm.mirror: the same augmentation, cheaper logging
            self.alg.symmetry = RolloutMirror(env)
        if not train_cfg.get("store_code_state", False):
            # rsl-rl writes git/<repo>.diff of the working tree into the log directory; opt-in only
            # (logging.git_diff), since a shared run directory would publish uncommitted work.
            self.logger._store_code_state = list  # returns no files

    def _configure_multi_gpu(self) -> None:
        """Data-parallel set-up under ``torchrun`` (``WORLD_SIZE`` > 1): gloo on CPU, NCCL on CUDA.

        rsl-rl's own set-up assumes NCCL and ``cuda:LOCAL_RANK``; the rest of rsl-rl's distributed
        code (parameter broadcast, bucketed gradient all-reduce, the normalisers' all-reduce) is
        backend-agnostic, so only the process group and the device check differ here. The ranks come
        from :func:`pedsimkit.policies.distributed.process_ranks` (validated environment variables).
        """
        ranks = process_ranks()
        self.gpu_world_size = ranks.world_size
        self.is_distributed = ranks.world_size > 1
        self.gpu_local_rank = ranks.local_rank
        self.gpu_global_rank = ranks.rank
        if not self.is_distributed:
            self.cfg["multi_gpu"] = None
            return
        self.cfg["multi_gpu"] = {
            "global_rank": ranks.rank,
            "local_rank": ranks.local_rank,
            "world_size": ranks.world_size,
        }
        init_process_group(self.device, ranks)

    def save(self, path: str, infos: dict[str, Any] | None = None) -> None:
        """Write the checkpoint to a temporary sibling, fsync, then rename: never a half-written file."""
        saved = self.alg.save()
        if self.anchor is not None:  # a resumed run keeps its anchor, not the actor it resumes with
            saved["clone_anchor_state_dict"] = self.anchor.reference.state_dict()
        saved["iter"] = self.current_learning_iteration
        saved["infos"] = {**self.checkpoint_extra, **(infos or {})}
        atomic_write(path, lambda tmp: torch.save(saved, tmp))

    def load(
        self, path: str, load_cfg: dict[str, Any] | None = None, strict: bool = True, map_location: str | None = None
    ) -> dict[str, Any]:
        """Restore models, optimiser and iteration from ``path``, loaded with ``weights_only=True``."""
        loaded = load_checkpoint_dict(path, map_location or self.device)
        if self.anchor is not None:
            if "clone_anchor_state_dict" not in loaded:
                raise DataError(f"{path}: the checkpoint holds no clone_kl anchor (saved by a run without one)")
            load_network_state(self.anchor.reference, loaded["clone_anchor_state_dict"], path, "clone_kl anchor")
        if self.alg.load(loaded, load_cfg, strict):
            self.current_learning_iteration = int(loaded["iter"])
            self.next_iteration = self.current_learning_iteration + 1
        infos: dict[str, Any] = loaded.get("infos") or {}
        return infos

    def load_networks(self, path: str) -> None:
        """Start from the actor (and critic, when stored) of a checkpoint or policy file; the optimiser
        and the iteration count stay fresh. Half-precision policy files are widened to float32.

        Raises:
            DataError: unreadable file, or networks that do not match this run's config.
        """
        loaded = load_checkpoint_dict(path, self.device)
        load_network_state(self.alg.actor, loaded["actor_state_dict"], path, "actor")
        if "critic_state_dict" in loaded:
            load_network_state(self.alg.critic, loaded["critic_state_dict"], path, "critic")

    def reset_anchor(self) -> None:
        """Anchor ``algorithm.clone_kl`` to the actor's current weights (call once the starting
        weights are in: after cloning or ``init_from``; a resumed run's anchor comes from its checkpoint)."""
        if self.anchor is not None:
            self.anchor.reset(self.alg.actor)

    def _set_actor_lr(self, rate: float) -> None:
        """Set the actor's learning rate (the first parameter group, where :class:`SplitLRPPO` puts it)."""
        self.alg.optimizer.param_groups[0]["lr"] = rate

    def learn_with_progress(
        self,
        total_iterations: int,
        checkpoint_dir: Path,
        save_interval: int,
        on_iteration: Callable[[int, dict[str, float]], None] | None = None,
        show_progress: bool = True,
        rollout_threads: int | None = None,
        learn_threads: int | None = None,
        critic_only_iterations: int = 0,
        on_update: Callable[[NavRunner, int], None] | None = None,
    ) -> None:
        """rsl-rl's learn loop up to ``total_iterations``, with checkpoints ``model_<it>.pt`` every
        ``save_interval`` iterations and after the last.

        rsl-rl 5.5's ``OnPolicyRunner.learn`` is one loop without hooks, so this loop is written out
        from the same calls (``alg.act``, ``env.step``, ``check_nan``, ``alg.process_env_step``,
        ``alg.compute_returns``, ``alg.update``, ``logger.log``); what differs: iterations are
        absolute (a resumed run ends where an uninterrupted one would), collection and learning
        run on their own torch thread counts, checkpoints go to ``checkpoint_dir`` whether or not
        TensorBoard is on, episodes' success and unscaled return are tracked, and a progress bar
        and callbacks run.

        The first ``critic_only_iterations`` iterations update the critic only (the actor's
        learning rate is 0): after demonstration pretraining the critic must learn the student's
        own returns before its advantages may move the actor.

        ``on_iteration(it, stats)`` runs on rank 0 only (logging); ``on_update(runner, it)`` runs on
        every rank right after each update (e.g. to compare the ranks' parameters).
        """
        obs = self._start_learning()
        start_it = self.next_iteration
        is_main = not self.is_distributed or self.gpu_global_rank == 0
        # A resumed run's bar counts from its checkpoint (610/1200), so the ETA is to the run's end.
        bar = tqdm(
            range(start_it, total_iterations),
            desc="train",
            unit="it",
            initial=start_it,
            total=total_iterations,
            disable=not (show_progress and is_main),
        )
        episodes = _EpisodeLog()
        default_threads = torch.get_num_threads()
        for it in bar:
            started = time.time()
            torch.set_num_threads(rollout_threads or default_threads)
            with torch.inference_mode():
                obs = self._collect_rollout(obs, episodes)
                collect_time = time.time() - started
                started = time.time()
                self.alg.compute_returns(obs)  # GAE advantages and returns over the rollout
            torch.set_num_threads(learn_threads or default_threads)
            loss_dict = self._update(freeze_actor=it < critic_only_iterations)
            learn_time = time.time() - started
            self.current_learning_iteration, self.next_iteration = it, it + 1
            stats = episodes.stats(collect_time, learn_time)
            self._log_iteration(it, start_it, total_iterations, collect_time, learn_time, loss_dict)
            bar.set_postfix(reward=f"{stats['reward']:.1f}", success=f"{stats['success']:.2f}")
            if on_update is not None:
                on_update(self, it)
            if on_iteration is not None and is_main:
                on_iteration(it, stats)
            if is_main and (it % save_interval == 0 or it == total_iterations - 1):
                self.save(str(checkpoint_dir / f"model_{it}.pt"))
        torch.set_num_threads(default_threads)
        if self.logger.writer is not None:
            self.logger.stop_logging_writer()

    def _start_learning(self) -> TensorDict:
        """Train mode, the ranks' parameters in step, the TensorBoard writer open; the first observation."""
        obs: TensorDict = self.env.get_observations().to(self.device)
        self.alg.train_mode()
        if self.is_distributed:
            self.alg.broadcast_parameters()
        with contextlib.redirect_stdout(io.StringIO()):
            self.logger.init_logging_writer()
        return obs

    def _collect_rollout(self, obs: TensorDict, episodes: _EpisodeLog) -> TensorDict:
        """``num_steps_per_env`` steps of every environment into the algorithm's storage; the last observation."""
        episodes.new_iteration()
        for _ in range(self.cfg["num_steps_per_env"]):
            actions = self.alg.act(obs)
            obs, rewards, dones, extras = self.env.step(actions.to(self.env.device))
            if self.cfg.get("check_for_nan", True):
                check_nan(obs, rewards, dones)
            obs, rewards, dones = obs.to(self.device), rewards.to(self.device), dones.to(self.device)
            self.alg.process_env_step(obs, rewards, dones, extras)
            self.logger.process_env_step(rewards, dones, extras, None)
            episodes.add(extras.get("log", {}))
        return obs

    def _update(self, freeze_actor: bool) -> dict[str, float]:
        """One PPO update; with ``freeze_actor`` the actor's learning rate is 0 for it (critic only)."""
        # One parameter group (plain PPO, no critic_learning_rate) cannot freeze the actor alone.
        frozen = freeze_actor and len(self.alg.optimizer.param_groups) > 1
        if frozen:
            self._set_actor_lr(0.0)
        loss_dict: dict[str, float] = self.alg.update()
        if "symmetry" in loss_dict:  # the hook's name, not what it holds
            if self.anchor is not None:
                loss_dict["clone_kl"] = loss_dict.pop("symmetry")
            elif isinstance(self.alg.symmetry, ShieldVeto):
                loss_dict["shield_veto"] = loss_dict.pop("symmetry")
        if frozen:
            self._set_actor_lr(self.alg.learning_rate)
        return loss_dict

    def _log_iteration(
        self,
        it: int,
        start_it: int,
        total_it: int,
        collect_time: float,
        learn_time: float,
        loss_dict: dict[str, float],
    ) -> None:
        """rsl-rl's TensorBoard scalars of one iteration (its console summary is kept out of the terminal)."""
        with contextlib.redirect_stdout(io.StringIO()):
            self.logger.log(
                it=it,
                start_it=start_it,
                total_it=total_it,
                collect_time=collect_time,
                learn_time=learn_time,
                loss_dict=loss_dict,
                learning_rate=self.alg.learning_rate,
                action_std=self.alg.get_policy().output_std,
                rnd_weight=None,
            )


class _EpisodeLog:
    """Finished episodes as the env reports them in ``extras["log"]`` (``/nav/success_rate``, ``/nav/episode_return``).

    ``successes`` are this iteration's; ``returns`` the last 100 episodes' returns in the environment's
    units (rsl-rl's own buffer holds the scaled rewards the learner saw).
    """

    def __init__(self) -> None:
        self.successes: list[float] = []
        self.returns: collections.deque[float] = collections.deque(maxlen=100)

    def new_iteration(self) -> None:
        self.successes.clear()

    def add(self, log: dict[str, torch.Tensor]) -> None:
        if "/nav/success_rate" in log:
            self.successes.extend(log["/nav/success_rate"].tolist())
            self.returns.extend(log["/nav/episode_return"].tolist())

    def stats(self, collect_time: float, learn_time: float) -> dict[str, float]:
        """``reward`` (mean return, last 100 episodes), ``success`` (this iteration), timings, ``episodes``."""
        return {
            "reward": statistics.mean(self.returns) if self.returns else float("nan"),
            "success": sum(self.successes) / len(self.successes) if self.successes else float("nan"),
            "collect_s": collect_time,
            "learn_s": learn_time,
            "episodes": float(len(self.successes)),
        }
