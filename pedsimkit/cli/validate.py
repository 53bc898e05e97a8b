"""``pedsimkit validate``: a policy on a real recording, open loop and in reactive replay (docs/validation.md)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer

from pedsimkit._atomic import atomic_write_text
from pedsimkit.errors import ConfigError

__all__ = ["register"]


def _bounds(text: str) -> tuple[float, float, float, float] | None:
    if not text:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"--bounds: expected X_MIN,Y_MIN,X_MAX,Y_MAX, got {text!r}") from None
    if len(values) != 4 or not (values[0] < values[2] and values[1] < values[3]):
        raise ConfigError(f"--bounds: expected X_MIN,Y_MIN,X_MAX,Y_MAX with min < max, got {text!r}")
    return (values[0], values[1], values[2], values[3])


def validate(
    policy: str = typer.Argument(..., help="a checkpoint / policy file (.pt), or a policy plug-in (orca, straight)"),
    dataset: Path = typer.Argument(..., help="replay dataset (.npz from pedsimkit import-bag)"),
    mode: str = typer.Option("both", help="open-loop, replay or both (open loop needs a trained policy)"),
    horizon: float = typer.Option(1.5, help="open loop: seconds each (v, w) is rolled forward"),
    base: str = typer.Option("orca", help="replay: strategy taking over a pedestrian near the robot (orca, sfm, ...)"),
    trigger_radius: float = typer.Option(2.0, help="replay: robot distance (m) that hands a pedestrian over"),
    window: float = typer.Option(20.0, help="replay: window length and episode time limit, s"),
    stride: float | None = typer.Option(None, help="replay: s between window starts (default: window / 2)"),
    goal_horizon: float | None = typer.Option(
        None,
        help="replay: the goal is the recorded robot position this many s after the window start (default: window / 2)",
    ),
    bounds: str = typer.Option(
        "", help="replay: walls X_MIN,Y_MIN,X_MAX,Y_MAX in the dataset's world frame (default: open space)"
    ),
    exclude_id: list[int] = typer.Option([], help="replay: track id not replayed (repeatable)"),
    batch: int = typer.Option(32, min=1, help="replay: windows stepped together"),
    seed: int = typer.Option(0, help="replay: seed of the world streams"),
    json_out: Path | None = typer.Option(None, "--json", help="write everything measured as a JSON object"),
    rrd: Path | None = typer.Option(None, help="replay: record the first window of each batch to a rerun .rrd"),
) -> None:
    """Validate a policy on a real recording: open-loop action statistics and predicted collisions, and
    closed-loop episodes among replayed pedestrians that hand over to a base strategy near the robot."""
    from pedsimkit.eval.validate import (
        MODES,
        OpenLoopConfig,
        ReplayConfig,
        open_loop_table,
        replay_table,
    )
    from pedsimkit.eval.validate import validate as run_validation

    if mode not in MODES:
        raise ConfigError(f"--mode: expected one of {', '.join(MODES)}, got {mode!r}")
    if json_out is not None and json_out.exists() and json_out.is_dir():
        raise ConfigError(f"--json: {json_out} is a directory")
    open_cfg = OpenLoopConfig(horizon=horizon)
    replay_cfg = ReplayConfig(
        window=window,
        stride=stride,
        goal_horizon=goal_horizon,
        base=base,
        trigger_radius=trigger_radius,
        bounds=_bounds(bounds),
        exclude_ids=tuple(exclude_id),
        batch=batch,
        seed=seed,
    )
    if mode != "open-loop":
        from pedsimkit.core.plugins import get_registry

        get_registry().info("behavior", base)  # an unknown base fails here, with the known names
    started = time.perf_counter()
    recorder = None
    if rrd is not None:
        from pedsimkit.viz import RecorderConfig, open_recorder

        recorder = open_recorder(rrd, RecorderConfig(envs=[0]), recording_id=f"validate-{dataset.stem}")
    try:
        result = run_validation(
            policy,
            dataset,
            mode,
            open_cfg,
            replay_cfg,  # type: ignore[arg-type]
            on_step=(lambda env, obs, commands, info: recorder.log_env_step(env, obs, None, info))
            if recorder
            else None,
        )
    finally:
        if recorder is not None:
            recorder.close()
    elapsed = time.perf_counter() - started
    for note in result.notes:
        typer.echo(f"note: {note}")
    if result.open_loop is not None:
        typer.echo(open_loop_table(result))
    if result.replay is not None:
        typer.echo(replay_table(result))
    parts = ", ".join(f"{k.replace('_', ' ')} {v:.1f} s" for k, v in result.wall_time.items())
    typer.echo(f"{result.frames} frames ({result.duration:.1f} s of recording) in {elapsed:.1f} s ({parts})")
    if json_out is not None:
        data = {**result.to_json(), "mode": mode, "wall_time_total_s": round(elapsed, 3)}
        atomic_write_text(json_out, json.dumps(data, indent=2, sort_keys=True, allow_nan=False) + "\n")
        typer.echo(f"wrote {json_out}")


def register(app: typer.Typer) -> None:
    app.command("validate")(validate)
