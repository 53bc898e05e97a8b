"""``pedsimkit train``: map-based PPO on a configurable mixture of strategies (rsl-rl OnPolicyRunner).

A run directory holds::

    config.yaml          the resolved configuration (every default filled in)
    checkpoints/         model_<it>.pt, written atomically every save_interval iterations and at the end
    policy.pt            the final actor only (small; what `evaluate` and `export` need)
    metrics.csv          one row per iteration: reward, success rate, timings
    tensorboard/         rsl-rl's TensorBoard events
    pretrain.csv         with ``pretrain.expert``: one row per cloning epoch (round 0 = cloning, then DAgger)
    pretrained.pt        the networks after pretraining, before the first PPO update
    pretrain_state.pt    only while pretraining: the weights after each finished phase (``--resume`` continues)

:func:`train` reads top to bottom as the run: check the inputs, write the config, build the
environments and the runner, choose the starting weights, open the metrics, learn, write the policy.
What watches a run besides ``metrics.csv`` (a rerun recording, evaluation episodes) is a
:class:`TrainingMonitor` handed in by the caller (``pedsimkit train`` passes
:func:`pedsimkit.eval.open_training_monitor`), so this package never imports the evaluator.
"""

from __future__ import annotations

import csv
import math
import re
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import torch
import yaml
from pydantic import ValidationError
from tqdm import tqdm

from pedsimkit._atomic import atomic_write, atomic_write_text
from pedsimkit._inputs import MAX_CONFIG_BYTES, MAX_METRICS_BYTES, load_yaml_file, read_input_text
from pedsimkit._runlock import run_directory_locked
from pedsimkit.core.plugins import format_validation_error, get_registry
from pedsimkit.envs.batched import CrowdNavVecEnv
from pedsimkit.envs.config import DEFAULT_SENSORS, EnvConfig
from pedsimkit.envs.rsl_vecenv import RslRlNavEnv
from pedsimkit.errors import ConfigError, DataError, PluginError
from pedsimkit.policies.config import TrainConfig, build_rsl_config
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
from pedsimkit.policies.ppo_policy import write_policy_file
from pedsimkit.policies.pretrain import (
    Demonstrations,
    collect_demonstrations,
    greedy_student,
    merge_demonstrations,
    pretrain,
    require_unicycle,
    scores_actions,
    truncate_demonstrations,
)
from pedsimkit.policies.rsl import NavRunner, load_checkpoint_dict
from pedsimkit.policies.shield import SensorMapShield, shield_for_sensors

__all__ = [
    "MonitorFactory",
    "TrainResult",
    "TrainingMonitor",
    "build_rsl_config",
    "latest_checkpoint",
    "train",
]

CHECKPOINT_PATTERN = re.compile(r"^model_(\d+)\.pt$")
PRETRAINED_FILE = "pretrained.pt"
"""The networks after demonstration pretraining, before the first PPO update."""
PRIVILEGED_SENSOR = "crowd-state"
"""The sensor whose ``crowd_state`` vector a privileged critic reads."""

METRICS_HEADER = "iteration,mean_reward,success_rate,episodes,collect_s,learn_s,wall_s\n"


class TrainingMonitor(Protocol):
    """Watches a run on rank 0, after every PPO iteration (e.g. a rerun recording with evaluation episodes).

    ``stats`` holds ``reward`` (mean return of the last 100 episodes), ``success`` (success rate of
    this iteration's episodes), ``episodes``, ``collect_s`` and ``learn_s``. ``checkpoint()`` writes
    (once) and returns ``checkpoints/model_<iteration>.pt`` of the current networks, for a monitor
    that evaluates the policy.
    """

    def on_iteration(self, iteration: int, stats: Mapping[str, float], checkpoint: Callable[[], Path]) -> None:
        """Called on rank 0 after each iteration, before its ``metrics.csv`` row is written."""

    def close(self) -> None:
        """Called once when learning ends (also after an error)."""


MonitorFactory = Callable[[TrainConfig, bool], TrainingMonitor | None]
"""``factory(config, resume)``: the monitor of a run (None: nothing to watch); opened on rank 0
once the config is checked and the run directory is written, so a refused run leaves no recording."""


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
        ConfigError: unknown expert, bad ``expert_params``, not a unicycle policy, or soft labels or the
            expected regret from an expert that does not score actions (names the field).
    """
    name = config.pretrain.expert
    if name is None:
        return None
    try:
        expert = get_registry().policy(name, config.pretrain.expert_params)
    except (PluginError, ConfigError, DataError) as exc:
        raise ConfigError(f"pretrain.expert: {exc}") from None
    require_unicycle(expert)
    # The options that read the expert's action costs, each with the value that turns it off.
    for field, off in (("soft_label_temperature", 0.0), ("regret_weight", 0.0), ("vetoed_state_weight", 1.0)):
        if getattr(config.pretrain, field) > off:
            if config.policy.variant not in ("psd", "sd"):
                raise ConfigError(
                    f"pretrain.{field}: the expert's action costs are for the discrete variants (psd, sd)"
                )
            if not scores_actions(expert):
                raise ConfigError(
                    f"pretrain.{field} needs an expert that scores the 28 actions (action_costs or "
                    f"observed_action_costs), which {name!r} does not"
                )
    return expert


def _labelled_demonstrations(
    config: TrainConfig,
    env_config: EnvConfig,
    expert: Any,
    transitions: int,
    student: Callable[[dict[str, Any]], Any] | None = None,
    progress: str | None = None,
) -> Demonstrations:
    """About ``transitions`` robot steps on ``env_config``'s scenes labelled by ``expert`` (driven by
    ``student`` in DAgger rounds). With ``split`` the ranks share them out; every rank keeps the same
    number, so their cloning steps (and gradient all-reduces) pair up."""
    split = process_ranks().world_size if config.runner.rank_environments == "split" else 1
    demos = collect_demonstrations(
        CrowdNavVecEnv(env_config),
        expert,
        config.training_groups,
        math.ceil(transitions / split),
        config.policy.variant in ("psd", "sd"),
        config.algorithm.gamma,
        config.algorithm.reward_scale,
        student=student,
        progress=progress,
    )
    return truncate_demonstrations(demos, global_min(len(demos.returns)))


def _pretrain_rows(round_index: int, epochs: list[dict[str, float]], success: float) -> list[str]:
    """``pretrain.csv`` rows of one cloning round (one per epoch)."""
    return [
        f"{round_index},{int(e['epoch'])},{e['actor_loss']:.5f},{e['accuracy']:.4f},{e['critic_loss']:.5f},"
        f"{success:.4f},{e['val_actor_loss']:.5f},{e['val_accuracy']:.4f},{e['val_regret']:.4f}"
        for e in epochs
    ]


PRETRAIN_HEADER = "round,epoch,actor_loss,accuracy,critic_loss,demo_success_rate,val_actor_loss,val_accuracy,val_regret"
"""Columns of ``pretrain.csv``; the ``val_`` ones are NaN without ``pretrain.validation_transitions``."""

VALIDATION_SEED_OFFSET = 500_009
"""The held-out demonstrations' scenes use the demonstration seed + this (DAgger rounds use + 1, 2, ...)."""

PRETRAIN_STATE = "pretrain_state.pt"
"""Progress of an unfinished pretraining, in the run directory: written atomically after the
cloning and after every DAgger round, removed once ``pretrained.pt`` is written."""


def _replay_shuffles(generator: torch.Generator, size: int, epochs: int) -> None:
    """Advance ``generator`` as ``epochs`` passes of :func:`pretrain` over ``size`` samples do."""
    for _ in range(epochs):
        torch.randperm(size, generator=generator)


def _read_pretrain_state(path: Path, settings: Any) -> dict[str, Any]:
    """The saved progress of an interrupted pretraining (see :data:`PRETRAIN_STATE`).

    Raises:
        DataError: the file cannot be read or does not belong to this config's pretraining.
    """
    state = load_checkpoint_dict(path)
    phases = state.get("phase_actors")
    if not isinstance(phases, list) or not 1 <= len(phases) <= settings.dagger_rounds + 1:
        raise DataError(f"{path}: not the pretraining progress of this config (phases done: {phases!r:.40})")
    return state


def _pretrain_from_expert(
    config: TrainConfig,
    expert: Any,
    runner: Any,
    env_config: Any,
    run_dir: Path,
    is_writer: bool,
    show_progress: bool,
    resume: bool,
) -> float:
    """Behaviour cloning before PPO (:mod:`pedsimkit.policies.pretrain`), then ``dagger_rounds`` DAgger
    rounds on new scenes driven by the greedy student; writes ``pretrain.csv`` and ``pretrained.pt``
    (the cloned networks, a checkpoint ``evaluate`` reads) into the run directory (rank 0).

    After the cloning and after each round the weights are saved to :data:`PRETRAIN_STATE`; a
    ``resume`` collects the finished phases' demonstrations again (cheap next to the cloning: same
    scenes, same expert, same students, so the same data) instead of storing gigabytes of them,
    and continues with the first unfinished phase, ending with the networks an uninterrupted run
    has. Returns the wall seconds the pretraining took, interrupted attempts included.
    """
    settings = config.pretrain
    state_path = run_dir / PRETRAIN_STATE
    saved = _read_pretrain_state(state_path, settings) if resume and state_path.is_file() else None
    actors: list[dict[str, torch.Tensor]] = saved["phase_actors"] if saved else []  # actor after each finished phase
    rows: list[str] = saved["rows"] if saved else [PRETRAIN_HEADER]
    earlier_s = float(saved["wall_s"]) if saved else 0.0
    started = time.time()
    demo_config = env_config.model_copy(deep=True)
    demo_config.seed = env_config.seed + settings.seed_offset
    discrete = config.policy.variant in ("psd", "sd")
    device = torch.device(runner.device)
    actor, critic = runner.alg.actor, runner.alg.critic
    label = "clone" if show_progress and config.logging.progress_bar and is_writer else None

    def phase_done(result: Any) -> None:
        actors.append({k: v.detach().clone() for k, v in actor.state_dict().items()})
        if is_writer:
            progress = {
                "actor_state_dict": actors[-1],  # also a checkpoint `evaluate` reads
                "critic_state_dict": critic.state_dict(),
                "phase_actors": actors,
                "rows": rows,
                "last_epoch": result.epochs[-1],
                "clone_s": clone_s,
                "wall_s": earlier_s + time.time() - started,
            }
            atomic_write(state_path, lambda tmp: torch.save(progress, tmp))

    collect_started = time.time()
    demos = _labelled_demonstrations(
        config, demo_config, expert, settings.transitions, progress=None if label is None else "expert drives"
    )
    validation = None
    if settings.validation_transitions:
        held_out_config = demo_config.model_copy(deep=True)
        held_out_config.seed = demo_config.seed + VALIDATION_SEED_OFFSET
        validation = _labelled_demonstrations(
            config,
            held_out_config,
            expert,
            settings.validation_transitions,
            progress=None if label is None else "expert drives (held out)",
        )
    collect_s = time.time() - collect_started
    generator = torch.Generator().manual_seed(demo_config.seed)
    expert_success = demos.success_rate
    clone_s = float(saved["clone_s"]) if saved else 0.0
    last_epoch: dict[str, float] = saved["last_epoch"] if saved else {}
    if saved:
        critic.load_state_dict(saved["critic_state_dict"])  # the collections below do not use the critic
        _replay_shuffles(generator, len(demos.returns), settings.epochs)
    else:
        result = pretrain(
            actor, critic, demos, settings, discrete, device, generator, progress=label, validation=validation
        )
        clone_s, last_epoch = result.seconds, result.epochs[-1]
        rows += _pretrain_rows(0, result.epochs, demos.success_rate)
        phase_done(result)
    student_success = math.nan
    for round_index in range(1, settings.dagger_rounds + 1):
        finished = round_index < len(actors)
        actor.load_state_dict(actors[round_index - 1])  # the student of this round
        collect_started = time.time()
        round_config = demo_config.model_copy(deep=True)
        round_config.seed = demo_config.seed + round_index  # new scenes every round
        student = greedy_student(actor, config.observation_groups, device, discrete)
        fresh = _labelled_demonstrations(
            config,
            round_config,
            expert,
            settings.dagger_transitions,
            student,
            progress=None if label is None else f"DAgger {round_index}/{settings.dagger_rounds}: student drives",
        )
        collect_s += time.time() - collect_started
        student_success = fresh.success_rate
        seen = len(demos.returns)
        demos = merge_demonstrations(demos, fresh)
        if finished:
            _replay_shuffles(generator, len(demos.returns), settings.dagger_epochs)
            continue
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
            validation=validation,
        )
        clone_s, last_epoch = clone_s + step.seconds, step.epochs[-1]
        rows += _pretrain_rows(round_index, step.epochs, fresh.success_rate)
        phase_done(step)
    actor.load_state_dict(actors[-1])  # the last phase's actor, also where that phase was replayed
    wall_s = earlier_s + time.time() - started
    if not is_writer:
        return wall_s
    atomic_write_text(run_dir / "pretrain.csv", "\n".join(rows) + "\n")
    runner.save(
        str(run_dir / PRETRAINED_FILE),
        {"pretrain": {"expert_success_rate": expert_success, "wall_s": wall_s}},
    )
    state_path.unlink(missing_ok=True)
    message = (
        f"pretrain: {len(demos.returns)} transitions labelled by {settings.expert} (expert success "
        f"{expert_success:.2f}; student success in the last DAgger round {student_success:.2f}) collected in "
        f"{collect_s:.0f} s, cloned in {clone_s:.0f} s: "
        + (f"accuracy {last_epoch['accuracy']:.3f}" if discrete else f"squared error {last_epoch['actor_loss']:.4f}")
        + f", critic loss {last_epoch['critic_loss']:.3f}"
    )
    if validation is not None:
        held_out = [last_epoch.get(f"val_{k}", math.nan) for k in ("accuracy", "actor_loss", "regret")]
        message += f"; held out: accuracy {held_out[0]:.3f}, loss {held_out[1]:.3f}, regret {held_out[2]:.2f} s"
    if show_progress and config.logging.progress_bar:
        tqdm.write(message)
    return wall_s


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


def _checkpoint_to_resume(run_dir: Path, checkpoint_dir: Path, resume: bool) -> Path | None:
    """The latest checkpoint when resuming, None for a fresh run or one resumed in (or right after)
    its pretraining.

    Raises:
        ConfigError: checkpoints or pretraining progress exist but ``resume`` is False, or
            ``resume`` with nothing to resume from.
    """
    existing = latest_checkpoint(checkpoint_dir)
    pretrained = [p for p in (run_dir / PRETRAIN_STATE, run_dir / PRETRAINED_FILE) if p.is_file()]
    if existing is not None and not resume:
        raise ConfigError(f"{run_dir}: the run directory already holds checkpoints; pass --resume or another --run-dir")
    if pretrained and not resume:
        raise ConfigError(
            f"{run_dir}: the run directory holds a pretraining ({pretrained[0].name}); "
            "pass --resume or another --run-dir"
        )
    if resume and existing is None and not pretrained:
        raise ConfigError(f"{run_dir}: --resume given but there is no checkpoint in {checkpoint_dir}")
    return existing


def _fixed_on_resume(config: dict[str, Any]) -> dict[str, Any]:
    """A dumped config without what a resume may change: the total iterations and the logging."""
    kept = {k: v for k, v in config.items() if k != "logging"}
    kept["runner"] = {k: v for k, v in config["runner"].items() if k != "iterations"}
    return kept


def _write_run_config(run_dir: Path, resolved: dict[str, Any], resume: bool) -> None:
    """Write ``config.yaml``; a resumed run's config must equal the saved one (rank 0 only).

    What may change on resume: the total iterations and where the logs go. The saved config is
    validated again first, so an option added to pedsimkit after the run started compares equal
    when the current config leaves it at its default (the run was made without it).

    Raises:
        ConfigError: a resumed run's config differs from the saved one.
        DataError: the saved config is damaged, or no longer a valid config for this version.
    """
    (run_dir / "checkpoints").mkdir(parents=True, exist_ok=True)
    saved_config = run_dir / "config.yaml"
    if resume and saved_config.is_file():
        saved = load_yaml_file(saved_config, "saved run config", MAX_CONFIG_BYTES, DataError)
        if not isinstance(saved, dict) or not isinstance(saved.get("runner", {}), dict):
            raise DataError(f"{saved_config}: damaged (not a run config); restore it or use another --run-dir")
        try:
            previous = TrainConfig.model_validate(saved).model_dump(mode="json")
        except ValidationError as exc:
            raise DataError(
                f"{saved_config}: not a valid config for this pedsimkit ({format_validation_error(exc)}); "
                "resume with the version that started the run, or use another --run-dir"
            ) from None
        if _fixed_on_resume(previous) != _fixed_on_resume(resolved):
            raise ConfigError(f"{saved_config}: the config differs from the one this run started with")
    atomic_write_text(saved_config, yaml.safe_dump(resolved, sort_keys=False))


def _build_runner(
    config: TrainConfig, ranks: Ranks, device: str, run_dir: Path, resolved: dict[str, Any]
) -> tuple[NavRunner, EnvConfig]:
    """This rank's environments (seeded ``seed + rank``) and the rsl-rl runner over them."""
    seed = config.seed + ranks.rank
    torch.manual_seed(seed)
    env_config = rank_env_config(env_config_for(config), config.runner.rank_environments, ranks)
    env_config.seed = seed
    env = RslRlNavEnv(env_config, device=device, reward_scale=config.algorithm.reward_scale)
    # split: one update sees transitions_per_update over all ranks; copy: on every rank.
    robots = global_sum(env.num_envs) if config.runner.rank_environments == "split" else env.num_envs
    runner = NavRunner(
        env,
        build_rsl_config(config, robots),
        log_dir=str(run_dir / "tensorboard") if config.logging.tensorboard else None,
        device=device,
        checkpoint_extra={
            "pedsimkit_config": resolved,
            "observation_shapes": {k: list(v.shape[1:]) for k, v in env.get_observations().items()},
        },
        clone_kl=config.algorithm.clone_kl,
        shield_veto=_veto_shield(config),
    )
    return runner, env_config


def _veto_shield(config: TrainConfig) -> tuple[SensorMapShield, float] | None:
    """``algorithm.shield_veto``'s shield and weight (the config validated that it can be built)."""
    veto = config.algorithm.shield_veto
    if veto is None:
        return None
    shield, _ = shield_for_sensors(
        config.env.sensors, config.observation_groups, veto.horizon, veto.radius, veto.margin, veto.movers
    )
    return shield, veto.coef


def _load_starting_weights(
    config: TrainConfig,
    runner: NavRunner,
    resume_from: Path | None,
    resume: bool,
    expert: Any,
    env_config: EnvConfig,
    run_dir: Path,
    is_writer: bool,
    show_progress: bool,
) -> float:
    """Resume from ``resume_from``; else clone the expert (if any), starting from
    ``runner.init_from``'s networks when set, resuming an interrupted pretraining or starting from
    its finished ``pretrained.pt``; else start from ``runner.init_from`` (or fresh weights).

    Returns the wall seconds spent in pretraining before this process started (0 for a fresh run),
    so that ``metrics.csv``'s wall clock counts them. Only rank 0 (``is_writer``) writes files.
    """
    if resume_from is not None:
        runner.load(str(resume_from))
    elif config.runner.init_from is not None and expert is None:
        runner.load_networks(config.runner.init_from)
    elif expert is not None and resume and (run_dir / PRETRAINED_FILE).is_file():
        # Interrupted between the pretraining and the first PPO checkpoint.
        path = run_dir / PRETRAINED_FILE
        runner.load_networks(str(path))
        return float(load_checkpoint_dict(path).get("infos", {}).get("pretrain", {}).get("wall_s", 0.0))
    elif expert is not None:
        if config.runner.init_from is not None:  # the cloning fine-tunes these networks (an interrupted
            runner.load_networks(config.runner.init_from)  # one restores its phases' own below)
        default_threads = torch.get_num_threads()
        torch.set_num_threads(config.runner.learn_threads or default_threads)
        started = time.time()
        try:
            wall_s = _pretrain_from_expert(
                config, expert, runner, env_config, run_dir, is_writer, show_progress, resume
            )
        finally:
            torch.set_num_threads(default_threads)
        return wall_s - (time.time() - started)
    return 0.0


class _MetricsFile:
    """``metrics.csv``, one row per iteration (rank 0 only).

    A resumed run does the iterations after its checkpoint again: their rows are dropped, the earlier
    ones kept, and ``wall_s`` continues from the last kept row.
    """

    def __init__(self, path: Path, run_started: float, resume: bool, next_iteration: int) -> None:
        self.path, self.run_started = path, run_started
        kept = ""
        if resume and path.exists():
            lines = read_input_text(path, "metrics file", MAX_METRICS_BYTES).splitlines(keepends=True)[1:]
            kept = "".join(
                line
                for line in lines
                if line.split(",", 1)[0].isdigit() and int(line.split(",", 1)[0]) < next_iteration
            )
        self.wall_offset = _last_wall_clock(kept)
        atomic_write_text(path, METRICS_HEADER + kept)

    def append(self, iteration: int, stats: Mapping[str, float]) -> None:
        with open(self.path, "a", newline="") as handle:
            csv.writer(handle).writerow(
                [
                    iteration,
                    f"{stats['reward']:.4f}",
                    f"{stats['success']:.4f}",
                    int(stats["episodes"]),
                    f"{stats['collect_s']:.3f}",
                    f"{stats['learn_s']:.3f}",
                    f"{self.wall_offset + time.time() - self.run_started:.1f}",
                ]
            )


def _checkpoint_at(runner: NavRunner, checkpoint_dir: Path, iteration: int) -> Path:
    """``model_<iteration>.pt`` of the current networks, written now unless it exists."""
    checkpoint = checkpoint_dir / f"model_{iteration}.pt"
    if not checkpoint.exists():
        runner.save(str(checkpoint))
    return checkpoint


def _write_final_policy(run_dir: Path, checkpoint_dir: Path, keep: int, rank: int) -> tuple[Path, Path]:
    """(last checkpoint, ``policy.pt``): rank 0 prunes old checkpoints and writes the policy file."""
    barrier()  # rank 0 writes the last checkpoint after the last update
    final = latest_checkpoint(checkpoint_dir)
    if final is None:
        raise DataError(f"{checkpoint_dir}: training wrote no checkpoint")
    policy_path = run_dir / "policy.pt"
    if rank == 0:
        _prune(checkpoint_dir, keep)
        write_policy_file(final, policy_path)
    barrier()
    return final, policy_path


@run_directory_locked(is_writer=lambda: process_ranks().rank == 0)  # a second writer is refused (_runlock.py)
def train(
    config: TrainConfig,
    run_dir: str | Path,
    resume: bool = False,
    show_progress: bool = True,
    on_update: Callable[[Any, int], None] | None = None,
    monitor: MonitorFactory | None = None,
) -> TrainResult:
    """Train (or resume) a run; see the module docstring for what the run directory holds.

    Under ``torchrun`` (:mod:`pedsimkit.policies.distributed`) every rank builds its share of the
    environments (``runner.rank_environments``, seeded ``seed + rank``) on the CPU or on
    ``cuda:LOCAL_RANK``; gradients are averaged over the ranks (gloo on CPU, NCCL on CUDA) and only
    rank 0 writes files. ``on_update(runner, iteration)`` is called on every rank after each PPO
    update. ``monitor(config, resume)`` opens the run's :class:`TrainingMonitor` on rank 0 (the
    ``logging.rrd`` recording needs one: :func:`pedsimkit.eval.open_training_monitor`).

    Raises:
        ConfigError: the run directory already has checkpoints and ``resume`` is False, a resumed
            run's config differs from the saved one, or ``logging.rrd`` is set without a monitor.
        DataError: the latest checkpoint cannot be read.
    """
    run_started = time.time()  # metrics.csv's wall_s counts pretraining too
    ranks = process_ranks()
    device = rank_device(config.device, ranks)
    if ranks.world_size > 1:
        # Not numba.set_num_threads: under its OpenMP layer that call makes torch's convolutions
        # ~10x slower (measured). Training scenes are below the ORCA kernel's parallel threshold.
        init_process_group(device, ranks)
    run_dir = Path(run_dir)
    checkpoint_dir = run_dir / "checkpoints"
    is_writer = ranks.rank == 0

    # 1. Everything that can be refused is checked before a file is written.
    if config.logging.rrd and monitor is None:
        raise ConfigError(
            "logging.rrd: recording a run needs a training monitor: pass monitor=pedsimkit.eval.open_training_monitor "
            "(pedsimkit train does)"
        )
    expert = _expert_policy(config)
    if config.runner.init_from is not None and not resume:
        load_checkpoint_dict(config.runner.init_from)
    resume_from = _checkpoint_to_resume(run_dir, checkpoint_dir, resume)
    resolved = config.model_dump(mode="json")
    if is_writer:
        _write_run_config(run_dir, resolved, resume)

    # 2. Environments, runner and the starting weights (resumed, init_from, cloned or fresh).
    runner, env_config = _build_runner(config, ranks, device, run_dir, resolved)
    earlier_s = _load_starting_weights(
        config, runner, resume_from, resume, expert, env_config, run_dir, is_writer, show_progress
    )
    if resume_from is None:  # algorithm.clone_kl anchors to the start; a resumed run's is in its checkpoint
        runner.reset_anchor()
    run_started -= earlier_s  # an interrupted pretraining's time counts in metrics.csv's wall_s

    # 3. PPO, with a metrics row (and the monitor) after every iteration.
    metrics = _MetricsFile(run_dir / "metrics.csv", run_started, resume, runner.next_iteration) if is_writer else None
    watcher = monitor(config, resume) if monitor is not None and is_writer else None
    last = {"success": math.nan, "reward": math.nan}

    def after_iteration(iteration: int, stats: dict[str, float]) -> None:
        last.update(stats)
        if watcher is not None:
            watcher.on_iteration(iteration, stats, lambda: _checkpoint_at(runner, checkpoint_dir, iteration))
        if metrics is not None:
            metrics.append(iteration, stats)
        if iteration % config.runner.save_interval == 0:
            _prune(checkpoint_dir, config.runner.keep_checkpoints)

    try:
        runner.learn_with_progress(
            config.runner.iterations,
            checkpoint_dir,
            config.runner.save_interval,
            on_iteration=after_iteration,
            show_progress=show_progress and config.logging.progress_bar,
            rollout_threads=config.runner.rollout_threads,
            learn_threads=config.runner.learn_threads,
            critic_only_iterations=(
                config.pretrain.critic_only_iterations if config.pretrain.expert or config.runner.init_from else 0
            ),
            on_update=on_update,
        )
    finally:
        if watcher is not None:
            watcher.close()

    # 4. The final checkpoint and policy.pt.
    final, policy_path = _write_final_policy(run_dir, checkpoint_dir, config.runner.keep_checkpoints, ranks.rank)
    return TrainResult(
        run_dir, policy_path, final, config.runner.iterations, float(last["success"]), float(last["reward"])
    )
