"""``pedsimkit train`` and ``pedsimkit export``."""

from __future__ import annotations

from pathlib import Path

import typer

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
) -> None:
    """Train a map-based PPO policy (progress bar, TensorBoard, atomic checkpoints, --resume)."""
    from pedsimkit.policies.config import load_train_config
    from pedsimkit.policies.trainer import train as run_training

    overrides: dict[str, object] = {}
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
    if cfg.device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            raise ConfigError(f"{config}: device {cfg.device!r} requested but CUDA is not available")
    target = run_dir or Path("runs") / cfg.name
    result = run_training(cfg, target, resume=resume, show_progress=not quiet)
    typer.echo(
        f"trained {result.iterations} iterations; last success rate {result.final_success:.3f}, "
        f"mean reward {result.final_reward:.1f}"
    )
    typer.echo(f"policy: {result.policy_path}\ncheckpoint: {result.last_checkpoint}")


def export(
    checkpoint: Path = typer.Argument(..., help="policy file or training checkpoint"),
    out_dir: Path | None = typer.Option(None, help="output directory (default: beside the checkpoint)"),
    samples: int = typer.Option(256, min=1, help="observations used to check the exports against torch"),
) -> None:
    """Write ONNX and TorchScript versions of a policy, checked to give the torch policy's actions."""
    from pedsimkit.policies.export import export_policy

    report = export_policy(checkpoint, out_dir or checkpoint.parent, samples=samples)
    for line in report.lines():
        typer.echo(line)
    if not report.ok:
        raise DataError(f"{checkpoint}: exported policies disagree with the torch policy (see above)")


def curves(
    run_dir: Path = typer.Argument(..., help="a run directory (with metrics.csv)"),
    out: Path | None = typer.Option(None, help="PNG to write (default: RUN_DIR/training_curves.png)"),
) -> None:
    """Plot a run's training curves (mean episode return, success rate) to a PNG."""
    from pedsimkit.policies.curves import plot_training_curves

    path = plot_training_curves(run_dir, out or run_dir / "training_curves.png")
    typer.echo(f"wrote {path}")


def register(app: typer.Typer) -> None:
    app.command("train")(train)
    app.command("curves")(curves)
    app.command("export")(export)
