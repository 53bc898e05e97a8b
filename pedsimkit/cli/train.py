"""``pedsimkit train`` and ``pedsimkit export``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
import yaml

from pedsimkit._atomic import check_output_file, current_outputs
from pedsimkit._limits import check_device, check_memory
from pedsimkit.core.behavior_choice import parse_behavior_option
from pedsimkit.errors import ConfigError, DataError

__all__ = ["register"]


def train(
    config: Path = typer.Argument(..., help="training config (YAML), e.g. configs/ppo_psd_mixed.yaml"),
    iterations: int | None = typer.Option(None, min=1, help="override runner.iterations"),
    run_dir: Path | None = typer.Option(None, help="run directory (default runs/<config name>)"),
    resume: bool = typer.Option(False, "--resume", help="continue from the latest checkpoint in the run directory"),
    seed: int | None = typer.Option(None, help="override seed"),
    device: str | None = typer.Option(None, help="override device (cpu, cuda, cuda:1)"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress bar"),
    rrd: Path | None = typer.Option(None, help="rerun recording of the training curves and evaluation episodes"),
    behavior: str = typer.Option(
        "", help="pedestrians of every group: 'orca', 'orca:0.5,sfm:0.5' or 'sfm(social_factor=3):0.5,orca:0.5'"
    ),
    set_fields: list[str] = typer.Option(
        [],
        "--set",
        help="override one config field, KEY=VALUE with a dotted key and a YAML value "
        "(e.g. --set runner.init_from=runs/ppo_psd_mixed_base/policy.pt); repeatable",
    ),
) -> None:
    """Train a map-based PPO policy (progress bar, TensorBoard, atomic checkpoints, --resume)."""
    # torch, rsl-rl and the evaluator load only for the command that needs them (`pedsimkit --help` stays fast).
    from pedsimkit.eval.training_monitor import open_training_monitor
    from pedsimkit.policies.config import load_train_config
    from pedsimkit.policies.distributed import process_ranks
    from pedsimkit.policies.trainer import train as run_training

    overrides = parse_set_options(set_fields)
    if iterations is not None:
        overrides["runner.iterations"] = iterations
    if seed is not None:
        overrides["seed"] = seed
    if device is not None:
        overrides["device"] = device
    if rrd is not None:
        overrides["logging.rrd"] = str(rrd)
        overrides.setdefault("logging.rrd_episode_every", 1)
    cfg = load_train_config(config, overrides)
    if behavior:  # docs/plugins.md: every group's strategy replaced, its parameters merged in
        cfg = cfg.model_copy(update={"env": cfg.env.with_behavior(parse_behavior_option(behavior))})
    check_device(cfg.device, f"{config}: device")
    _check_rollout_memory(cfg, config)
    target = run_dir or Path("runs") / cfg.name
    if target.exists() and not target.is_dir():
        raise ConfigError(f"--run-dir: {target} exists and is not a directory")
    if rrd is not None:
        check_output_file(rrd, "--rrd")
    result = run_training(cfg, target, resume=resume, show_progress=not quiet, monitor=open_training_monitor)
    if not process_ranks().is_main:
        return  # under torchrun only rank 0 reports
    typer.echo(
        f"trained {result.iterations} iterations; last success rate {result.final_success:.3f}, "
        f"mean reward {result.final_reward:.1f}"
    )
    typer.echo(f"policy: {result.policy_path}\ncheckpoint: {result.last_checkpoint}")


def parse_set_options(assignments: list[str]) -> dict[str, object]:
    """``--set KEY=VALUE`` options as load_train_config overrides: ``{dotted key: YAML value}``.

    Raises:
        ConfigError: an option without ``=``, with an empty key part, or whose value is not YAML.
    """
    overrides: dict[str, object] = {}
    for assignment in assignments:
        key, sep, text = assignment.partition("=")
        key = key.strip()
        if not sep or not key or any(not part for part in key.split(".")):
            raise ConfigError(f"--set {assignment!r}: expected KEY=VALUE with a dotted key, e.g. runner.iterations=10")
        try:
            overrides[key] = yaml.safe_load(text) if text.strip() else None
        except yaml.YAMLError:
            raise ConfigError(f"--set {key}: the value {text!r} is not YAML") from None
    return overrides


_CHANNELS = {"sensor-map": 1, "ped-map": 3}
"""Channels of the map sensors whose observations dominate a rollout's memory."""


def _check_rollout_memory(cfg: Any, source: Path) -> None:
    """Refuse a rollout whose observation storage alone would exceed the memory budget (before any env)."""
    cells = 0
    for name, channels in _CHANNELS.items():
        params = cfg.env.sensors.get(name)
        if isinstance(params, dict):
            size = (params.get("map") or {}).get("size", 48)
            cells += channels * (size * size if isinstance(size, int) and size > 0 else 48 * 48)
    envs = sum(group.count for group in cfg.env.groups)
    transitions = cfg.runner.transitions_per_update + envs  # rounded up to whole steps of every robot
    # float32 observations, held by rsl-rl's storage and once more while the update shuffles them.
    estimate = 2 * 4 * transitions * max(cells, 1)
    check_memory(
        f"{source}: runner.transitions_per_update",
        estimate + envs * (4 << 20),
        f"{transitions} transitions of {cells} map cells, {envs} environments",
    )


def export(
    checkpoint: Path = typer.Argument(..., help="policy file or training checkpoint"),
    out_dir: Path | None = typer.Option(None, help="output directory (default: beside the checkpoint)"),
    samples: int = typer.Option(256, min=1, help="observations used to check the exports against torch"),
) -> None:
    """Write ONNX and TorchScript versions of a policy, checked to give the torch policy's actions."""
    # torch and onnx load only for this command
    from pedsimkit.policies.export import export_policy

    target = out_dir or checkpoint.parent
    outputs = current_outputs()
    if outputs is not None and out_dir is None:  # both files appear only once both were written and checked
        for suffix in (".ts", ".onnx"):
            outputs.file(target / f"{checkpoint.stem}{suffix}", "--out-dir")
    report = export_policy(checkpoint, target, samples=samples)
    for line in report.lines():
        typer.echo(line)
    if not report.ok:
        raise DataError(f"{checkpoint}: exported policies disagree with the torch policy (see above)")


def curves(
    run_dir: Path = typer.Argument(..., help="a run directory (with metrics.csv)"),
    out: Path | None = typer.Option(None, help="PNG to write (default: RUN_DIR/training_curves.png)"),
) -> None:
    """Plot a run's training curves (mean episode return, success rate) to a PNG."""
    # matplotlib loads only for this command
    from pedsimkit.policies.curves import plot_training_curves

    path = out or run_dir / "training_curves.png"
    plot_training_curves(run_dir, path)  # staged: it appears under its name once the command succeeded
    typer.echo(f"wrote {path}")


def register(app: typer.Typer) -> None:
    app.command("train")(train)
    app.command("curves")(curves)
    app.command("export")(export)
