"""One scene stepped with world-state robot policies: the library side of ``pedsimkit simulate``.

:func:`run_simulation` returns every agent's trajectory and a summary (arrivals, collisions by type,
mean speeds); :mod:`pedsimkit.io.trajectory_files` writes the trajectory as CSV/NPZ/Parquet and
:class:`pedsimkit.viz.RunRecording` records it for ``pedsimkit view``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.plugins import get_registry
from pedsimkit.core.scene import Scene
from pedsimkit.core.world import StepEvents, World, WorldConfig
from pedsimkit.errors import ConfigError

__all__ = ["run_simulation"]

_CONTACT_KINDS = ("pedestrian", "robot", "obstacle")


def run_simulation(
    scene: Scene,
    steps: int,
    dt: float,
    seed: int,
    policy_name: str = "straight",
    on_step: Callable[[World, StepEvents | None], None] | None = None,
) -> tuple[NDArray[np.float64], dict[str, Any], World]:
    """Step one scene; robots follow ``policy_name`` and are parked once they arrive.

    ``on_step(world, events)`` (a recorder, a trace) sees the world once before the first step
    (``events`` None) and after every step, before arrived robots are parked.

    Returns:
        (rows (steps + 1, N + R, 4) float64 of x, y m and vx, vy m/s per agent, world frame —
        pedestrians then robots; the summary (arrivals, collisions by type, mean speeds); the world at the end).

    Raises:
        ConfigError: ``policy``: the policy reads sensor observations (not the world state).
    """
    policy = get_registry().policy(policy_name)
    if not policy.uses_world_state:
        raise ConfigError(
            f"policy: {policy_name!r} reads sensor observations; a simulation drives robots with world-state "
            "policies (straight, orca); evaluate a trained policy instead (`pedsimkit evaluate`)"
        )
    world = World([scene], WorldConfig(dt=dt, kinematics=policy.kinematics), seed=seed)
    state = world.state
    n, r = len(scene.pedestrians), len(scene.robots)
    rows = np.zeros((steps + 1, n + r, 4))
    _record_rows(rows, 0, world, n, r)
    if on_step is not None:
        on_step(world, None)
    counts = _EventCounts(r)
    for t in range(1, steps + 1):
        commands = policy.act({}, state) if r else None
        events = world.step(commands)
        _record_rows(rows, t, world, n, r)
        if on_step is not None:
            on_step(world, events)
        new_arrivals = counts.add(events)
        if new_arrivals.any():
            mask = np.zeros_like(state.robots.valid)
            mask[0, :r] = new_arrivals
            world.park_robots(mask)
    return rows, _summary(rows, counts, steps, dt, n, r), world


def _record_rows(rows: NDArray[np.float64], t: int, world: World, n: int, r: int) -> None:
    """Row ``t``: positions and velocities of environment 0's pedestrians, then its robots."""
    state = world.state
    rows[t, :n, :2] = state.pedestrians.position[0, :n]
    rows[t, :n, 2:] = state.pedestrians.velocity[0, :n]
    rows[t, n:, :2] = state.robots.position[0, :r]
    rows[t, n:, 2:] = state.robots.velocity[0, :r]


class _EventCounts:
    """Robot contacts by kind (each counted once, when it starts), arrivals and pedestrian overlaps."""

    def __init__(self, robots: int) -> None:
        self.robots = robots
        self.previous = {kind: np.zeros(robots, bool) for kind in _CONTACT_KINDS}
        self.collisions = dict.fromkeys(_CONTACT_KINDS, 0)
        self.arrived = np.zeros(robots, bool)
        self.pedestrian_arrivals = 0
        self.pedestrian_overlap_steps = 0

    def add(self, events: StepEvents) -> NDArray[np.bool_]:
        """Count one step's events; returns the robots (R,) that arrived in this step."""
        r = self.robots
        for kind, now in (
            ("pedestrian", events.robot_pedestrian[0, :r]),
            ("robot", events.robot_robot[0, :r]),
            ("obstacle", events.robot_obstacle[0, :r]),
        ):
            self.collisions[kind] += int(np.sum(now & ~self.previous[kind]))
            self.previous[kind] = now.copy()
        new_arrivals: NDArray[np.bool_] = events.robot_arrived[0, :r] & ~self.arrived
        self.arrived |= new_arrivals
        self.pedestrian_arrivals += int(events.pedestrian_arrived[0].sum())
        self.pedestrian_overlap_steps += int(events.pedestrian_collisions[0])
        return new_arrivals


def _summary(rows: NDArray[np.float64], counts: _EventCounts, steps: int, dt: float, n: int, r: int) -> dict[str, Any]:
    """The summary ``pedsimkit simulate`` prints, in its order (counts, then mean speeds in m/s)."""
    ped_speed = np.linalg.norm(rows[1:, :n, 2:], axis=-1)
    robot_speed = np.linalg.norm(rows[1:, n:, 2:], axis=-1)
    return {
        "steps": steps,
        "time_s": round(steps * dt, 6),
        "robots": r,
        "robots_arrived": int(counts.arrived.sum()),
        "pedestrians": n,
        "pedestrian_goal_arrivals": counts.pedestrian_arrivals,
        "collisions_robot_pedestrian": counts.collisions["pedestrian"],
        "collisions_robot_robot": counts.collisions["robot"],
        "collisions_robot_obstacle": counts.collisions["obstacle"],
        "pedestrian_overlap_pair_steps": counts.pedestrian_overlap_steps,
        "mean_pedestrian_speed": float(ped_speed.mean()) if n else 0.0,
        "mean_robot_speed": float(robot_speed.mean()) if r else 0.0,
    }
