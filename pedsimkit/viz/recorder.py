"""Record simulation episodes to a rerun ``.rrd`` file (or any rerun stream).

A :class:`Recorder` logs chosen environments of a batch, one *frame* per call of
:meth:`Recorder.log_world` (a bare :class:`~pedsimkit.core.world.World`) or
:meth:`Recorder.log_env_step` (a :class:`~pedsimkit.envs.CrowdNavVecEnv` step), on two timelines:
``step`` (the frame number since the recording started) and ``sim_time`` (simulated seconds since
the first frame; neither restarts when a scene does). Training curves go on a third, ``iteration``
(:meth:`Recorder.log_scalars`). Entity paths are listed in docs/visualisation.md.

Frames are buffered and sent in columns every ``flush_every`` frames (see ``_columns``), so a frame
costs tens of microseconds rather than one ``log`` call per entity. :class:`NullRecorder` has the
same methods and does nothing at all: pass it where recording is off.

Example::

    with Recorder("episode.rrd") as rec:
        rec.log_world(world)
        for _ in range(200):
            events = world.step(commands)
            rec.log_world(world, events)
"""

from __future__ import annotations

import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from pedsimkit.core.behavior import Behavior
from pedsimkit.core.sensor import Sensor
from pedsimkit.core.state import WorldState
from pedsimkit.core.world import StepEvents, World
from pedsimkit.errors import ConfigError
from pedsimkit.viz._columns import ColumnStore
from pedsimkit.viz._frame import EnvFrame, Event, RobotRows, env_events_from_info, world_events
from pedsimkit.viz._layers import log_scene
from pedsimkit.viz._render import EnvTrack, render_env
from pedsimkit.viz.blueprint import Layout, default_blueprint
from pedsimkit.viz.colors import ROBOT_COLOR, pack_rgba, strategy_color
from pedsimkit.viz.config import RecorderConfig

__all__ = ["BaseRecorder", "NullRecorder", "Recorder", "open_recorder"]

FloatArray = NDArray[np.float64]
Scan = tuple[FloatArray, NDArray[np.bool_]]


class BaseRecorder:
    """The recording interface; :class:`Recorder` records, :class:`NullRecorder` does nothing.

    Attributes:
        enabled: whether calls do anything.
    """

    enabled: bool = False

    def log_world(
        self,
        world: World,
        events: StepEvents | None = None,
        *,
        observations: Mapping[str, NDArray[Any]] | None = None,
        sensors: Sequence[Sensor] = (),
    ) -> None:
        """Record one frame of a bare world (after ``world.step``, or once before the first step).

        Args:
            world: the world; its behaviours' ``debug_info()`` feeds the debug layer.
            events: the step's events, for collision/arrival entries and markers.
            observations: optional sensor outputs ``{key: (E, R, *shape)}`` (maps become images).
            sensors: optional sensors that produced them (laser returns, value ranges).
        """

    def log_env_step(
        self,
        env: Any,
        obs: Mapping[str, NDArray[Any]] | None = None,
        rewards: NDArray[np.float64] | None = None,
        info: Any = None,
        *,
        actions: NDArray[Any] | None = None,
        policy_info: Mapping[str, NDArray[Any]] | None = None,
    ) -> None:
        """Record one frame of a :class:`~pedsimkit.envs.CrowdNavVecEnv` (after ``reset`` or ``step``).

        Args:
            env: the environment batch.
            obs: the observation ``{key: (A, *shape)}`` returned with this frame.
            rewards: (A,) rewards of the step.
            info: the step's :class:`~pedsimkit.envs.StepInfo` (events, reward terms, returns).
            actions: (A,) discrete indices or (A, 2) continuous actions that were taken.
            policy_info: optional ``{"action_probs": (A, K), "value": (A,), <name>: (A,)}`` from the
                policy; other (A,) entries are plotted as ``policy/<name>``.
        """

    def log_state(
        self,
        state: WorldState,
        *,
        behaviors: Mapping[str, Behavior] | None = None,
        events: Mapping[int, Sequence[Event]] | None = None,
        robot_rows: Mapping[int, RobotRows] | None = None,
        scans: Mapping[int, Mapping[str, Scan]] | None = None,
        scene_names: Sequence[str] | None = None,
    ) -> None:
        """Record one frame from a world state and prepared extras (the path bag import takes).

        Args:
            state: the batch state.
            behaviors: strategies by name, for the debug layer.
            events: per environment, the events of this frame.
            robot_rows: per environment, the per-robot extras (maps, rewards, actions, policy).
            scans: per environment, ``{name: (points (R, B, 2) m world frame, returned (R, B) bool)}``.
            scene_names: one name per environment, for the event log.
        """

    def log_scalars(self, values: Mapping[str, float], *, iteration: int | None = None, prefix: str = "train") -> None:
        """Log scalar curves ``<prefix>/<name>`` on the ``iteration`` timeline (the current one when None)."""

    def log_text(self, text: str, *, level: str = "INFO", entity: str = "log") -> None:
        """A text entry at the current frame (or iteration)."""

    def set_iteration(self, iteration: int | None) -> None:
        """Stamp later frames with ``iteration`` too (an evaluation episode in training); None stops."""

    def begin_episode(self, label: str | None = None) -> None:
        """Start a new scene with the next frame in every recorded env (trails and markers restart)."""

    def flush(self) -> None:
        """Send everything buffered."""

    def close(self) -> None:
        """Flush and finish the file; later calls do nothing."""

    def __enter__(self) -> BaseRecorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


class NullRecorder(BaseRecorder):
    """Recording switched off: every method returns at once and nothing is written."""

    enabled = False


class Recorder(BaseRecorder):
    """Records frames of chosen environments into rerun (see the module docstring).

    Args:
        path: the ``.rrd`` file to write (its directory must exist); or None with ``stream``.
        config: what to record; defaults to :class:`RecorderConfig`.
        stream: a rerun stream with sinks set up by the caller (live viewer, memory, ...).
        application_id: rerun application id of a new file's stream.
        recording_id: rerun recording id; a random UUID when None (fix it for reproducible files).

    Raises:
        ConfigError: neither or both of ``path`` and ``stream``, or the directory does not exist.
    """

    enabled = True

    def __init__(
        self,
        path: str | Path | None = None,
        config: RecorderConfig | None = None,
        *,
        stream: rr.RecordingStream | None = None,
        application_id: str = "pedsimkit",
        recording_id: str | None = None,
    ) -> None:
        if (path is None) == (stream is None):
            raise ConfigError("recorder: give either a file path or a rerun stream")
        self.config = config or RecorderConfig()
        self.path = Path(path) if path is not None else None
        self._owns_stream = stream is None
        if stream is None:
            assert self.path is not None
            if not self.path.parent.is_dir():
                raise ConfigError(f"{self.path}: the directory {self.path.parent} does not exist")
            stream = rr.RecordingStream(application_id, recording_id=recording_id or str(uuid.uuid4()))
            stream.save(self.path)
        self.stream = stream
        # Recordings are indexed by simulated time only: no wall-clock or tick timelines.
        stream.set_log_time_enabled(False)
        stream.set_log_tick_enabled(False)
        self._store = ColumnStore()
        self.frames = 0
        """Frames recorded so far."""
        self._sim_next_ns = 0  # integer nanoseconds: sums of dt stay exact on the timeline
        self._frame_base = 0
        self._frame_sim: list[int] = []
        self._frame_iter: list[int] = []
        self._iteration: int | None = None
        self._tracks: dict[int, EnvTrack] = {}
        self._classes: dict[str, int] = {}
        self._class_rgba = np.array([pack_rgba(ROBOT_COLOR)], dtype=np.uint32)
        self._class_key: tuple[str, ...] | None = None
        self._class_cache = np.zeros(0, np.uint16)
        self._layout: Layout | None = None
        self._layout_key: tuple[Any, ...] | None = None
        self._training = False
        self._force_new_scene = False
        self._closed = False
        stream.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._log_annotation()

    # --- timeline -------------------------------------------------------------------------------

    def _begin_frame(self, dt: float) -> int:
        if self._closed:
            raise ConfigError("recorder: already closed")
        frame = self.frames
        self._frame_sim.append(self._sim_next_ns)
        self._frame_iter.append(-1 if self._iteration is None else self._iteration)
        self._sim_next_ns += round(float(dt) * 1e9)
        self.frames += 1
        return frame

    def _at(self, frame: int) -> None:
        """Point the stream's own clock at ``frame`` for the direct (unbuffered) logs."""
        s = self.stream
        s.reset_time()
        s.set_time("step", sequence=frame)
        s.set_time("sim_time", duration=np.timedelta64(self._frame_sim[frame - self._frame_base], "ns"))
        if self._iteration is not None:
            s.set_time("iteration", sequence=self._iteration)

    def _indexes(self, frames: NDArray[np.int64]) -> list[rr.TimeColumn]:
        idx = frames - self._frame_base
        columns = [
            rr.TimeColumn("step", sequence=frames),
            rr.TimeColumn("sim_time", duration=np.asarray(self._frame_sim, dtype="timedelta64[ns]")[idx]),
        ]
        iterations = np.asarray(self._frame_iter, dtype=np.int64)[idx]
        if np.all(iterations >= 0):
            columns.append(rr.TimeColumn("iteration", sequence=iterations))
        return columns

    def _end_frame(self) -> None:
        pending = self.frames - self._frame_base
        # Every 64 frames, also check the buffered size (summing it costs a little).
        if pending >= self.config.flush_every or (
            pending % 64 == 0 and self._store.nbytes >= self.config.flush_mb * 1e6
        ):
            self.flush()

    # --- strategies -----------------------------------------------------------------------------

    def _log_annotation(self) -> None:
        """Class 0 is the robot, class k >= 1 the k-th strategy seen; static at the root, so everywhere."""
        infos = [(0, "robot", ROBOT_COLOR)] + [(k, name, strategy_color(name)) for name, k in self._classes.items()]
        self.stream.log("/", rr.AnnotationContext(infos), static=True)
        # Each version in a chunk of its own: a later static chunk replaces an earlier one, so the
        # file then holds the same static rows whatever the SDK's 200 ms batching did with them.
        self.stream.flush()

    def _class_ids(self, names: Sequence[str]) -> NDArray[np.uint16]:
        """(S,) class id of each strategy index of a world (registering new names)."""
        key = tuple(names)
        if key == self._class_key:
            return self._class_cache
        new = [n for n in names if n not in self._classes]
        for name in new:
            self._classes[name] = len(self._classes) + 1
        if new:
            self._class_rgba = np.concatenate(
                [self._class_rgba, np.array([pack_rgba(strategy_color(n)) for n in new], dtype=np.uint32)]
            )
            self._log_annotation()
        self._class_key = key
        self._class_cache = np.array([self._classes[n] for n in names], dtype=np.uint16)
        return self._class_cache

    # --- frames ---------------------------------------------------------------------------------

    def _check_envs(self, num_envs: int) -> None:
        bad = [e for e in self.config.envs if not 0 <= e < num_envs]
        if bad:
            raise ConfigError(f"recorder: envs {bad} are not in the batch of {num_envs} environments")

    def log_state(
        self,
        state: WorldState,
        *,
        behaviors: Mapping[str, Behavior] | None = None,
        events: Mapping[int, Sequence[Event]] | None = None,
        robot_rows: Mapping[int, RobotRows] | None = None,
        scans: Mapping[int, Mapping[str, Scan]] | None = None,
        scene_names: Sequence[str] | None = None,
    ) -> None:
        self._check_envs(state.num_envs)
        frame = self._begin_frame(state.dt)
        class_ids = self._class_ids(state.strategy_names)
        cfg = self.config
        for e in cfg.envs:
            track = self._tracks.get(e)
            new_scene = (
                track is None
                or self._force_new_scene
                or int(state.step_count[e]) <= track.last_step
                or not track.fits(state)
            )
            if track is None or not track.fits(state):
                track = self._tracks[e] = EnvTrack(e, state, cfg)
            if new_scene:
                self._at(frame)
                log_scene(self.stream, track.root, state, e)
                name = scene_names[e] if scene_names is not None else "scene"
                self.stream.log(f"{track.root}/events", rr.TextLog(f"scene {name!r} started", level="INFO"))
                track.restart()
            env_frame = EnvFrame(
                state=state,
                env=e,
                class_ids=class_ids,
                class_rgba=self._class_rgba,
                behaviors=behaviors or {},
                events=list((events or {}).get(e, ())),
                robots=(robot_rows or {}).get(e),
                scans=(scans or {}).get(e, {}),
            )
            direct = render_env(self._store, frame, track, env_frame, cfg)
            if direct:
                self._at(frame)
                for path, archetype, static in direct:
                    self.stream.log(path, archetype, static=static)
        self._force_new_scene = False
        self._update_layout(state)
        self._end_frame()

    def log_world(
        self,
        world: World,
        events: StepEvents | None = None,
        *,
        observations: Mapping[str, NDArray[Any]] | None = None,
        sensors: Sequence[Sensor] = (),
    ) -> None:
        state = world.state
        self._check_envs(state.num_envs)
        specs = {s.spec().key: (s.spec().low, s.spec().high) for s in sensors}
        rows: dict[int, RobotRows] = {}
        per_env_events: dict[int, list[Event]] = {}
        for e in self.config.envs:
            slots = np.nonzero(state.robots.valid[e])[0]
            obs = {k: np.asarray(v)[e, slots] for k, v in (observations or {}).items()} if self.config.maps else {}
            rows[e] = RobotRows(slots=slots, observations=obs, specs=specs)
            track = self._tracks.get(e)
            if events is not None and track is not None:
                per_env_events[e] = world_events(track, state, e, events)
        self.log_state(
            state,
            behaviors=world.behaviors,
            events=per_env_events,
            robot_rows=rows,
            scans=_scans(sensors, state, self.config.envs) if self.config.scans else None,
            scene_names=[s.name for s in world.scenes],
        )

    def log_env_step(
        self,
        env: Any,
        obs: Mapping[str, NDArray[Any]] | None = None,
        rewards: NDArray[np.float64] | None = None,
        info: Any = None,
        *,
        actions: NDArray[Any] | None = None,
        policy_info: Mapping[str, NDArray[Any]] | None = None,
    ) -> None:
        world = env.world
        state = world.state
        self._check_envs(state.num_envs)
        specs = {k: (s.low, s.high) for k, s in env.observation_specs.items()}
        rows: dict[int, RobotRows] = {}
        per_env_events: dict[int, list[Event]] = {}
        for e in self.config.envs:
            agents = np.nonzero(env.agent_env == e)[0]
            obs_rows = {k: np.asarray(v)[agents] for k, v in (obs or {}).items()} if self.config.maps else {}
            rows[e] = RobotRows(
                slots=np.asarray(env.agent_robot[agents]),
                observations=obs_rows,
                specs=specs,
                rewards=None if rewards is None else np.asarray(rewards, dtype=np.float64)[agents],
                reward_terms={} if info is None else {k: np.asarray(v)[agents] for k, v in info.reward_terms.items()},
                actions=None if actions is None else np.asarray(actions)[agents],
                policy={} if policy_info is None else {k: np.asarray(v)[agents] for k, v in policy_info.items()},
                done=None if info is None else np.asarray(info.done, dtype=bool)[agents],
            )
            track = self._tracks.get(e)
            if info is not None and track is not None:
                per_env_events[e] = env_events_from_info(
                    track, state, e, agents, env.agent_robot, info, env.strategy_names
                )
        self.log_state(
            state,
            behaviors=world.behaviors,
            events=per_env_events,
            robot_rows=rows,
            scans=_scans(env.sensors, state, self.config.envs) if self.config.scans else None,
            scene_names=[s.name for s in world.scenes],
        )

    # --- layout ---------------------------------------------------------------------------------

    def _update_layout(self, state: WorldState) -> None:
        """Send the default blueprint when what it shows (robots, maps, policy, training) changed."""
        if not self.config.blueprint:
            return
        tracks = [self._tracks[e] for e in self.config.envs]
        if self._layout_key is not None and not any(t.layout_changed for t in tracks):
            return
        for t in tracks:
            t.layout_changed = False
        key = (
            tuple(tuple(sorted(t.panels)) for t in tracks),
            tuple(t.map_entities for t in tracks),
            any(t.has_policy for t in tracks),
            self._training,
        )
        if key == self._layout_key:
            return
        self._layout_key = key
        self._layout = Layout(tuple(t.root for t in tracks), tuple(_scene_bounds(state, t.env) for t in tracks), *key)
        self.stream.send_blueprint(default_blueprint(self._layout))

    # --- scalars, text, control -----------------------------------------------------------------

    def log_scalars(self, values: Mapping[str, float], *, iteration: int | None = None, prefix: str = "train") -> None:
        if self._closed:
            raise ConfigError("recorder: already closed")
        it = self._iteration if iteration is None else iteration
        if it is None:
            raise ConfigError("recorder: log_scalars needs an iteration (argument or set_iteration)")
        s = self.stream
        s.reset_time()
        s.set_time("iteration", sequence=int(it))
        for name, value in values.items():
            s.log(f"{prefix}/{name}", rr.Scalars(float(value)))
        if prefix == "train" and not self._training:
            self._training = True
            if self.config.blueprint:
                layout = self._layout or Layout((), (), ())
                self._layout = Layout(layout.roots, layout.bounds, layout.robots, layout.maps, layout.policy, True)
                if self._layout_key is not None:
                    self._layout_key = (*self._layout_key[:3], True)
                self.stream.send_blueprint(default_blueprint(self._layout))

    def log_text(self, text: str, *, level: str = "INFO", entity: str = "log") -> None:
        if self._closed:
            raise ConfigError("recorder: already closed")
        if self.frames > self._frame_base:
            self._at(self.frames - 1)
        else:
            self.stream.reset_time()
            if self._iteration is not None:
                self.stream.set_time("iteration", sequence=self._iteration)
        self.stream.log(entity, rr.TextLog(text, level=level))

    def set_iteration(self, iteration: int | None) -> None:
        # Frames of one flush share their set of timelines: flush at the boundary.
        self.flush()
        self._iteration = None if iteration is None else int(iteration)

    def begin_episode(self, label: str | None = None) -> None:
        self._force_new_scene = True
        if label:
            self.log_text(label, entity="episodes")

    def flush(self) -> None:
        if self._closed:
            return
        self._store.flush(self.stream, self._indexes)
        # Keep the clock of the last frame: log_text may still stamp it.
        if self.frames > self._frame_base:
            keep = self.frames - 1 - self._frame_base
            self._frame_sim = self._frame_sim[keep:]
            self._frame_iter = self._frame_iter[keep:]
            self._frame_base = self.frames - 1

    def close(self) -> None:
        if self._closed:
            return
        self.flush()
        self._closed = True
        self.stream.flush()
        if self._owns_stream:
            self.stream.disconnect()  # writes the file's footer


def open_recorder(path: str | Path | None, config: RecorderConfig | None = None, **kwargs: Any) -> BaseRecorder:
    """A :class:`Recorder` writing ``path``, or a :class:`NullRecorder` when ``path`` is None."""
    if path is None:
        return NullRecorder()
    return Recorder(path, config, **kwargs)


def _scans(sensors: Sequence[Any], state: WorldState, envs: Sequence[int]) -> dict[int, dict[str, Scan]]:
    """Laser end points of the recorded envs, from sensors that hold a laser scanner.

    Returns:
        {env: {sensor name: (points (R, B, 2) m world frame, returned (R, B) bool)}}.
    """
    from pedsimkit.sensors import LaserScanner  # lazily: the sensors pull in numba kernels

    out: dict[int, dict[str, Scan]] = {e: {} for e in envs}
    r = state.robots
    for sensor in sensors:
        scanner = getattr(sensor, "scanner", None)
        if not isinstance(scanner, LaserScanner) or scanner.last_ranges.shape[:2] != r.valid.shape:
            continue
        for e in envs:
            ranges = scanner.last_ranges[e : e + 1]
            local = scanner.points_robot_frame(ranges)[0]  # (R, B, 2) robot frame, at the pose of the scan
            c, s = np.cos(r.heading[e])[:, None], np.sin(r.heading[e])[:, None]
            points = np.stack([c * local[..., 0] - s * local[..., 1], s * local[..., 0] + c * local[..., 1]], axis=-1)
            points += r.position[e][:, None, :]
            returned = ranges[0] < getattr(scanner, "last_cast_range", scanner.max_range) - 1e-9
            out[e][sensor.name] = (points, returned & r.present[e][:, None])
    return out


def _scene_bounds(state: WorldState, env: int) -> tuple[float, float, float, float]:
    """The room of ``env``, or the box around its agents and obstacles (m)."""
    b = state.obstacles.bounds[env]
    if np.all(np.isfinite(b)):
        return (float(b[0]), float(b[1]), float(b[2]), float(b[3]))
    p, r, o = state.pedestrians, state.robots, state.obstacles
    pts = np.concatenate(
        [
            p.position[env, p.valid[env]],
            p.goal[env, p.valid[env]],
            r.position[env, r.valid[env]],
            r.goal[env, r.valid[env]],
            o.vertices[env, o.vertex_valid[env]],
            o.circles[env, o.circle_valid[env], :2],
        ]
    )
    if len(pts) == 0:
        return (-5.0, -5.0, 5.0, 5.0)
    lo, hi = pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
