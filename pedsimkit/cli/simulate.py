"""``pedsimkit simulate``: run one scene (generated or from a file) and write its trajectories."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import typer

from pedsimkit.cli.common import atomic_write_text, parse_behavior_choice
from pedsimkit.core.plugins import get_registry
from pedsimkit.core.scenario_file import load_scenario_file
from pedsimkit.core.scenarios import make_scene
from pedsimkit.core.scene import Scene
from pedsimkit.core.world import World, WorldConfig
from pedsimkit.errors import ConfigError

__all__ = ["register", "run_simulation"]

CSV_HEADER = "step,time,id,kind,x,y,vx,vy"


def run_simulation(
    scene: Scene, steps: int, dt: float, seed: int, policy_name: str = "straight"
) -> tuple[np.ndarray, dict[str, Any], World]:
    """Step one scene; robots follow ``policy_name`` and are parked once they arrive.

    Returns:
        (rows (steps + 1, N + R, 4) float64 of x, y, vx, vy per agent — pedestrians then robots,
        summary dict, the world at the end).
    """
    world = World([scene], WorldConfig(dt=dt), seed=seed)
    policy = get_registry().policy(policy_name)
    st = world.state
    n, r = len(scene.pedestrians), len(scene.robots)
    rows = np.zeros((steps + 1, n + r, 4))

    def record(t: int) -> None:
        rows[t, :n, :2] = st.pedestrians.position[0, :n]
        rows[t, :n, 2:] = st.pedestrians.velocity[0, :n]
        rows[t, n:, :2] = st.robots.position[0, :r]
        rows[t, n:, 2:] = st.robots.velocity[0, :r]

    record(0)
    previous = {"pedestrian": np.zeros(r, bool), "robot": np.zeros(r, bool), "obstacle": np.zeros(r, bool)}
    collisions = dict.fromkeys(previous, 0)
    arrived = np.zeros(r, bool)
    pedestrian_arrivals = 0
    pedestrian_overlap_steps = 0
    for t in range(1, steps + 1):
        commands = policy.act({}, st) if r else None
        events = world.step(commands)
        record(t)
        for kind, now in (
            ("pedestrian", events.robot_pedestrian[0, :r]),
            ("robot", events.robot_robot[0, :r]),
            ("obstacle", events.robot_obstacle[0, :r]),
        ):
            # Count each contact once, when it starts.
            collisions[kind] += int(np.sum(now & ~previous[kind]))
            previous[kind] = now.copy()
        new_arrivals = events.robot_arrived[0, :r] & ~arrived
        arrived |= new_arrivals
        if new_arrivals.any():
            mask = np.zeros_like(st.robots.valid)
            mask[0, :r] = new_arrivals
            world.park_robots(mask)
        pedestrian_arrivals += int(events.pedestrian_arrived[0].sum())
        pedestrian_overlap_steps += int(events.pedestrian_collisions[0])
    ped_speed = np.linalg.norm(rows[1:, :n, 2:], axis=-1)
    robot_speed = np.linalg.norm(rows[1:, n:, 2:], axis=-1)
    summary = {
        "steps": steps,
        "time_s": round(steps * dt, 6),
        "robots": r,
        "robots_arrived": int(arrived.sum()),
        "pedestrians": n,
        "pedestrian_goal_arrivals": pedestrian_arrivals,
        "collisions_robot_pedestrian": collisions["pedestrian"],
        "collisions_robot_robot": collisions["robot"],
        "collisions_robot_obstacle": collisions["obstacle"],
        "pedestrian_overlap_pair_steps": pedestrian_overlap_steps,
        "mean_pedestrian_speed": float(ped_speed.mean()) if n else 0.0,
        "mean_robot_speed": float(robot_speed.mean()) if r else 0.0,
    }
    return rows, summary, world


def trajectories_csv(rows: np.ndarray, dt: float, num_pedestrians: int) -> str:
    """Format ``rows`` (T, A, 4) as the documented CSV (header ``step,time,id,kind,x,y,vx,vy``)."""
    steps, agents, _ = rows.shape
    kinds = ["pedestrian"] * num_pedestrians + ["robot"] * (agents - num_pedestrians)
    lines = [CSV_HEADER]
    for t in range(steps):
        time = f"{t * dt:.6g}"
        for a in range(agents):
            x, y, vx, vy = rows[t, a]
            lines.append(f"{t},{time},{a},{kinds[a]},{x:.6f},{y:.6f},{vx:.6f},{vy:.6f}")
    return "\n".join(lines) + "\n"


def simulate(
    scenario_file: Path | None = typer.Argument(None, help="a scenario file (.yaml); or use --scenario"),
    scenario: str = typer.Option("", help="a generated scenario: random, circular, robots-circular, corridor, empty"),
    behavior: str = typer.Option("", help="strategy name or mixture 'orca:0.5,sfm:0.5' (file: overrides every pedestrian)"),
    steps: int = typer.Option(200, min=1, help="number of steps"),
    seed: int = typer.Option(0, help="random seed (same seed, same run)"),
    dt: float = typer.Option(0.0, help="time step in s (default: the file's dt, else 0.1)"),
    out: Path | None = typer.Option(None, help="write trajectories as CSV (step,time,id,kind,x,y,vx,vy)"),
    policy: str = typer.Option("straight", help="robot policy plug-in"),
) -> None:
    """Simulate one scene and print a summary (arrivals, collisions by type, mean speed)."""
    if (scenario_file is None) == (not scenario):
        raise ConfigError("give either a scenario file or --scenario NAME (not both)")
    choice = parse_behavior_choice(behavior) if behavior else None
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
    if step_dt <= 0:
        raise ConfigError(f"--dt: must be positive, got {dt}")
    rows, summary, _ = run_simulation(scene, steps, step_dt, seed, policy)
    if out is not None:
        atomic_write_text(out, trajectories_csv(rows, step_dt, len(scene.pedestrians)))
    width = max(len(k) for k in summary)
    for key, value in summary.items():
        shown = f"{value:.3f}" if isinstance(value, float) else str(value)
        typer.echo(f"{key:<{width}}  {shown}")
    if out is not None:
        typer.echo(f"wrote {out}")


def register(app: typer.Typer) -> None:
    app.command("simulate")(simulate)
