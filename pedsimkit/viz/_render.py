"""One environment's frame into buffered rows: world layer, robot panels, events."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from pedsimkit.core.state import PedestrianState, WorldState
from pedsimkit.viz._columns import ColumnStore
from pedsimkit.viz._frame import EnvFrame, Event, RobotRows
from pedsimkit.viz._layers import Trails, Z, debug_arrows, xyz
from pedsimkit.viz._panels import map_channels, render_channel
from pedsimkit.viz.colors import EVENT_COLORS, pack_rgba, strategy_color
from pedsimkit.viz.config import RecorderConfig

__all__ = ["EnvTrack", "render_env"]

Direct = list[tuple[str, Any, bool]]  # (entity path, archetype, static): logged at once, not buffered

_SCAN_COLOR = pack_rgba((255, 60, 60))
_HEADING_COLOR = pack_rgba((10, 40, 120))


class EnvTrack:
    """What the recorder remembers about one recorded environment between frames."""

    def __init__(self, env: int, state: WorldState, config: RecorderConfig) -> None:
        self.env = env
        self.root = f"env{env}"
        n, r = state.pedestrians.count, state.robots.count
        self.shape = (n, r)
        self.ped_trails = Trails(n, config.trail_max_points, config.trail_stride, Z["trail"])
        self.robot_trails = Trails(r, config.trail_max_points, config.trail_stride, Z["trail"] + 0.002)
        self.last_step = -1
        self.markers: list[Event] = []
        self.prev_robot_xy = state.robots.position[env].copy()
        self.prev_present = np.zeros(r, bool)
        self.prev_contact = np.zeros((r, 3), bool)
        self.prev_arrived = np.zeros(r, bool)
        self.panels: set[int] = set()
        self.map_entities: tuple[str, ...] = ()
        self.has_policy = False
        self.styled: set[str] = set()  # entities whose static styling (series names, image format) is logged
        self.debug_keys: set[str] = set()
        self.new_scene = False
        self.layout_changed = True  # panels, maps or policy appeared: the recorder re-sends its layout

    def fits(self, state: WorldState) -> bool:
        """Whether the batch still has the slot counts this track was built for."""
        return self.shape == (state.pedestrians.count, state.robots.count)

    def restart(self) -> None:
        """A new scene: trails, markers and contact memory start over."""
        self.ped_trails.restart(np.ones(self.shape[0], bool))
        self.robot_trails.restart(np.ones(self.shape[1], bool))
        self.markers = []
        self.prev_present[:] = False
        self.prev_contact[:] = False
        self.prev_arrived[:] = False
        self.new_scene = True


def render_env(store: ColumnStore, frame: int, track: EnvTrack, f: EnvFrame, cfg: RecorderConfig) -> Direct:
    """Buffer this frame's rows of environment ``f.env``; return the logs that must go out directly."""
    direct: Direct = []
    new_scene = track.new_scene
    track.new_scene = False
    _world_layer(store, frame, track, f, cfg, direct)
    if f.robots is not None:
        _robot_panels(store, frame, track, f.robots, f.state, f.env, direct)
        if rows_have_maps(f.robots):
            _maps(store, frame, track, f.robots, direct)
    for event in f.events:
        direct.append((f"{track.root}/events", rr.TextLog(event.text, level=event.level), False))
    # Markers belong to the scene they happened in; an event that ended the previous scene is only text.
    if new_scene or f.events:
        if not new_scene:
            track.markers.extend(f.events)
        _markers(store, frame, track)
    r = f.state.robots
    track.prev_robot_xy = r.position[f.env].copy()
    track.prev_present = r.present[f.env].copy()
    track.last_step = int(f.state.step_count[f.env])
    return direct


def _once(track: EnvTrack, direct: Direct, path: str, make: Callable[[], Any]) -> None:
    """Log ``make()`` statically at ``path`` the first time: components that never change.

    rerun joins components by entity, and a component with one value applies to every instance
    (clamp-to-edge), so constant radii, lengths and colours are sent once instead of every frame.
    """
    if path not in track.styled:
        track.styled.add(path)
        direct.append((path, make(), True))


def _world_layer(
    store: ColumnStore, frame: int, track: EnvTrack, f: EnvFrame, cfg: RecorderConfig, direct: Direct
) -> None:
    st, e, base = f.state, f.env, f"{track.root}/world"
    p, r = st.pedestrians, st.robots
    if not track.styled:
        _declare(store, track, direct, base, cfg)
    ped = np.nonzero(p.valid[e])[0]
    cls = f.class_ids[p.strategy[e, ped]]
    rgba = f.class_rgba[cls]
    position = p.position[e, ped]
    # Pedestrian discs, translucent so their legs show; class ids carry the strategy's label.
    store.instances(
        f"{base}/pedestrians",
        rr.Cylinders3D,
        frame,
        centers=position,
        radii=p.radius[e, ped],
        colors=(rgba & 0xFFFFFF00) | 110,
        class_ids=cls,
    )
    if cfg.legs:
        # The walking state now; the leg positions follow at flush time for all frames at once.
        store.instances(
            f"{base}/pedestrians/legs",
            rr.Cylinders3D,
            frame,
            position=position,
            velocity=p.velocity[e, ped],
            goal=p.goal[e, ped],
            gait_phase=p.gait_phase[e, ped],
            colors=rgba,
        )
    rob = np.nonzero(r.present[e])[0]
    robot_xy = r.position[e, rob]
    radius = r.radius[e, rob]
    store.instances(f"{base}/robots", rr.Cylinders3D, frame, centers=robot_xy, radii=radius)
    # Heading arrows (2 radii long) and goal arrows (0.4 m along the goal heading), one array op each.
    angles = np.concatenate([r.heading[e, rob], r.goal_heading[e, rob]])
    unit = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    k = len(rob)
    store.instances(
        f"{base}/robots/heading", rr.Arrows3D, frame, origins=robot_xy, vectors=2.0 * radius[:, None] * unit[:k]
    )
    store.instances(
        f"{base}/goals",
        rr.Arrows3D,
        frame,
        origins=r.goal[e, rob],
        vectors=0.4 * unit[k:],
        labels=np.array([f"goal {s}" for s in rob], dtype=object),
    )
    if cfg.trails:
        _trails(store, frame, track, f, base, f.class_ids[np.maximum(p.strategy[e], 0)], direct)
    if cfg.scans:
        for name, (points, returned) in f.scans.items():
            path = f"{base}/scans/{name}"
            if path not in track.styled:
                _once(track, direct, path, lambda: rr.Points3D.from_fields(radii=[0.03], colors=[_SCAN_COLOR]))
                store.lift(path, positions=Z["scan"])
            store.instances(path, rr.Points3D, frame, positions=points[returned])
    if cfg.debug:
        _debug(store, frame, track, f, cfg, base, direct)


def _declare(store: ColumnStore, track: EnvTrack, direct: Direct, base: str, cfg: RecorderConfig) -> None:
    """Once per environment: the static components and drawing heights of the world entities.

    rerun joins components by entity, and a component with one value applies to every instance
    (clamp-to-edge), so constant radii, lengths and colours are sent once, not every frame.
    """
    statics = {
        f"{base}/pedestrians": rr.Cylinders3D.from_fields(lengths=[Z["pedestrian"]]),
        f"{base}/pedestrians/legs": rr.Cylinders3D.from_fields(lengths=[Z["leg"]], radii=[_leg_params().radius]),
        f"{base}/robots": rr.Cylinders3D.from_fields(lengths=[Z["robot"]], class_ids=[0]),
        f"{base}/robots/heading": rr.Arrows3D.from_fields(radii=[0.025], colors=[_HEADING_COLOR]),
        f"{base}/goals": rr.Arrows3D.from_fields(radii=[0.03], class_ids=[0]),
    }
    for path, archetype in statics.items():
        track.styled.add(path)
        direct.append((path, archetype, True))
    store.lift(f"{base}/pedestrians", centers=Z["pedestrian"] / 2)
    store.transform(f"{base}/pedestrians/legs", _legs_at_flush)
    store.lift(f"{base}/pedestrians/legs", centers=Z["leg"] / 2)
    store.lift(f"{base}/robots", centers=Z["robot"] / 2)
    store.lift(f"{base}/robots/heading", origins=Z["robot"] + 0.01, vectors=0.0)
    store.lift(f"{base}/goals", origins=Z["goal"], vectors=0.0)


def _debug(
    store: ColumnStore, frame: int, track: EnvTrack, f: EnvFrame, cfg: RecorderConfig, base: str, direct: Direct
) -> None:
    arrows = debug_arrows(f.behaviors, f.state, f.env, cfg.force_scale)
    for key in track.debug_keys - arrows.keys():  # a strategy gone quiet: clear its arrows
        arrows[key] = (np.zeros((0, 2)), np.zeros((0, 2)))
    for key, (origins, vectors) in arrows.items():
        path = f"{base}/debug/{key}"
        if key not in track.debug_keys:
            track.debug_keys.add(key)
            color = pack_rgba(strategy_color(key))
            direct.append((path, rr.Arrows3D.from_fields(radii=[0.02], colors=[color]), True))
            store.lift(path, origins=Z["arrow"], vectors=0.0)
        store.instances(path, rr.Arrows3D, frame, origins=origins, vectors=vectors)


def _legs_at_flush(
    parts: dict[str, NDArray[Any]], lengths: NDArray[np.int64]
) -> tuple[dict[str, NDArray[Any]], NDArray[np.int64]]:
    """Buffered pedestrian states (P rows) -> leg centres (2 P, 2) with the laser's leg model."""
    # lazily: the sensors pull in numba kernels
    from pedsimkit.sensors import leg_centers  # lazily: the sensors pull in numba kernels

    count = len(parts["position"])
    unused = np.zeros((1, count))
    # All buffered pedestrians as one environment of P slots; leg_centers reads position,
    # velocity, goal and gait_phase (its docstring), the other fields only fill the record.
    walkers = PedestrianState(
        position=parts["position"][None],
        velocity=parts["velocity"][None],
        goal=parts["goal"][None],
        start=parts["position"][None],
        radius=unused,
        max_speed=unused,
        valid=np.ones((1, count), bool),
        strategy=np.zeros((1, count), np.int64),
        goal_mode=np.zeros((1, count), np.int64),
        gait_phase=parts["gait_phase"][None],
    )
    centers = leg_centers(walkers, _leg_params())[0].reshape(-1, 2)  # left, right, left, ...
    return {"centers": centers, "colors": np.repeat(parts["colors"], 2)}, 2 * lengths


@functools.cache
def _leg_params() -> Any:
    """The laser's default leg model (legs are drawn as the stock laser sees them)."""
    # lazily: the sensors pull in numba kernels
    from pedsimkit.sensors import LegParams

    return LegParams()


def _trails(
    store: ColumnStore,
    frame: int,
    track: EnvTrack,
    f: EnvFrame,
    base: str,
    cls_of_slot: NDArray[np.uint16],
    direct: Direct,
) -> None:
    st, e = f.state, f.env
    p, r = st.pedestrians, st.robots
    if f.robots is not None and f.robots.done is not None:
        # A robot whose episode ended was restarted elsewhere (respawn): its trail starts over.
        restarted = np.zeros(r.count, bool)
        restarted[f.robots.slots[f.robots.done]] = True
        track.robot_trails.restart(restarted)
    strips = track.ped_trails.update(p.position[e], p.valid[e], frame)
    path = f"{base}/trails/pedestrians"
    _once(track, direct, path, lambda: rr.LineStrips3D.from_fields(radii=[0.02]))
    if strips is not None:
        pts, lengths, agents = strips
        store.strips(path, rr.LineStrips3D, frame, pts, lengths, class_ids=cls_of_slot[agents])
    strips = track.robot_trails.update(r.position[e], r.present[e], frame)
    path = f"{base}/trails/robots"
    _once(track, direct, path, lambda: rr.LineStrips3D.from_fields(radii=[0.03], class_ids=[0]))
    if strips is not None:
        pts, lengths, _ = strips
        store.strips(path, rr.LineStrips3D, frame, pts, lengths)


def _markers(store: ColumnStore, frame: int, track: EnvTrack) -> None:
    m = track.markers
    store.instances(
        f"{track.root}/world/events",
        rr.Points3D,
        frame,
        positions=xyz(np.array([ev.xy for ev in m], dtype=np.float64).reshape(-1, 2), Z["event"]),
        radii=np.full(len(m), 0.25, np.float32),
        colors=np.array([pack_rgba(EVENT_COLORS.get(ev.kind, (200, 200, 200)), 170) for ev in m], dtype=np.uint32),
        labels=np.array([ev.kind for ev in m], dtype=object),
    )


def _series(track: EnvTrack, direct: Direct, path: str, names: list[str]) -> None:
    if path not in track.styled:
        track.styled.add(path)
        direct.append((path, rr.SeriesLines(names=names), True))


def _robot_panels(
    store: ColumnStore, frame: int, track: EnvTrack, rows: RobotRows, st: WorldState, e: int, direct: Direct
) -> None:
    r = st.robots
    for i, slot in enumerate(rows.slots):  # one entity per robot: a loop over the few recorded robots
        slot = int(slot)
        base = f"{track.root}/robot{slot}"
        if slot not in track.panels:
            track.panels.add(slot)
            track.layout_changed = True
        _series(track, direct, f"{base}/action", ["v (m/s)", "w (rad/s)"])
        store.row(f"{base}/action", rr.Scalars, frame, scalars=np.array([r.linear[e, slot], r.angular[e, slot]]))
        if rows.actions is not None and rows.actions.ndim == 1:
            _series(track, direct, f"{base}/policy/action_index", ["action index"])
            store.row(f"{base}/policy/action_index", rr.Scalars, frame, scalars=np.array([float(rows.actions[i])]))
        if rows.rewards is not None:
            store.row(f"{base}/reward", rr.Scalars, frame, scalars=np.array([rows.rewards[i]]))
        if rows.reward_terms:
            _series(track, direct, f"{base}/reward_terms", list(rows.reward_terms))
            store.row(
                f"{base}/reward_terms",
                rr.Scalars,
                frame,
                scalars=np.array([float(v[i]) for v in rows.reward_terms.values()]),
            )
        for key, value in rows.policy.items():
            v = np.asarray(value[i], dtype=np.float64)
            if key == "action_probs":
                if not track.has_policy:
                    track.has_policy = track.layout_changed = True
                store.bar(f"{base}/policy/action_probs", frame, v.astype(np.float32).reshape(-1))
            elif v.size == 1:
                store.row(f"{base}/policy/{key}", rr.Scalars, frame, scalars=v.reshape(1))


def rows_have_maps(rows: RobotRows) -> bool:
    """Whether there are observations to draw (and robots to draw them for)."""
    return bool(rows.observations) and len(rows.slots) > 0


def _maps(store: ColumnStore, frame: int, track: EnvTrack, rows: RobotRows, direct: Direct) -> None:
    """Every map channel of every robot as an image; one colour conversion per channel for all robots."""
    entities = []
    bases = [f"{track.root}/robot{int(slot)}" for slot in rows.slots]
    for key, batch in rows.observations.items():
        low, high = rows.specs.get(key, (0.0, 1.0))
        styles = map_channels(key, tuple(batch.shape[1:]), low, high)
        if styles is None:
            continue
        maps = np.asarray(batch, dtype=np.float32).reshape(len(bases), len(styles), *batch.shape[-2:])
        for c, style in enumerate(styles):
            suffix = key if len(styles) == 1 else f"{key}/{style.name}"
            images = render_channel(maps[:, c], style)  # (k, H, W) grey or (k, H, W, 3) RGB
            for base, image in zip(bases, images, strict=True):
                path = f"{base}/{suffix}"
                if path not in track.styled:
                    track.styled.add(path)
                    h, w = image.shape[:2]
                    model: Literal["L", "RGB"] = "L" if image.ndim == 2 else "RGB"
                    fmt = rr.components.ImageFormat(width=w, height=h, color_model=model, channel_datatype="U8")
                    direct.append((path, rr.Image.from_fields(format=fmt), True))
                store.row(path, rr.Image, frame, buffer=image.reshape(-1))
            entities.append(suffix)
    if entities and not track.map_entities:
        track.map_entities = tuple(entities)
        track.layout_changed = True
