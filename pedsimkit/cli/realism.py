"""``pedsimkit realism`` and ``pedsimkit calibrate``: behaviour plug-ins against recorded crowds (docs/realism.md)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import typer
import yaml
from pydantic import ValidationError

from pedsimkit._atomic import atomic_write_text
from pedsimkit.cli.common import fields_as_flags
from pedsimkit.core.plugins import format_validation_error
from pedsimkit.core.presets import read_parameter_file
from pedsimkit.errors import ConfigError

__all__ = ["register"]

_DATA_ROOT_HELP = "OpenTraj checkout for the short scene names (default: $PEDSIMKIT_OPENTRAJ)"


def _names(text: str, option: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ConfigError(f"{option}: give at least one strategy name")
    return names


def _load_params(path: Path | None) -> dict[str, dict[str, Any]]:
    """``--params FILE``: ``{strategy: {field: value}}``, or a file written by ``pedsimkit calibrate``."""
    if path is None:
        return {}
    behavior, params = read_parameter_file(path)
    if behavior is not None:
        return {behavior: params}
    out: dict[str, dict[str, Any]] = {}
    for name, value in params.items():
        if not isinstance(value, dict):
            raise ConfigError(f"{path}: {name}: expected a mapping of parameters, got {type(value).__name__}")
        out[str(name)] = value
    return out


def _config(**values: Any) -> Any:
    from pedsimkit.eval.realism import RealismConfig  # the realism evaluator loads only for these commands

    try:
        return RealismConfig(**{k: v for k, v in values.items() if v is not None})
    except ValidationError as exc:
        raise ConfigError(f"realism options: {format_validation_error(exc)}") from None


def realism(
    datasets: list[str] = typer.Argument(
        ..., help="scenes: eth hotel zara01 zara02 students03 (with --data-root), trajectory files or .npz datasets"
    ),
    behavior: str = typer.Option("orca,sfm", help="strategies to score, comma separated (presets: sfm@eth-ucy)"),
    params: Path | None = typer.Option(None, help="YAML {strategy: {field: value}}, or a calibrate parameter file"),
    data_root: Path | None = typer.Option(None, help=_DATA_ROOT_HELP),
    mode: str = typer.Option("focal", help="focal: one simulated pedestrian among recordings; all: everyone"),
    dt: float = typer.Option(0.1, help="simulation step, s"),
    radius: float = typer.Option(0.25, help="body radius of every pedestrian, m"),
    preferred_speed: float | None = typer.Option(None, help="max speed, m/s (default: each track's median speed)"),
    max_tracks: int | None = typer.Option(None, help="score at most this many tracks per scene"),
    batch_size: int = typer.Option(64, help="tracks per world (each simulated once per strategy)"),
    bootstrap: int = typer.Option(1000, help="bootstrap resamples of the confidence intervals"),
    seed: int = typer.Option(0, help="seed of the worlds and the bootstrap"),
    jobs: int = typer.Option(
        0, help="processes to simulate in (0: one per available core); the same results for any value"
    ),
    references: bool = typer.Option(True, help="also score constant-velocity and keep-velocity"),
    markdown: Path | None = typer.Option(None, help="write the table as Markdown"),
    json_out: Path | None = typer.Option(None, "--json", help="write everything measured as JSON"),
    png: Path | None = typer.Option(None, help="draw recorded against simulated paths of a few tracks"),
    rrd: Path | None = typer.Option(None, help="rerun recording of recorded and simulated paths"),
) -> None:
    """Score behaviour plug-ins against recorded pedestrian tracks: every track is simulated from its recorded
    start to its recorded end with the strategy, and compared with the recording (ADE/FDE, time to goal,
    speed and minimum-distance distributions, overlaps, path length), each with a bootstrap interval."""
    # the realism evaluator loads only for this command (`pedsimkit --help` stays fast).
    from pedsimkit.eval.realism import (
        load_scenes,
        markdown_table,
        plot_tracks,
        record_rrd,
        terminal_table,
        to_json_text,
    )
    from pedsimkit.eval.realism import realism as run_realism

    config = _config(
        mode=mode, dt=dt, radius=radius, preferred_speed=preferred_speed, max_tracks=max_tracks,
        batch_size=batch_size, bootstrap=bootstrap, seed=seed,
    )  # fmt: skip
    names = _names(behavior, "--behavior")
    per_strategy = _load_params(params)
    for out in (markdown, json_out, png, rrd):  # fail before the runs, not after
        if out is not None and not out.resolve().parent.is_dir():
            raise ConfigError(f"{out}: the directory {out.parent} does not exist")
    root = data_root or (Path(os.environ["PEDSIMKIT_OPENTRAJ"]) if os.environ.get("PEDSIMKIT_OPENTRAJ") else None)
    scenes = load_scenes(datasets, root)

    def progress(scene: str, name: str, seconds: float) -> None:
        typer.echo(f"{scene:>12}  {name:<24} {seconds:6.1f} s", err=True)

    with fields_as_flags({"dt": "--dt", "jobs": "--jobs"}):
        result = run_realism(scenes, names, config, per_strategy, references=references, progress=progress, jobs=jobs)
    typer.echo(terminal_table(result), nl=False)
    typer.echo(f"{result.seconds:.1f} s for {len(scenes)} scene(s)")
    if markdown is not None:
        atomic_write_text(markdown, markdown_table(result))
    if json_out is not None:
        atomic_write_text(json_out, to_json_text(result))
    if png is not None:
        plot_tracks(result, png)
    if rrd is not None:
        record_rrd(result, rrd)


def _bounds(values: list[str]) -> dict[str, tuple[float, float]]:
    out: dict[str, tuple[float, float]] = {}
    for text in values:
        name, sep, rest = text.partition("=")
        low, sep2, high = rest.partition(":")
        try:
            if not (sep and sep2):
                raise ValueError
            out[name.strip()] = (float(low), float(high))
        except ValueError:
            raise ConfigError(f"--bound: expected NAME=LOW:HIGH, got {text!r}") from None
    return out


def _fixed(values: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for text in values:
        name, sep, value = text.partition("=")
        if not sep or not name.strip():
            raise ConfigError(f"--set: expected NAME=VALUE, got {text!r}")
        out[name.strip()] = yaml.safe_load(value)
    return out


def calibrate(
    behavior: str = typer.Argument(..., help="the strategy to fit (a behaviour plug-in, or a preset NAME@PRESET)"),
    train: str = typer.Option("eth,zara01", help="training scenes, comma separated"),
    test: str = typer.Option("hotel,zara02,students03", help="held-out scenes, comma separated ('' for none)"),
    study: Path | None = typer.Option(None, help="optuna journal file shared by the workers (created if missing)"),
    storage: str | None = typer.Option(None, help="or an optuna storage URL (sqlite:///fit.db, postgresql://...)"),
    study_name: str | None = typer.Option(None, help="study name in the storage (default: BEHAVIOR-METRIC)"),
    trials: int = typer.Option(40, min=1, help="finished trials the study should hold; a worker stops there"),
    metric: str = typer.Option("ade", help="realism metric to minimise on the training scenes"),
    param: str = typer.Option("", help="parameters to fit, comma separated (default: every numeric one)"),
    bound: list[str] = typer.Option([], help="NAME=LOW:HIGH, overriding a parameter's range (repeatable)"),
    set_: list[str] = typer.Option([], "--set", help="NAME=VALUE, a parameter fixed during the fit (repeatable)"),
    train_tracks: int | None = typer.Option(60, help="tracks per training scene during the search (None: all)"),
    seed: int = typer.Option(0, help="sampler seed (plus the trials already in the study) and realism seed"),
    evaluate: bool = typer.Option(True, help="score the best parameters on train and test at the end"),
    out: Path | None = typer.Option(None, help="write the best parameters as a parameter file (YAML)"),
    json_out: Path | None = typer.Option(None, "--json", help="write the result as JSON"),
    data_root: Path | None = typer.Option(None, help=_DATA_ROOT_HELP),
    dt: float = typer.Option(0.1, help="simulation step, s"),
    radius: float = typer.Option(0.25, help="body radius of every pedestrian, m"),
) -> None:
    """Fit a strategy's parameters to recorded crowds with optuna (TPE), seeded and resumable; several
    workers may share one study (--study journal file or --storage URL). Reports the fit on held-out scenes."""
    # optuna and the simulator load only for this command (`pedsimkit --help` stays fast).
    from pedsimkit.eval.calibrate import calibrate as run_calibrate
    from pedsimkit.eval.calibrate import write_parameter_file
    from pedsimkit.eval.realism import load_scenes

    config = _config(dt=dt, radius=radius, seed=seed)
    for path in (out, json_out):
        if path is not None and not path.resolve().parent.is_dir():
            raise ConfigError(f"{path}: the directory {path.parent} does not exist")
    root = data_root or (Path(os.environ["PEDSIMKIT_OPENTRAJ"]) if os.environ.get("PEDSIMKIT_OPENTRAJ") else None)
    train_names = _names(train, "--train")
    test_names = [n.strip() for n in test.split(",") if n.strip()]
    train_scenes = load_scenes(train_names, root)
    test_scenes = load_scenes(test_names, root) if test_names else {}

    def progress(number: int, value: float, params: dict[str, Any]) -> None:
        shown = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items())
        typer.echo(f"trial {number:3d}  {metric}={value:.4f}  {shown}", err=True)

    with fields_as_flags({"bounds": "--bound", "metric": "--metric", "study": "--study", "dt": "--dt"}):
        result = run_calibrate(
            behavior, train_scenes, test_scenes, study=study, storage=storage, study_name=study_name, trials=trials,
            metric=metric, names=_names(param, "--param") if param else None, bounds=_bounds(bound),
            fixed=_fixed(set_), config=config, train_tracks=train_tracks, seed=seed, evaluate=evaluate,
            progress=progress,
        )  # fmt: skip
    typer.echo(f"best of {result.trials} trials: {metric} = {result.best_value:.4f} (training subsample)")
    typer.echo(
        "  " + ", ".join(f"{k}: {v:.4g}" if isinstance(v, float) else f"{k}: {v}" for k, v in result.params.items())
    )
    for split, rows in result.evaluation.items():
        for label, metrics in rows.items():
            m = metrics[metric]
            typer.echo(f"  {split:<5} {label:<18} {metric} {m['value']:.3f} [{m['low']:.3f}, {m['high']:.3f}]")
    if out is not None:
        write_parameter_file(result, out, train=list(train_scenes), test=list(test_scenes), config=config)
        typer.echo(f"wrote {out}")
    if json_out is not None:
        body = {
            "behavior": result.behavior,
            "metric": result.metric,
            "params": result.params,
            "trials": result.trials,
            "best_value": result.best_value,
            "evaluation": result.evaluation,
            "seconds": result.seconds,
        }
        atomic_write_text(json_out, json.dumps(body, indent=2, default=float) + "\n")


def register(app: typer.Typer) -> None:
    """Add ``realism`` and ``calibrate`` to the ``pedsimkit`` command."""
    app.command("realism")(realism)
    app.command("calibrate")(calibrate)
