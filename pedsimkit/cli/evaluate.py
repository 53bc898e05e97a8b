"""``pedsimkit evaluate``: a policy on one scenario, the paper's metrics and more."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import time
from pathlib import Path

import typer

from pedsimkit._atomic import atomic_write_text
from pedsimkit.cli.common import fields_as_flags, run_recording
from pedsimkit.core.behavior_choice import parse_behavior_option
from pedsimkit.errors import ConfigError

__all__ = ["register"]


def evaluate(
    policy: str = typer.Argument(
        ...,
        help="a checkpoint / policy file (.pt), or a policy plug-in: orca, 'lookahead-unicycle(switch_time=1.0)'",
    ),
    scenario: str = typer.Option(
        "random-orca", help="evaluation scenario (random-orca, circular-sfm, ...) or a generated one"
    ),
    behavior: str = typer.Option(
        "",
        help="pedestrian strategy, mixture 'orca:0.5,sfm:0.5' or with parameters 'sfm(social_factor=3):0.5,orca:0.5' "
        "(overrides the scenario's; docs/plugins.md)",
    ),
    episodes: int = typer.Option(500, help="robot episodes (the paper: 500)"),
    seed: int = typer.Option(0, help="base seed of the fixed scene list"),
    batch: int = typer.Option(64, min=1, help="environments stepped together"),
    json_out: Path | None = typer.Option(None, "--json", help="write the summary as a JSON object"),
    jsonl: Path | None = typer.Option(None, help="write one JSON line per episode"),
    rrd: Path | None = typer.Option(None, help="record environment 0 (all its scenes) to a rerun .rrd file"),
    png: Path | None = typer.Option(None, help="picture of the first scene's trajectories (like the paper's Fig. 4)"),
) -> None:
    """Evaluate a policy: success, extra time, angular-velocity change, collisions by type, ... with 95 % CIs."""
    # torch and rerun load only for the command that needs them (`pedsimkit --help` stays fast).
    from pedsimkit.eval import evaluate as run_evaluation
    from pedsimkit.eval import resolve_policy, resolve_scenario, summarize
    from pedsimkit.eval.report import summary_table, write_jsonl

    if episodes < 1:
        raise ConfigError(f"--episodes: must be >= 1, got {episodes}")
    option = parse_behavior_option(behavior) if behavior else None
    with fields_as_flags({"scenario": "--scenario"}):
        chosen = resolve_scenario(scenario, option.choice if option is not None else None)
    if option is not None:
        chosen = dataclasses.replace(chosen, behavior_params=option.params)
    agent = resolve_policy(policy)
    # Environment 0 (all its scenes) is recorded (RecorderConfig's default); the picture shows its first scene.
    visuals = run_recording(rrd, png, policy=agent)
    started = time.perf_counter()
    with visuals or contextlib.nullcontext():
        records = run_evaluation(
            agent,
            chosen,
            episodes=episodes,
            seed=seed,
            batch=batch,
            policy_label=policy,
            on_step=visuals.on_env_step if visuals is not None else None,
        )
        elapsed = time.perf_counter() - started
        written = visuals.finish() if visuals is not None else []
    summary = summarize(records)
    typer.echo(summary_table(summary, f"{policy} on {chosen.name} ({episodes} episodes, seed {seed}, {elapsed:.1f} s)"))
    if json_out is not None:
        data = {
            "policy": policy,
            "scenario": chosen.name,
            "seed": seed,
            "wall_time_s": round(elapsed, 3),
            **summary.to_json(),
        }
        atomic_write_text(json_out, json.dumps(data, indent=2, sort_keys=True) + "\n")
        typer.echo(f"wrote {json_out}")
    if jsonl is not None:
        write_jsonl(records, jsonl)
        typer.echo(f"wrote {jsonl}")
    for path in written:
        typer.echo(f"wrote {path}")


def register(app: typer.Typer) -> None:
    app.command("evaluate")(evaluate)
