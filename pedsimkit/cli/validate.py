"""``pedsimkit validate``: a policy on a real recording, open loop and in replay (docs/validation.md)."""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import typer

from pedsimkit._atomic import _UMASK, atomic_write_text
from pedsimkit.cli.bags import check_output
from pedsimkit.cli.common import fields_as_flags
from pedsimkit.core.plugins import get_registry
from pedsimkit.errors import ConfigError

__all__ = ["register"]

_REPLAY_FLAGS = {
    "reactive": "--reactive",
    "window": "--window",
    "stride": "--stride",
    "goal_horizon": "--goal-horizon",
    "batch": "--batch",
}
"""ReplayConfig / parse_reactive fields -> the options of ``validate`` that set them."""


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


class _Relabelled:
    """The env as the recorder sees it, with the base strategy's name for pedestrians it took over,
    so that the recording's collision events name who drove the pedestrian, as the table does."""

    def __init__(self, env: Any, base: str) -> None:
        self._env = env
        self.strategy_names = [*env.strategy_names, base]

    def __getattr__(self, name: str) -> Any:
        return getattr(self._env, name)


def _relabel(env: Any, info: Any, base: str) -> tuple[Any, Any]:
    replay = env.world.behaviors.get("replay")
    if replay is None or info is None or not info.collision_pedestrian.any():
        return env, info
    handed = replay.handed_over  # (E, P): taken over by the base strategy
    ped = info.collided_pedestrian
    if handed.shape[1] == 0:
        return env, info
    taken = (ped >= 0) & handed[np.asarray(env.agent_env), np.clip(ped, 0, handed.shape[1] - 1)]
    strategy = np.where(taken, len(env.strategy_names), info.collided_strategy)
    return _Relabelled(env, base), dataclasses.replace(info, collided_strategy=strategy)


class _Recording:
    """The ``--rrd`` of a validation, written to a temporary sibling and moved into place on success."""

    def __init__(self, path: Path, dataset: Path) -> None:
        # rerun loads only when --rrd asks for a recording
        from pedsimkit.viz import RecorderConfig, open_recorder

        fd, name = tempfile.mkstemp(
            prefix=f".{path.name}.", suffix=".tmp", dir=path.parent if str(path.parent) else "."
        )
        os.close(fd)
        self.path, self.tmp = path, Path(name)
        self.recorder: Any = open_recorder(
            self.tmp, RecorderConfig(envs=[0], legs=False), recording_id=f"validate-{dataset.stem}"
        )
        self.base = ""

    def open_loop(self, dataset: Path) -> None:
        # rerun loads only when --rrd asks for a recording
        from pedsimkit.io import load_dataset
        from pedsimkit.viz.dataset import log_dataset

        self.recorder.config = self.recorder.config.model_copy(update={"envs": [0]})
        self.recorder.begin_episode("open loop: the recorded frames, laser returns in the world frame")
        log_dataset(self.recorder, load_dataset(dataset), scene="open loop (recorded frames)")

    def on_batch(self, env: Any, windows: list[Any], mode: Any) -> None:
        self.base = mode.base if mode.reactive else ""
        self.recorder.config = self.recorder.config.model_copy(update={"envs": list(range(len(windows)))})
        first, last = windows[0].index, windows[-1].index
        self.recorder.begin_episode(f"{mode.name} replay: windows {first}-{last}, one environment each")

    def on_step(self, env: Any, obs: Any, commands: Any, info: Any) -> None:
        shown_env, shown_info = _relabel(env, info, self.base) if self.base else (env, info)
        self.recorder.log_env_step(shown_env, obs, None, shown_info)

    def finish(self, ok: bool) -> None:
        try:
            self.recorder.close()
        finally:
            if ok:
                os.chmod(self.tmp, 0o666 & ~_UMASK)
                os.replace(self.tmp, self.path)
            else:
                self.tmp.unlink(missing_ok=True)


def validate(
    policy: str = typer.Argument(..., help="a checkpoint / policy file (.pt), or a policy plug-in (orca, straight)"),
    dataset: Path = typer.Argument(..., help="replay dataset (.npz from pedsimkit import-bag)"),
    mode: str = typer.Option("both", help="open-loop, replay or both (open loop needs a trained policy)"),
    horizon: float = typer.Option(1.5, help="open loop: seconds each (v, w) is rolled forward"),
    collision_margin: float = typer.Option(
        0.05, help="open loop: a laser clearance below this many m is a collision (laser noise, rollout sampling)"
    ),
    reactive: list[str] = typer.Option(
        ["orca:2.0"],
        help="replay: a reactive mode STRATEGY:DIST run beside the non-reactive one (repeatable; 'none': only "
        "non-reactive)",
    ),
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
    references: bool = typer.Option(True, help="replay: also run the straight robot in every mode"),
    batch: int = typer.Option(32, min=1, help="replay: windows stepped together"),
    seed: int = typer.Option(0, help="replay: seed of the world streams"),
    json_out: Path | None = typer.Option(None, "--json", help="write everything measured as a JSON object"),
    jsonl: Path | None = typer.Option(None, help="write one JSON line per replay window and run"),
    rrd: Path | None = typer.Option(
        None, help="rerun recording: the recorded frames with their laser (open loop), then every replay window"
    ),
) -> None:
    """Validate a policy on a real recording: open-loop actions, predicted collisions and laser clearance,
    and replay episodes among the recorded pedestrians, non-reactive and reactive, beside the straight and
    recorded robots."""
    # torch and the evaluator load only for this command (`pedsimkit --help` stays fast)
    from pedsimkit.eval.validate import (
        MODES,
        OpenLoopConfig,
        ReplayConfig,
        open_loop_table,
        parse_reactive,
        replay_table,
        window_rows,
    )
    from pedsimkit.eval.validate import validate as run_validation

    if mode not in MODES:
        raise ConfigError(f"--mode: expected one of {', '.join(MODES)}, got {mode!r}")
    outputs = [(json_out, "--json"), (jsonl, "--jsonl"), (rrd, "--rrd")]
    for path, flag in outputs:  # every output checked before any work
        check_output(path, flag)
    named = [p.resolve() for p, _ in outputs if p is not None]
    if len(set(named)) != len(named) or dataset.resolve() in named:
        raise ConfigError("--json, --jsonl and --rrd must be different files, none of them the dataset")
    if not (np.isfinite(collision_margin) and collision_margin >= 0):
        raise ConfigError(f"--collision-margin: must be >= 0 m, got {collision_margin!r}")
    open_cfg = OpenLoopConfig(horizon=horizon, collision_margin=collision_margin)
    with fields_as_flags(_REPLAY_FLAGS):
        modes = [] if [r.strip().lower() for r in reactive] == ["none"] else [parse_reactive(r) for r in reactive]
        replay_cfg = ReplayConfig(
            window=window,
            stride=stride,
            goal_horizon=goal_horizon,
            bounds=_bounds(bounds),
            exclude_ids=tuple(exclude_id),
            batch=batch,
            seed=seed,
        )
    if mode != "open-loop":
        for m in modes:
            get_registry().info("behavior", m.base)  # an unknown strategy fails here, with the known names
    started = time.perf_counter()
    recording = _Recording(rrd, dataset) if rrd is not None else None
    ok = False
    try:
        result = run_validation(
            policy,
            dataset,
            mode,  # type: ignore[arg-type]  # a str, checked against MODES above
            open_cfg,
            replay_cfg,
            on_step=recording.on_step if recording else None,
            reactive=modes,
            references=references,
            on_batch=recording.on_batch if recording else None,
        )
        if recording is not None and result.open_loop is not None:
            recording.open_loop(dataset)
        ok = True
    finally:
        if recording is not None:
            recording.finish(ok)
    elapsed = time.perf_counter() - started
    for note in result.notes:
        typer.echo(f"note: {note}")
    if result.open_loop is not None:
        typer.echo(open_loop_table(result))
    if result.runs:
        typer.echo(replay_table(result))
    parts = ", ".join(f"{k.replace('_', ' ')} {v:.1f} s" for k, v in result.wall_time.items())
    typer.echo(f"{result.frames} frames ({result.duration:.1f} s of recording) in {elapsed:.1f} s ({parts})")
    if json_out is not None:
        data = {**result.to_json(), "mode": mode, "wall_time_total_s": round(elapsed, 3)}
        atomic_write_text(json_out, json.dumps(data, indent=2, sort_keys=True, allow_nan=False) + "\n")
        typer.echo(f"wrote {json_out}")
    if jsonl is not None:
        lines = [json.dumps(row, sort_keys=True, allow_nan=False) for row in window_rows(result)]
        atomic_write_text(jsonl, "".join(line + "\n" for line in lines))
        typer.echo(f"wrote {jsonl} ({len(lines)} rows: one per window and run)")
    if rrd is not None:
        typer.echo(f"wrote {rrd}")


def register(app: typer.Typer) -> None:
    app.command("validate")(validate)
