"""The inputs of one recorded frame of one environment, and the metric events it carries."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.behavior import Behavior
from pedsimkit.core.state import WorldState
from pedsimkit.core.world import StepEvents

if TYPE_CHECKING:
    from pedsimkit.viz._render import EnvTrack

__all__ = ["EnvFrame", "Event", "RobotRows", "env_events_from_info", "world_events"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Event:
    """A metric event of one robot, shown as a text entry and a marker.

    Attributes:
        robot: the robot slot.
        kind: ``"collision"``, ``"arrival"`` or ``"timeout"`` (picks the marker colour).
        text: the log line.
        level: rerun text-log level (``"INFO"``, ``"WARN"``).
        xy: (2,) m, world frame, where it happened.
    """

    robot: int
    kind: str
    text: str
    level: str
    xy: FloatArray


@dataclass
class RobotRows:
    """Per-robot extras of one environment's frame; every array has one row per entry of ``slots``.

    Attributes:
        slots: (k,) robot slots that get panels.
        observations: {key: (k, *shape)} sensor outputs; maps among them become images.
        specs: {key: (low, high)} value range of each observation.
        rewards: (k,) rewards of the step, or None.
        reward_terms: {term: (k,)} reward terms.
        actions: (k,) discrete action indices or (k, 2) continuous actions, or None.
        policy: {"action_probs": (k, K), "value": (k,), <name>: (k,)}.
        done: (k,) bool, robots whose episode ended in this step (they may have respawned), or None.
    """

    slots: NDArray[np.int64]
    observations: Mapping[str, NDArray[Any]] = field(default_factory=dict)
    specs: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    rewards: NDArray[np.float64] | None = None
    reward_terms: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)
    actions: NDArray[Any] | None = None
    policy: Mapping[str, NDArray[Any]] = field(default_factory=dict)
    done: NDArray[np.bool_] | None = None


@dataclass
class EnvFrame:
    """Everything :func:`~pedsimkit.viz._render.render_env` draws for one environment and frame."""

    state: WorldState
    env: int
    class_ids: NDArray[np.uint16]  # (S,) class id of each strategy index of the world
    class_rgba: NDArray[np.uint32]  # packed colour of each class id
    behaviors: Mapping[str, Behavior]
    events: Sequence[Event]
    robots: RobotRows | None
    scans: Mapping[str, tuple[FloatArray, NDArray[np.bool_]]]  # {name: (points (R, B, 2), returned (R, B))}


_KINDS = ("pedestrian", "robot", "obstacle")


def world_events(track: EnvTrack, state: WorldState, env: int, events: StepEvents) -> list[Event]:
    """Events of a bare world step: the start of each contact (as ``simulate`` counts them) and arrivals."""
    r = state.robots
    rp, rr_, ro, arrived = (
        events.robot_pedestrian[env],
        events.robot_robot[env],
        events.robot_obstacle[env],
        events.robot_arrived[env],
    )
    if not (rp.any() or rr_.any() or ro.any() or arrived.any() or track.prev_contact.any() or track.prev_arrived.any()):
        return []  # the common case: nothing touches, nothing arrives
    contact = np.stack([rp, rr_, ro], axis=-1)  # (R, 3)
    prev = track.prev_contact if track.prev_contact.shape == contact.shape else np.zeros_like(contact)
    onset = contact & ~prev
    track.prev_contact = contact.copy()
    prev_arrived = track.prev_arrived if track.prev_arrived.shape == arrived.shape else np.zeros_like(arrived)
    new_arrival = arrived & ~prev_arrived
    track.prev_arrived = arrived.copy()
    out: list[Event] = []
    for slot, k in zip(*np.nonzero(onset), strict=True):
        what = _KINDS[k]
        if what == "pedestrian":
            i = int(events.robot_pedestrian_index[env, slot])
            what = f"pedestrian {i} ({_strategy(state, env, i)})"
        elif what == "obstacle":
            what = "an obstacle"
        else:
            what = "another robot"
        out.append(
            Event(
                int(slot),
                "collision",
                f"robot {slot}: collision with {what}",
                "WARN",
                r.position[env, slot].copy(),
            )
        )
    for slot in np.nonzero(new_arrival)[0]:
        out.append(Event(int(slot), "arrival", f"robot {slot}: arrived", "INFO", r.position[env, slot].copy()))
    return out


def env_events_from_info(
    track: EnvTrack,
    state: WorldState,
    env: int,
    agents: NDArray[np.int64],
    agent_robot: NDArray[np.int64],
    info: Any,
    strategy_names: Sequence[str],
) -> list[Event]:
    """Events of the env's agents from a :class:`~pedsimkit.envs.StepInfo`.

    A finished robot may already have been restarted elsewhere (respawn), so the marker sits where
    the robot was in the previous frame, within one step of the event.
    """
    out: list[Event] = []
    for a in agents[np.asarray(info.done)[agents]]:
        slot = int(agent_robot[a])
        xy = (
            track.prev_robot_xy[slot].copy()
            if slot < len(track.prev_robot_xy)
            else state.robots.position[env, slot].copy()
        )
        ret = f"; return {float(info.episode_return[a]):.2f} in {int(info.episode_length[a])} steps"
        if info.collision_pedestrian[a]:
            s = int(info.collided_strategy[a])
            name = strategy_names[s] if 0 <= s < len(strategy_names) else "?"
            text = f"robot {slot}: collision with pedestrian {int(info.collided_pedestrian[a])} ({name})"
            out.append(Event(slot, "collision", text + ret, "WARN", xy))
        elif info.collision_robot[a] or info.collision_obstacle[a]:
            what = "another robot" if info.collision_robot[a] else "an obstacle"
            out.append(Event(slot, "collision", f"robot {slot}: collision with {what}{ret}", "WARN", xy))
        elif info.arrived[a]:
            out.append(Event(slot, "arrival", f"robot {slot}: arrived{ret}", "INFO", xy))
        elif info.truncated[a]:
            out.append(Event(slot, "timeout", f"robot {slot}: timed out{ret}", "INFO", xy))
    return out


def _strategy(state: WorldState, env: int, ped: int) -> str:
    if ped < 0:
        return "?"
    s = int(state.pedestrians.strategy[env, ped])
    return state.strategy_names[s] if 0 <= s < len(state.strategy_names) else "?"
