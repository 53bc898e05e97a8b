"""``pedsimkit train``: map-based PPO on a configurable mixture of strategies (rsl-rl OnPolicyRunner).

A run directory holds::

    config.yaml          the resolved configuration (every default filled in)
    checkpoints/         model_<it>.pt, written atomically every save_interval iterations and at the end
    policy.pt            the final actor only (small; what `evaluate` and `export` need)
    metrics.csv          one row per iteration: reward, success rate, timings
    tensorboard/         rsl-rl's TensorBoard events
"""

from __future__ import annotations

import csv
import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import yaml

from pedsimkit._atomic import atomic_write_text
from pedsimkit._inputs import MAX_CONFIG_BYTES, MAX_METRICS_BYTES, load_yaml_file, read_input_text
from pedsimkit._runlock import run_directory_locked
from pedsimkit.envs.config import DEFAULT_SENSORS
from pedsimkit.errors import ConfigError, DataError
from pedsimkit.policies.config import TrainConfig
from pedsimkit.policies.distributed import (
    Ranks,
    barrier,
    global_min,
    global_sum,
    init_process_group,
    process_ranks,
    rank_device,
    share_of,
)

__all__ = ["TrainResult", "build_rsl_config", "latest_checkpoint", "train"]

CHECKPOINT_PATTERN = re.compile(r"^model_(\d+)\.pt$")
PRIVILEGED_SENSOR = "crowd-state"
"""The sensor whose ``crowd_state`` vector a privileged critic reads."""


def env_config_for(config: TrainConfig) -> Any:
    """The env config of a run: the variant's sensors only (PPO-SD computes no pedestrian map), plus
    the ``crowd-state`` sensor when the critic is privileged."""
    env = config.env.model_copy(deep=True)
    if env.sensors == DEFAULT_SENSORS and "ped_map" not in config.observation_groups:
        env.sensors = {k: v for k, v in env.sensors.items() if k != "ped-map"}
    if config.policy.critic == "privileged" and PRIVILEGED_SENSOR not in env.sensors:
        env.sensors = {**env.sensors, PRIVILEGED_SENSOR: dict(config.policy.critic_state)}
    env.seed = config.seed
    return env


def _expert_policy(config: TrainConfig) -> Any:
    """The ``pretrain.expert`` policy, or None when pretraining is off.

    Raises:
        ConfigError: unknown expert, bad ``expert_params``, or not a unicycle policy (names the field).
    """
    from pedsimkit.core.plugins import get_registry
    from pedsimkit.errors import PluginError
    from pedsimkit.policies.pretrain import require_unicycle

    name = config.pretrain.expert
    if name is None:
        return None
    try:
        expert = get_registry().policy(name, config.pretrain.expert_params)
    except (PluginError, ConfigError) as exc:
        raise ConfigError(f"pretrain.expert: {exc}") from None
    require_unicycle(expert)
    return expert


def _pretrain_from_expert(
    config: TrainConfig, expert: Any, runner: Any, env_config: Any, run_dir: Path | None, show_progress: bool
) -> None:
    """Behaviour cloning before PPO (:mod:`pedsimkit.policies.pretrain`); writes ``pretrain.csv``
    and ``pretrained.pt`` (the cloned networks, a checkpoint ``evaluate`` reads) into the run directory."""
    from pedsimkit.envs.batched import CrowdNavVecEnv
    from pedsimkit.policies.pretrain import (
        collect_demonstrations,
        greedy_student,
        merge_demonstrations,
        pretrain,
        truncate_demonstrations,
    )

    settings = config.pretrain
    demo_config = env_config.model_copy(deep=True)
    demo_config.seed = env_config.seed + settings.seed_offset
    discrete = config.policy.variant in ("psd", "sd")
    ranks = process_ranks()
    # split: the ranks share the demonstrations out; every rank keeps the same number, so their
    # cloning steps (and gradient all-reduces) pair up.
    split = ranks.world_size if config.runner.rank_environments == "split" else 1
    started = time.time()
    demos = collect_demonstrations(
        CrowdNavVecEnv(demo_config),
        expert,
        config.training_groups,
        math.ceil(settings.transitions / split),
        discrete,
        config.algorithm.gamma,
        config.algorithm.reward_scale,
    )
    demos = truncate_demonstrations(demos, global_min(len(demos.returns)))
    collect_s = time.time() - started
    generator = torch.Generator().manual_seed(demo_config.seed)
    device = torch.device(runner.device)
    actor, critic = runner.alg.actor, runner.alg.critic
    label = "clone" if show_progress and config.logging.progress_bar and run_dir is not None else None
    result = pretrain(actor, critic, demos, settings, discrete, device, generator, progress=label)
    rows = ["round,epoch,actor_loss,accuracy,critic_loss,demo_success_rate"]

    def add_rows(round_index: int, epochs: list[dict[str, float]], success: float) -> None:
        rows.extend(
            f"{round_index},{int(e['epoch'])},{e['actor_loss']:.5f},{e['accuracy']:.4f},{e['critic_loss']:.5f},"
            f"{success:.4f}"
            for e in epochs
        )

    add_rows(0, result.epochs, demos.success_rate)
    expert_success = demos.success_rate
    student_success = math.nan
    for round_index in range(1, settings.dagger_rounds + 1):
        started = time.time()
        round_config = demo_config.model_copy(deep=True)
        round_config.seed = demo_config.seed + round_index  # new scenes every round
        student = greedy_student(actor, config.observation_groups, device, discrete)
        fresh = collect_demonstrations(
            CrowdNavVecEnv(round_config),
            expert,
            config.training_groups,
            math.ceil(settings.dagger_transitions / split),
            discrete,
            config.algorithm.gamma,
            config.algorithm.reward_scale,
            student=student,
        )
        fresh = truncate_demonstrations(fresh, global_min(len(fresh.returns)))
        collect_s += time.time() - started
        student_success = fresh.success_rate
        seen = len(demos.returns)
        demos = merge_demonstrations(demos, fresh)
        step = pretrain(
            actor,
            critic,
            demos,
            settings,
            discrete,
            device,
            generator,
            epochs=settings.dagger_epochs,
            new_from=seen,
            progress=None if label is None else f"DAgger {round_index}/{settings.dagger_rounds}",
        )
        result.seconds += step.seconds
        result.epochs = step.epochs
        add_rows(round_index, step.epochs, fresh.success_rate)
    if run_dir is None:
        return
    atomic_write_text(run_dir / "pretrain.csv", "\n".join(rows) + "\n")
    runner.save(str(run_dir / "pretrained.pt"), {"pretrain": {"expert_success_rate": expert_success}})
    last = result.epochs[-1]
    message = (
        f"pretrain: {len(demos.returns)} transitions labelled by {settings.expert} (expert success "
        f"{expert_success:.2f}; student success in the last DAgger round {student_success:.2f}) collected in "
        f"{collect_s:.0f} s, cloned in {result.seconds:.0f} s: accuracy {last['accuracy']:.3f}, "
        f"critic loss {last['critic_loss']:.3f}"
    )
    if show_progress and config.logging.progress_bar:
        from tqdm import tqdm

        tqdm.write(message)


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


def latest_checkpoint(checkpoint_dir: Path) -> Path | None:
    """The complete checkpoint with the highest iteration (temporary ``.tmp`` files are ignored)."""
    if not checkpoint_dir.is_dir():
        return None
    found = [(int(m.group(1)), p) for p in checkpoint_dir.iterdir() if (m := CHECKPOINT_PATTERN.match(p.name))]
    return max(found)[1] if found else None


def _prune(checkpoint_dir: Path, keep: int) -> None:
    found = sorted((int(m.group(1)), p) for p in checkpoint_dir.iterdir() if (m := CHECKPOINT_PATTERN.match(p.name)))
    for _, path in found[:-keep]:
        path.unlink(missing_ok=True)


@dataclass
class TrainResult:
    """What a finished run produced."""

    run_dir: Path
    policy_path: Path
    last_checkpoint: Path
    iterations: int
    final_success: float
    final_reward: float


def _training_recorder(config: TrainConfig, resume: bool) -> Any:
    """The rerun recorder of ``logging.rrd`` (a resumed run writes ``<name>.resumed-<n>.rrd`` beside it)."""
    if not config.logging.rrd:
        return None
    from pedsimkit.viz import RecorderConfig, open_recorder

    path = Path(config.logging.rrd)
    if resume and path.exists():
        n = 1
        while (candidate := path.with_name(f"{path.stem}.resumed-{n}{path.suffix}")).exists():
            n += 1
        path = candidate
    return open_recorder(path, RecorderConfig(envs=[0]), recording_id=f"train-{config.name}")


def _record_episode(recorder: Any, runner: Any, iteration: int, checkpoint_dir: Path) -> None:
    """One random-orca episode of the current policy, on the recording's ``iteration`` timeline."""
    from pedsimkit.eval.runner import EVAL_SCENARIOS, evaluate
    from pedsimkit.policies.ppo_plugin import PPOPolicy

    checkpoint = checkpoint_dir / f"model_{iteration}.pt"
    if not checkpoint.exists():
        runner.save(str(checkpoint))
    policy = PPOPolicy({"checkpoint": str(checkpoint)})
    recorder.set_iteration(iteration)
    recorder.begin_episode(f"evaluation episode after iteration {iteration}")
    evaluate(
        policy,
        EVAL_SCENARIOS["random-orca"],
        episodes=2,
        seed=iteration,
        batch=1,
        on_step=lambda env, obs, commands, info: recorder.log_env_step(env, obs, None, info),
    )
    recorder.set_iteration(None)


def _last_wall_clock(rows: str) -> float:
    """``wall_s`` of the last of ``rows`` (metrics.csv lines), 0 when absent (files from before it existed)."""
    lines = rows.strip().splitlines()
    if not lines:
        return 0.0
    fields = lines[-1].split(",")
    try:
        return float(fields[6]) if len(fields) > 6 else 0.0
    except ValueError:
        return 0.0


def rank_env_config(env_config: Any, mode: str, ranks: Ranks) -> Any:
    """This rank's environments: all of them (``copy``) or its share of every group (``split``).

    Raises:
        ConfigError: with ``split``, a rank would get no environment at all.
    """
    if ranks.world_size == 1 or mode == "copy":
        return env_config
    groups = []
    for group in env_config.groups:
        count = share_of(group.count, ranks)
        if count:
            groups.append(group.model_copy(update={"count": count}))
    if not groups:
        raise ConfigError(
            f"runner.rank_environments: split leaves rank {ranks.rank} of {ranks.world_size} without an environment "
            f"({env_config.num_envs} in the config); use fewer ranks, more environments, or copy"
        )
    return env_config.model_copy(update={"groups": groups})


@run_directory_locked(is_writer=lambda: process_ranks().rank == 0)  # a second writer is refused (_runlock.py)
def train(
    config: TrainConfig,
    run_dir: str | Path,
    resume: bool = False,
    show_progress: bool = True,
    on_update: Callable[[Any, int], None] | None = None,
) -> TrainResult:
    """Train (or resume) a run; see the module docstring for what the run directory holds.

    Under ``torchrun`` (:mod:`pedsimkit.policies.distributed`) every rank builds its share of the
    environments (``runner.rank_environments``, seeded ``seed + rank``) on the CPU or on
    ``cuda:LOCAL_RANK``; gradients are averaged over the ranks (gloo on CPU, NCCL on CUDA) and only
    rank 0 writes files. ``on_update(runner, iteration)`` is called on every rank after each PPO
    update.

    Raises:
        ConfigError: the run directory already has checkpoints and ``resume`` is False, or a
            resumed run's config differs from the saved one.
        DataError: the latest checkpoint cannot be read.
    """
    from pedsimkit.envs.rsl_vecenv import RslRlNavEnv
    from pedsimkit.policies.rsl import NavRunner

    run_started = time.time()  # metrics.csv's wall_s counts pretraining too
    ranks = process_ranks()
    rank = ranks.rank
    device = rank_device(config.device, ranks)
    if ranks.world_size > 1:
        # Not numba.set_num_threads: under its OpenMP layer that call makes torch's convolutions
        # ~10x slower (measured). Training scenes are below the ORCA kernel's parallel threshold.
        init_process_group(device, ranks)
    run_dir = Path(run_dir)
    expert = _expert_policy(config)  # a bad expert fails before anything is written
    if config.runner.init_from is not None and not resume:
        from pedsimkit.policies.rsl import load_checkpoint_dict

        load_checkpoint_dict(config.runner.init_from)  # so does an unreadable runner.init_from
    checkpoint_dir = run_dir / "checkpoints"
    saved_config = run_dir / "config.yaml"
    existing = latest_checkpoint(checkpoint_dir)
    if existing is not None and not resume:
        raise ConfigError(f"{run_dir}: the run directory already holds checkpoints; pass --resume or another --run-dir")
    if resume and existing is None:
        raise ConfigError(f"{run_dir}: --resume given but there is no checkpoint in {checkpoint_dir}")
    resolved = config.model_dump(mode="json")
    if rank == 0:
        checkpoint_dir.mkdir(parents=True, exist_ok=True)
        if resume and saved_config.is_file():
            # What may change on resume: the total iterations and where the logs go.
            previous = load_yaml_file(saved_config, "saved run config", MAX_CONFIG_BYTES, DataError)
            if not isinstance(previous, dict) or not isinstance(previous.get("runner", {}), dict):
                raise DataError(f"{saved_config}: damaged (not a run config); restore it or use another --run-dir")
            previous.get("runner", {}).pop("iterations", None)
            previous.pop("logging", None)
            current = {k: v for k, v in resolved.items() if k != "logging"}
            current["runner"] = {k: v for k, v in resolved["runner"].items() if k != "iterations"}
            if previous != current:
                raise ConfigError(f"{saved_config}: the config differs from the one this run started with")
        atomic_write_text(saved_config, yaml.safe_dump(resolved, sort_keys=False))
    seed = config.seed + rank
    torch.manual_seed(seed)
    env_config = rank_env_config(env_config_for(config), config.runner.rank_environments, ranks)
    env_config.seed = seed
    env = RslRlNavEnv(env_config, device=device, reward_scale=config.algorithm.reward_scale)
    # split: one update sees transitions_per_update over all ranks; copy: on every rank.
    robots = global_sum(env.num_envs) if config.runner.rank_environments == "split" else env.num_envs
    rsl_cfg = build_rsl_config(config, robots)
    runner = NavRunner(
        env,
        rsl_cfg,
        log_dir=str(run_dir / "tensorboard") if config.logging.tensorboard else None,
        device=device,
        checkpoint_extra={
            "pedsimkit_config": resolved,
            "observation_shapes": {k: list(v.shape[1:]) for k, v in env.get_observations().items()},
        },
    )
    if resume and existing is not None:
        runner.load(str(existing))
    elif config.runner.init_from is not None:
        runner.load_networks(config.runner.init_from)
    elif expert is not None:
        default_threads = torch.get_num_threads()
        torch.set_num_threads(config.runner.learn_threads or default_threads)
        try:
            _pretrain_from_expert(config, expert, runner, env_config, run_dir if rank == 0 else None, show_progress)
        finally:
            torch.set_num_threads(default_threads)
    metrics_path = run_dir / "metrics.csv"
    header = "iteration,mean_reward,success_rate,episodes,collect_s,learn_s,wall_s\n"
    wall_offset = 0.0  # a resumed run's clock continues from its last kept row
    if rank == 0:
        kept = ""
        if resume and metrics_path.exists():
            # Iterations after the checkpoint are done again: drop their rows, keep the earlier ones.
            lines = read_input_text(metrics_path, "metrics file", MAX_METRICS_BYTES).splitlines(keepends=True)[1:]
            kept = "".join(
                line
                for line in lines
                if line.split(",", 1)[0].isdigit() and int(line.split(",", 1)[0]) < runner.next_iteration
            )
            wall_offset = _last_wall_clock(kept)
        atomic_write_text(metrics_path, header + kept)
    last = {"success": math.nan, "reward": math.nan}
    recorder = _training_recorder(config, resume) if rank == 0 else None

    def on_iteration(it: int, stats: dict[str, float]) -> None:
        last.update(stats)
        if recorder is not None:
            recorder.log_scalars({k: v for k, v in stats.items() if math.isfinite(v)}, iteration=it)
            every = config.logging.rrd_episode_every
            if every and it % (config.runner.save_interval * every) == 0 and it > 0:
                _record_episode(recorder, runner, it, checkpoint_dir)
        with open(metrics_path, "a", newline="") as handle:
            csv.writer(handle).writerow(
                [
                    it,
                    f"{stats['reward']:.4f}",
                    f"{stats['success']:.4f}",
                    int(stats["episodes"]),
                    f"{stats['collect_s']:.3f}",
                    f"{stats['learn_s']:.3f}",
                    f"{wall_offset + time.time() - run_started:.1f}",
                ]
            )
        if it % config.runner.save_interval == 0:
            _prune(checkpoint_dir, config.runner.keep_checkpoints)

    try:
        runner.learn_with_progress(
            config.runner.iterations,
            checkpoint_dir,
            config.runner.save_interval,
            on_iteration=on_iteration,
            show_progress=show_progress and config.logging.progress_bar,
            rollout_threads=config.runner.rollout_threads,
            learn_threads=config.runner.learn_threads,
            critic_only_iterations=(
                config.pretrain.critic_only_iterations if config.pretrain.expert or config.runner.init_from else 0
            ),
            on_update=on_update,
        )
    finally:
        if recorder is not None:
            recorder.close()
    barrier()  # rank 0 writes the last checkpoint after the last update
    final = latest_checkpoint(checkpoint_dir)
    if final is None:
        raise DataError(f"{checkpoint_dir}: training wrote no checkpoint")
    policy_path = run_dir / "policy.pt"
    if rank == 0:
        _prune(checkpoint_dir, config.runner.keep_checkpoints)
        from pedsimkit.policies.ppo_policy import write_policy_file

        write_policy_file(final, policy_path)
    barrier()
    return TrainResult(
        run_dir, policy_path, final, config.runner.iterations, float(last["success"]), float(last["reward"])
    )
