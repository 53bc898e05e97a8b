"""``pedsimkit simulate``: run one scene (generated or from a file) and write its trajectories."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from pedsimkit._atomic import staged_path
from pedsimkit._limits import check_memory
from pedsimkit.cli._trajectory_writer import write_trajectories
from pedsimkit.cli.common import parse_behavior_choice
from pedsimkit.core.plugins import get_registry
from pedsimkit.core.scenario_file import load_scenario_file
from pedsimkit.core.scenarios import make_scene
from pedsimkit.core.scene import Scene
from pedsimkit.core.world import StepEvents, World, WorldConfig
from pedsimkit.errors import ConfigError

__all__ = ["register", "run_simulation"]


def run_simulation(
    scene: Scene,
    steps: int,
    dt: float,
    seed: int,
    policy_name: str = "straight",
    on_step: Callable[[World, StepEvents | None], None] | None = None,
) -> tuple[np.ndarray, dict[str, Any], World]:
    """Step one scene; robots follow ``policy_name`` and are parked once they arrive.

    ``on_step(world, events)`` (a recorder, a trace) sees the world once before the first step
    (``events`` None) and after every step, before arrived robots are parked.

    Returns:
        (rows (steps + 1, N + R, 4) float64 of x, y, vx, vy per agent — pedestrians then robots,
        summary dict, the world at the end).
    """
    policy = get_registry().policy(policy_name)
    if not policy.uses_world_state:
        raise ConfigError(
            f"--policy {policy_name!r} reads sensor observations; simulate drives robots with world-state "
            "policies (straight, orca); use `pedsimkit evaluate` for a trained policy"
        )
    world = World([scene], WorldConfig(dt=dt, kinematics=policy.kinematics), seed=seed)
    st = world.state
    n, r = len(scene.pedestrians), len(scene.robots)
    rows = np.zeros((steps + 1, n + r, 4))

    def record(t: int) -> None:
        rows[t, :n, :2] = st.pedestrians.position[0, :n]
        rows[t, :n, 2:] = st.pedestrians.velocity[0, :n]
        rows[t, n:, :2] = st.robots.position[0, :r]
        rows[t, n:, 2:] = st.robots.velocity[0, :r]

    record(0)
    if on_step is not None:
        on_step(world, None)
    previous = {"pedestrian": np.zeros(r, bool), "robot": np.zeros(r, bool), "obstacle": np.zeros(r, bool)}
    collisions = dict.fromkeys(previous, 0)
    arrived = np.zeros(r, bool)
    pedestrian_arrivals = 0
    pedestrian_overlap_steps = 0
    for t in range(1, steps + 1):
        commands = policy.act({}, st) if r else None
        events = world.step(commands)
        record(t)
        if on_step is not None:
            on_step(world, events)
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


def simulate(
    scenario_file: Annotated[Path | None, typer.Argument(help="a scenario file (.yaml); or use --scenario")] = None,
    scenario: Annotated[
        str, typer.Option(help="a generated scenario: random, circular, robots-circular, corridor, empty")
    ] = "",
    behavior: Annotated[
        str,
        typer.Option(help="strategy name or mixture 'orca:0.5,sfm:0.5' (file: overrides every pedestrian)"),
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
    # Output paths were checked before any work (cli/_guard.py); the rows are checked before allocating.
    agents = len(scene.pedestrians) + len(scene.robots)
    per_row = 32 + (64 if out is not None else 0) + (32 if png is not None else 0)  # array, output columns, picture
    check_memory("--steps", (steps + 1) * max(agents, 1) * per_row, f"{steps + 1} rows of {agents} agents")
    with _Visuals(rrd, png, f"simulate-{scene.name}-seed{seed}") as visuals:
        hook = visuals.on_step if visuals.active else None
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


class _Visuals:
    """The optional rerun recording and PNG picture of a run; files appear only if the run completes."""

    def __init__(self, rrd: Path | None, png: Path | None, recording_id: str) -> None:
        self.rrd, self.png, self.recording_id = rrd, png, recording_id
        self.active = rrd is not None or png is not None
        self._tmp: Path | None = None
        self._recorder: Any = None
        self._trace: Any = None

    def __enter__(self) -> _Visuals:
        if self.rrd is not None:
            from pedsimkit.viz import Recorder  # rerun loads only when asked for

            self._tmp = staged_path(self.rrd)  # moved into place when the whole command succeeded
            self._recorder = Recorder(self._tmp, recording_id=self.recording_id)
        return self

    def on_step(self, world: World, events: StepEvents | None) -> None:
        if self._recorder is not None:
            self._recorder.log_world(world, events)
        if self.png is not None:
            if self._trace is None:
                from pedsimkit.viz import EpisodeTrace

                self._trace = EpisodeTrace(world.state)
            else:
                self._trace.add(world.state)

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        if self._recorder is not None:
            self._recorder.close()  # the staged file is moved into place, or removed, with the command's outputs
        if exc_type is None and self._trace is not None and self.png is not None:
            from pedsimkit.viz import save_trajectory_png

            save_trajectory_png(self._trace, staged_path(self.png), title=self.recording_id)


def register(app: typer.Typer) -> None:
    app.command("simulate")(simulate)
