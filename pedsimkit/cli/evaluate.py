"""``pedsimkit evaluate``: a policy on one scenario, the paper's metrics and more."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer

from pedsimkit._atomic import atomic_write_text, staged_path
from pedsimkit.cli.common import parse_behavior_choice
from pedsimkit.errors import ConfigError

__all__ = ["register"]


def evaluate(
    policy: str = typer.Argument(..., help="a checkpoint / policy file (.pt), or a policy plug-in name such as orca"),
    scenario: str = typer.Option(
        "random-orca", help="evaluation scenario (random-orca, circular-sfm, ...) or a generated one"
    ),
    behavior: str = typer.Option(
        "", help="pedestrian strategy or mixture 'orca:0.5,sfm:0.5' (overrides the scenario's)"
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
    from pedsimkit.eval import evaluate as run_evaluation
    from pedsimkit.eval import resolve_policy, resolve_scenario, summarize
    from pedsimkit.eval.report import summary_table, write_jsonl

    if episodes < 1:
        raise ConfigError(f"--episodes: must be >= 1, got {episodes}")
    chosen = resolve_scenario(scenario, parse_behavior_choice(behavior) if behavior else None)
    agent = resolve_policy(policy)
    hooks = _Recording(agent, rrd, png)
    started = time.perf_counter()
    records = run_evaluation(
        agent,
        chosen,
        episodes=episodes,
        seed=seed,
        batch=batch,
        policy_label=policy,
        on_step=hooks.on_step if hooks.active else None,
    )
    elapsed = time.perf_counter() - started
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
    for line in hooks.finish():
        typer.echo(line)


class _Recording:
    """Optional outputs of ``evaluate``: a rerun recording of environment 0 and a PNG of its first scene."""

    def __init__(self, policy: object, rrd: Path | None, png: Path | None) -> None:
        self.policy, self.rrd, self.png = policy, rrd, png
        self.active = rrd is not None or png is not None
        self.recorder: object | None = None
        self.trace: object | None = None
        self.first_scene: object | None = None

    def on_step(self, env, observation, commands, info) -> None:  # type: ignore[no-untyped-def]
        if self.rrd is not None:
            from pedsimkit.viz import RecorderConfig, open_recorder

            if self.recorder is None:
                # A temporary sibling, moved into place only when the whole command succeeded.
                self.recorder = open_recorder(staged_path(self.rrd), RecorderConfig(envs=[0]))
            policy_info = None
            loaded = getattr(self.policy, "loaded", None)
            if loaded is not None and observation:
                details = loaded.details(observation)
                policy_info = {("action_probs" if k == "probabilities" else k): v for k, v in details.items()}
            self.recorder.log_env_step(env, observation, None, info, policy_info=policy_info)  # type: ignore[attr-defined]
        if self.png is not None:
            from pedsimkit.viz import EpisodeTrace

            scene = env.world.scenes[0]
            if self.trace is None:
                self.trace, self.first_scene = EpisodeTrace(env.world.state, 0), scene
            if scene is self.first_scene and env.world.state.robots.present[0].any():
                self.trace.add(env.world.state)  # type: ignore[attr-defined]

    def finish(self) -> list[str]:
        lines = []
        if self.recorder is not None:
            self.recorder.close()  # type: ignore[attr-defined]
            lines.append(f"wrote {self.rrd}")
        if self.png is not None and self.trace is not None:
            from pedsimkit.viz import save_trajectory_png

            save_trajectory_png(self.trace, staged_path(self.png))  # type: ignore[arg-type]
            lines.append(f"wrote {self.png}")
        return lines


def register(app: typer.Typer) -> None:
    app.command("evaluate")(evaluate)
