"""``pedsimkit simulate``: run one scene (generated or from a file) and write its trajectories.

Glue only: :func:`pedsimkit.core.simulation.run_simulation` steps the scene,
:func:`pedsimkit.io.trajectory_files.write_trajectories` writes ``--out`` and
:class:`pedsimkit.viz.RunRecording` ``--rrd``/``--png``; the command maps library errors to its flags.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from pedsimkit._limits import check_memory
from pedsimkit.cli.common import fields_as_flags, run_recording
from pedsimkit.core.behavior_choice import parse_behavior_option
from pedsimkit.core.scenario_file import load_scenario_file
from pedsimkit.core.scenarios import make_scene
from pedsimkit.core.simulation import run_simulation
from pedsimkit.errors import ConfigError
from pedsimkit.io.trajectory_files import write_trajectories

__all__ = ["register", "run_simulation"]


def simulate(
    scenario_file: Annotated[Path | None, typer.Argument(help="a scenario file (.yaml); or use --scenario")] = None,
    scenario: Annotated[
        str, typer.Option(help="a generated scenario: random, circular, robots-circular, corridor, empty")
    ] = "",
    behavior: Annotated[
        str,
        typer.Option(
            help="strategy, mixture 'orca:0.5,sfm:0.5' or with parameters 'sfm(social_factor=3):0.5,orca:0.5' "
            "(docs/plugins.md); with a file: one strategy for every pedestrian"
        ),
    ] = "",
    steps: Annotated[int, typer.Option(min=1, help="number of steps")] = 200,
    seed: Annotated[int, typer.Option(help="random seed (same seed, same run)")] = 0,
    dt: Annotated[float, typer.Option(help="time step in s (default: the file's dt, else 0.1)")] = 0.0,
    out: Annotated[
        Path | None,
        typer.Option(help="write trajectories (step,time,id,kind,x,y,vx,vy): .csv, or columnar .npz / .parquet"),
    ] = None,
    policy: Annotated[str, typer.Option(help="robot policy plug-in")] = "straight",
    rrd: Annotated[Path | None, typer.Option(help="record the run for `pedsimkit view` (rerun .rrd)")] = None,
    png: Annotated[Path | None, typer.Option(help="draw the trajectories as a PNG picture")] = None,
) -> None:
    """Simulate one scene and print a summary (arrivals, collisions by type, mean speed)."""
    if (scenario_file is None) == (not scenario):
        raise ConfigError("give either a scenario file or --scenario NAME (not both)")
    option = parse_behavior_option(behavior) if behavior else None
    choice = option.choice if option is not None else None
    if scenario_file is not None:
        scene, file_dt = load_scenario_file(scenario_file)
        if choice is not None:
            if not isinstance(choice, str):
                raise ConfigError("--behavior: a scenario file takes one strategy name, not a mixture")
            for ped in scene.pedestrians:
                ped.behavior = choice
        step_dt = dt or file_dt
    else:
        rng = np.random.default_rng(seed)
        scene = make_scene(scenario, rng, choice or "orca")
        step_dt = dt or 0.1
    if option is not None:  # --behavior's parameters over the file's `behaviors:`, key by key
        scene.behavior_params = option.merged_params(scene.behavior_params)
    if step_dt <= 0:
        raise ConfigError(f"--dt: must be positive, got {dt}")
    # Output paths were checked before any work (cli/_guard.py); the rows are checked before allocating.
    agents = len(scene.pedestrians) + len(scene.robots)
    per_row = 32 + (64 if out is not None else 0) + (32 if png is not None else 0)  # array, output columns, picture
    check_memory("--steps", (steps + 1) * max(agents, 1) * per_row, f"{steps + 1} rows of {agents} agents")
    visuals = run_recording(rrd, png, recording_id=f"simulate-{scene.name}-seed{seed}")
    with visuals or contextlib.nullcontext(), fields_as_flags({"policy": "--policy"}):
        hook = visuals.on_world_step if visuals is not None else None
        rows, summary, _ = run_simulation(scene, steps, step_dt, seed, policy, hook)
    if out is not None:
        write_trajectories(out, rows, step_dt, len(scene.pedestrians))
    width = max(len(k) for k in summary)
    for key, value in summary.items():
        shown = f"{value:.3f}" if isinstance(value, float) else str(value)
        typer.echo(f"{key:<{width}}  {shown}")
    for path in (out, rrd, png):
        if path is not None:
            typer.echo(f"wrote {path}")


def register(app: typer.Typer) -> None:
    app.command("simulate")(simulate)
