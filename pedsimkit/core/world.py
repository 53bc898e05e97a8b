"""The batched crowd world: E environments of pedestrians, robots and static obstacles.

One :meth:`World.step`:

1. every strategy computes velocities for all of its pedestrians in all environments at once,
   from the same state (pre-step);
2. the robot commands are applied through the robot kinematics (unicycle or holonomic, with
   optional acceleration limits);
3. positions integrate (explicit Euler for pedestrians, exact unicycle arc for robots);
4. pedestrians at their goal stop, walk back or take a new goal (their ``goal_mode``);
5. collisions are detected and classified (robot-pedestrian, robot-robot, robot-obstacle;
   pedestrian-pedestrian overlaps are counted).

The step builds one neighbour index over the pedestrians and the robots at its start
(:meth:`WorldState.neighbor_index`); the strategies read it, and the checks after the integration
(pedestrian overlaps, each robot's nearest pedestrian) reuse it (see :mod:`pedsimkit.core.neighbors`).

The world owns the state; plug-ins only read it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from pedsimkit.core.behavior import Behavior, StepContext
from pedsimkit.core.geometry import cross2, inside_convex_polygons, point_segment_distance, wrap_angle
from pedsimkit.core.neighbors import NeighborIndex
from pedsimkit.core.plugins import PluginRegistry, get_registry
from pedsimkit.core.scene import Scene
from pedsimkit.core.state import GoalMode, ObstacleState, PedestrianState, RobotState, WorldState
from pedsimkit.errors import ConfigError, PluginError

__all__ = ["StepEvents", "World", "WorldConfig"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class WorldConfig(BaseModel):
    """Physical settings shared by all environments of a batch (documented in docs/environment.md, "The world")."""

    model_config = ConfigDict(extra="forbid")

    dt: float = Field(0.1, gt=0, description="time step, s")
    kinematics: Literal["unicycle", "holonomic"] = Field("unicycle", description="robot kinematics")
    max_linear_speed: float = Field(0.6, gt=0, description="robot v limit, m/s (v in [0, max])")
    max_angular_speed: float = Field(0.9, gt=0, description="robot |w| limit, rad/s")
    max_linear_acceleration: float | None = Field(None, gt=0, description="robot |dv/dt| limit, m/s^2; None: none")
    max_angular_acceleration: float | None = Field(None, gt=0, description="robot |dw/dt| limit, rad/s^2; None: none")
    robot_goal_tolerance: float = Field(
        0.2, gt=0, description="robot arrives when its centre is this close to the goal, m"
    )
    pedestrian_goal_tolerance: float = Field(0.3, gt=0, description="a pedestrian reaches its goal this close, m")
    gait_stride: float = Field(0.6, gt=0, description="distance walked per gait cycle (two steps), m")


@dataclass
class StepEvents:
    """What happened in one step (after integration).

    Attributes:
        robot_pedestrian: (E, R) bool, a robot overlaps a pedestrian.
        robot_pedestrian_index: (E, R) int64, the nearest overlapping pedestrian, -1 if none.
        robot_robot: (E, R) bool, a robot overlaps another robot.
        robot_obstacle: (E, R) bool, a robot overlaps an obstacle or leaves the bounds.
        robot_arrived: (E, R) bool, a robot's centre is within ``robot_goal_tolerance`` of its goal.
        pedestrian_collisions: (E,) int64, overlapping pedestrian pairs.
        pedestrian_arrived: (E, N) bool, pedestrians that reached their goal in this step.
        nearest_pedestrian_distance: (E, R) float64, m, surface-to-surface distance from each robot
            to its nearest pedestrian (inf when there is none).
        nearest_pedestrian_index: (E, R) int64, that pedestrian, -1 when none.
    """

    robot_pedestrian: BoolArray
    robot_pedestrian_index: NDArray[np.int64]
    robot_robot: BoolArray
    robot_obstacle: BoolArray
    robot_arrived: BoolArray
    pedestrian_collisions: NDArray[np.int64]
    pedestrian_arrived: BoolArray
    nearest_pedestrian_distance: FloatArray
    nearest_pedestrian_index: NDArray[np.int64]

    @property
    def robot_collision(self) -> BoolArray:
        """(E, R) bool, any collision of a robot."""
        collided: BoolArray = self.robot_pedestrian | self.robot_robot | self.robot_obstacle
        return collided


@dataclass
class _Capacity:
    pedestrians: int = 0
    robots: int = 0
    vertices: int = 0
    circles: int = 0


@dataclass
class World:
    """A batch of E environments stepped together.

    Args:
        scenes: one scene per environment (validated here).
        config: physical settings; defaults follow the paper where it is explicit.
        seed: seeds the per-environment generators (``SeedSequence(seed).spawn(E)``); ignored when
            ``rngs`` is given.
        rngs: one generator per environment, e.g. to reproduce a single environment of a batch.
        registry: plug-in registry; the installed entry points by default.
        behavior_params: parameters per strategy, overriding those of the scenes.
    """

    scenes: list[Scene]
    config: WorldConfig = field(default_factory=WorldConfig)
    seed: int = 0
    rngs: list[np.random.Generator] | None = None
    registry: PluginRegistry | None = None
    behavior_params: Mapping[str, Mapping[str, Any]] | None = None

    def __post_init__(self) -> None:
        if not self.scenes:
            raise ConfigError("a world needs at least one scene")
        self.scenes = list(self.scenes)  # ours to replace in reset_envs; the caller's list stays as it was
        for i, scene in enumerate(self.scenes):
            scene.validate(scene.name if len(self.scenes) == 1 else f"{scene.name} (env {i})")
        if self.rngs is None:
            children = np.random.SeedSequence(self.seed).spawn(len(self.scenes))
            self.rngs = [np.random.default_rng(c) for c in children]
        if len(self.rngs) != len(self.scenes):
            raise ConfigError(f"got {len(self.rngs)} generators for {len(self.scenes)} scenes")
        self._registry = self.registry or get_registry()
        self.behaviors: dict[str, Behavior] = {}
        self._capacity = _Capacity()
        self.state = self._empty_state(len(self.scenes))
        self.reset_envs(np.arange(len(self.scenes)), self.scenes)

    # --- construction ---------------------------------------------------------------------------

    @property
    def num_envs(self) -> int:
        """E."""
        return len(self.scenes)

    @property
    def context(self) -> StepContext:
        """The context handed to plug-ins."""
        assert self.rngs is not None
        return StepContext(dt=self.config.dt, rngs=self.rngs)

    def _empty_state(self, num_envs: int) -> WorldState:
        e = num_envs
        peds = PedestrianState(
            position=np.zeros((e, 0, 2)),
            velocity=np.zeros((e, 0, 2)),
            goal=np.zeros((e, 0, 2)),
            start=np.zeros((e, 0, 2)),
            radius=np.zeros((e, 0)),
            max_speed=np.zeros((e, 0)),
            valid=np.zeros((e, 0), bool),
            strategy=np.full((e, 0), -1, np.int64),
            goal_mode=np.zeros((e, 0), np.int64),
            gait_phase=np.zeros((e, 0)),
            exists=np.zeros((e, 0), bool),
            appear_time=np.zeros((e, 0)),
            leave_time=np.full((e, 0), np.inf),
        )
        robots = RobotState.empty(e)
        obstacles = ObstacleState(
            vertices=np.zeros((e, 0, 2)),
            next_index=np.zeros((e, 0), np.int64),
            prev_index=np.zeros((e, 0), np.int64),
            edge_direction=np.zeros((e, 0, 2)),
            is_convex=np.zeros((e, 0), bool),
            polygon_id=np.zeros((e, 0), np.int64),
            vertex_valid=np.zeros((e, 0), bool),
            circles=np.zeros((e, 0, 3)),
            circle_valid=np.zeros((e, 0), bool),
            bounds=np.full((e, 4), np.nan),
        )
        return WorldState(peds, robots, obstacles, self.config.dt, np.zeros(e), np.zeros(e, np.int64), [])

    def _grow(self, scenes: Sequence[Scene]) -> None:
        """Enlarge the padded arrays so that every scene fits."""
        need = _Capacity(
            max(len(s.pedestrians) for s in scenes),
            max(len(s.robots) for s in scenes),
            max(sum(len(p) for p in s.polygons) for s in scenes),
            max(len(s.circles) for s in scenes),
        )
        cap = self._capacity
        st = self.state
        if need.pedestrians > cap.pedestrians:
            extra = need.pedestrians - cap.pedestrians
            p = st.pedestrians
            for name in (
                "position",
                "velocity",
                "goal",
                "start",
                "radius",
                "max_speed",
                "valid",
                "goal_mode",
                "gait_phase",
                "exists",
                "appear_time",
            ):
                setattr(p, name, _pad_axis1(getattr(p, name), extra, 0))
            p.leave_time = _pad_axis1(p.leave_time, extra, np.inf)
            p.strategy = _pad_axis1(p.strategy, extra, -1)
            cap.pedestrians = need.pedestrians
        if need.robots > cap.robots:
            extra = need.robots - cap.robots
            r = st.robots
            for name in (
                "position",
                "heading",
                "velocity",
                "linear",
                "angular",
                "radius",
                "goal",
                "goal_heading",
                "valid",
                "active",
            ):
                setattr(r, name, _pad_axis1(getattr(r, name), extra, 0))
            cap.robots = need.robots
        if need.vertices > cap.vertices:
            extra = need.vertices - cap.vertices
            o = st.obstacles
            start = cap.vertices
            for name in ("vertices", "edge_direction", "is_convex", "vertex_valid"):
                setattr(o, name, _pad_axis1(getattr(o, name), extra, 0))
            pad_index = np.broadcast_to(np.arange(start, need.vertices), (self.num_envs, extra))
            o.next_index = np.concatenate([o.next_index, pad_index], axis=1)
            o.prev_index = np.concatenate([o.prev_index, pad_index], axis=1)
            o.polygon_id = _pad_axis1(o.polygon_id, extra, -1)
            cap.vertices = need.vertices
        if need.circles > cap.circles:
            extra = need.circles - cap.circles
            o = st.obstacles
            o.circles = _pad_axis1(o.circles, extra, 0)
            o.circle_valid = _pad_axis1(o.circle_valid, extra, 0)
            cap.circles = need.circles

    def _behavior_index(self, name: str, scene: Scene) -> int:
        """Index of strategy ``name`` in ``state.strategy_names``, creating the behaviour on first use."""
        names = self.state.strategy_names
        if name not in names:
            params = dict(scene.behavior_params.get(name, {}))
            if self.behavior_params and name in self.behavior_params:
                params.update(self.behavior_params[name])
            self.behaviors[name] = self._registry.behavior(name, params)
            names.append(name)
        return names.index(name)

    # --- reset ----------------------------------------------------------------------------------

    def reset_envs(self, env_ids: NDArray[np.int64] | Sequence[int], scenes: Sequence[Scene]) -> None:
        """Replace the scenes of environments ``env_ids`` and reset their time.

        Args:
            env_ids: (k,) environment indices.
            scenes: k scenes (validated here unless they come from the constructor).
        """
        env_ids = np.asarray(env_ids, dtype=np.int64)
        if len(env_ids) != len(scenes):
            raise ConfigError(f"reset_envs got {len(env_ids)} ids and {len(scenes)} scenes")
        for e, scene in zip(env_ids, scenes, strict=True):  # validate all before replacing any
            if scene is not self.scenes[e]:
                scene.validate(f"{scene.name} (env {e})")
        for e, scene in zip(env_ids, scenes, strict=True):
            self.scenes[e] = scene
        self._grow(scenes)
        st = self.state
        for e, scene in zip(env_ids, scenes, strict=True):
            self._write_scene(int(e), scene)
        st.time[env_ids] = 0.0
        st.step_count[env_ids] = 0
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[env_ids] = True
        for behavior in self.behaviors.values():
            behavior.reset(st, mask, self.context)

    def _write_scene(self, e: int, scene: Scene) -> None:
        st = self.state
        p, r, o = st.pedestrians, st.robots, st.obstacles
        # Pedestrians.
        p.valid[e] = False
        p.exists[e] = False
        p.appear_time[e] = 0.0
        p.leave_time[e] = np.inf
        p.strategy[e] = -1
        p.velocity[e] = 0.0
        p.gait_phase[e] = 0.0
        n = len(scene.pedestrians)
        if n:
            specs = scene.pedestrians
            p.position[e, :n] = [spec.position for spec in specs]
            p.velocity[e, :n] = [spec.velocity for spec in specs]
            p.goal[e, :n] = [spec.goal for spec in specs]
            p.start[e, :n] = p.position[e, :n]
            p.radius[e, :n] = [spec.radius for spec in specs]
            p.max_speed[e, :n] = [spec.max_speed for spec in specs]
            p.exists[e, :n] = True
            p.appear_time[e, :n] = [spec.appear_time for spec in specs]
            p.leave_time[e, :n] = [spec.leave_time for spec in specs]
            p.valid[e, :n] = (p.appear_time[e, :n] <= 0.0) & (p.leave_time[e, :n] > 0.0)
            names = [spec.behavior for spec in specs]
            # Strategies are created in the order pedestrians first name them.
            strategy_of = {name: self._behavior_index(name, scene) for name in dict.fromkeys(names)}
            p.strategy[e, :n] = [strategy_of[name] for name in names]
            p.goal_mode[e, :n] = [int(spec.on_goal) for spec in specs]
            # Desynchronise the gaits of a crowd deterministically from the environment's stream
            # (one draw per pedestrian in slot order, as n scalar draws would be).
            p.gait_phase[e, :n] = self.rngs[e].uniform(0.0, 2.0 * np.pi, size=n) if self.rngs else 0.0
        # Robots.
        r.valid[e] = False
        r.active[e] = False
        r.velocity[e] = 0.0
        r.linear[e] = 0.0
        r.angular[e] = 0.0
        for i, robot in enumerate(scene.robots):
            self.place_robot(e, i, robot.position, robot.heading, robot.goal, robot.resolved_goal_heading, robot.radius)
        # Obstacles.
        o.vertex_valid[e] = False
        o.polygon_id[e] = -1
        idx = np.arange(o.vertices.shape[1])
        o.next_index[e] = idx
        o.prev_index[e] = idx
        offset = 0
        for k, poly in enumerate(scene.polygons):
            n = len(poly)
            sl = slice(offset, offset + n)
            local = np.arange(n)
            o.vertices[e, sl] = poly
            o.next_index[e, sl] = offset + (local + 1) % n
            o.prev_index[e, sl] = offset + (local - 1) % n
            edge = np.roll(poly, -1, axis=0) - poly
            o.edge_direction[e, sl] = edge / np.linalg.norm(edge, axis=1, keepdims=True)
            prev_edge = poly - np.roll(poly, 1, axis=0)
            # RVO2: a vertex is convex when the next vertex lies left of (or on) the previous edge.
            o.is_convex[e, sl] = cross2(prev_edge, edge) >= 0.0
            o.polygon_id[e, sl] = k
            o.vertex_valid[e, sl] = True
            offset += n
        o.circle_valid[e] = False
        for k, circle in enumerate(scene.circles):
            o.circles[e, k] = circle
            o.circle_valid[e, k] = True
        o.bounds[e] = scene.bounds if scene.bounds is not None else np.nan

    def place_robot(
        self,
        env: int,
        slot: int,
        position: Sequence[float] | FloatArray,
        heading: float,
        goal: Sequence[float] | FloatArray,
        goal_heading: float,
        radius: float | None = None,
    ) -> None:
        """(Re)start robot ``slot`` of environment ``env`` at rest (used by resets and respawns)."""
        r = self.state.robots
        r.position[env, slot] = position
        r.heading[env, slot] = wrap_angle(heading)
        r.goal[env, slot] = goal
        r.goal_heading[env, slot] = goal_heading
        if radius is not None:
            r.radius[env, slot] = radius
        r.velocity[env, slot] = 0.0
        r.linear[env, slot] = 0.0
        r.angular[env, slot] = 0.0
        r.valid[env, slot] = True
        r.active[env, slot] = True

    def park_robots(self, mask: BoolArray) -> None:
        """Take the robots in ``mask`` (E, R) out of the scene: unseen, not collided with, still."""
        r = self.state.robots
        r.active &= ~mask
        r.velocity[mask] = 0.0
        r.linear[mask] = 0.0
        r.angular[mask] = 0.0

    # --- step -----------------------------------------------------------------------------------

    def step(self, robot_commands: FloatArray | None = None) -> StepEvents:
        """Advance every environment by ``dt``.

        Args:
            robot_commands: (E, R, 2) float64. Unicycle: (v m/s, w rad/s), clipped to v in
                [0, max_linear_speed] and |w| <= max_angular_speed. Holonomic: world-frame
                (vx, vy) m/s, its norm clipped to max_linear_speed. None: robots stand still.

        Returns:
            The collisions and arrivals after the step.

        Raises:
            ConfigError: commands of the wrong shape or not finite.
            PluginError: a behaviour raised, or returned a wrong shape or non-finite velocities.
        """
        st = self.state
        index = st.neighbor_index()  # the step's one neighbour index, shared with the strategies
        pedestrian_velocity = self._decide_pedestrian_velocities()
        self._apply_robot_commands(robot_commands)
        # Integrate pedestrians (explicit Euler) and advance their gait by the distance walked.
        p = st.pedestrians
        previous_position = p.position
        p.velocity = pedestrian_velocity
        p.position = p.position + pedestrian_velocity * st.dt
        speed = _length(pedestrian_velocity)
        p.gait_phase = (p.gait_phase + 2.0 * np.pi * speed * st.dt / self.config.gait_stride) % (2.0 * np.pi)
        arrived = self._update_pedestrian_goals(previous_position)
        st.time += st.dt
        st.step_count += 1
        # Scheduled pedestrians (recorded tracks) enter and leave the scene.
        p.valid = p.exists & (p.appear_time <= st.time[:, None] + 1e-9) & (st.time[:, None] + 1e-9 < p.leave_time)
        return self._detect_events(arrived, index)

    def _decide_pedestrian_velocities(self) -> FloatArray:
        st = self.state
        p = st.pedestrians
        new_velocity = np.zeros_like(p.velocity)
        ctx = self.context
        for name, behavior in self.behaviors.items():
            controlled = st.strategy_mask(name)
            if not controlled.any():
                continue
            origin = self._origin(name)
            try:
                out = behavior.compute_velocities(st, controlled, ctx)
            except Exception as exc:
                raise PluginError(
                    f"behavior {name!r} ({origin}) raised {type(exc).__name__}: {exc}",
                    plugin=name,
                    distribution=origin,
                ) from exc
            out = np.asarray(out)
            if out.shape != p.velocity.shape:
                raise PluginError(
                    f"behavior {name!r} ({origin}) returned shape {out.shape}, expected {p.velocity.shape} (E, N, 2)",
                    plugin=name,
                    distribution=origin,
                )
            chosen = out[controlled]
            if not np.all(np.isfinite(chosen)):
                bad = int(np.sum(~np.all(np.isfinite(chosen), axis=-1)))
                raise PluginError(
                    f"behavior {name!r} ({origin}) returned non-finite velocities for {bad} pedestrian(s)",
                    plugin=name,
                    distribution=origin,
                )
            new_velocity[controlled] = chosen
        # Enforce the speed limit: a plug-in may not make a pedestrian faster than its max speed
        # (scaled where too fast only: the others would be multiplied by exactly 1).
        speed = _length(new_velocity)
        over = speed > p.max_speed
        if over.any():
            new_velocity[over] *= (p.max_speed[over] / np.maximum(speed[over], 1e-12))[:, None]
        new_velocity[~p.valid] = 0.0
        return new_velocity

    def _origin(self, name: str) -> str:
        try:
            return self._registry.info("behavior", name).origin
        except PluginError:
            return "<unregistered>"

    def _apply_robot_commands(self, commands: FloatArray | None) -> None:
        st = self.state
        r = st.robots
        cfg = self.config
        dt = st.dt
        if commands is None:
            commands = np.zeros((self.num_envs, r.count, 2))
        commands = np.asarray(commands, dtype=np.float64)
        if commands.shape != (self.num_envs, r.count, 2):
            raise ConfigError(f"robot commands have shape {commands.shape}, expected {(self.num_envs, r.count, 2)}")
        if r.count == 0:  # no robot slots (pedestrian-only worlds: realism, calibration): nothing to move
            return
        moving = r.present
        if not np.all(np.isfinite(commands[moving])):
            raise ConfigError("robot commands contain NaN or inf")
        if cfg.kinematics == "unicycle":
            v = np.clip(commands[..., 0], 0.0, cfg.max_linear_speed)
            w = np.clip(commands[..., 1], -cfg.max_angular_speed, cfg.max_angular_speed)
            if cfg.max_linear_acceleration is not None:
                dv_max = cfg.max_linear_acceleration * dt
                v = np.clip(v, r.linear - dv_max, r.linear + dv_max)
            if cfg.max_angular_acceleration is not None:
                dw_max = cfg.max_angular_acceleration * dt
                w = np.clip(w, r.angular - dw_max, r.angular + dw_max)
            v = np.where(moving, v, 0.0)
            w = np.where(moving, w, 0.0)
            # Exact unicycle arc: straight when w ~ 0, otherwise a circle of radius v / w.
            new_heading = r.heading + w * dt
            small = np.abs(w) < 1e-9
            safe_w = np.where(small, 1.0, w)
            dx = np.where(small, v * dt * np.cos(r.heading), v / safe_w * (np.sin(new_heading) - np.sin(r.heading)))
            dy = np.where(small, v * dt * np.sin(r.heading), -v / safe_w * (np.cos(new_heading) - np.cos(r.heading)))
            r.velocity = np.stack([dx, dy], axis=-1) / dt
            r.position = r.position + r.velocity * dt
            r.heading = wrap_angle(new_heading)
            r.linear, r.angular = v, w
        else:
            vel = np.where(moving[..., None], commands, 0.0)
            speed = np.linalg.norm(vel, axis=-1)
            vel *= np.where(speed > cfg.max_linear_speed, cfg.max_linear_speed / np.maximum(speed, 1e-12), 1.0)[
                ..., None
            ]
            if cfg.max_linear_acceleration is not None:
                dv = vel - r.velocity
                dv_norm = np.linalg.norm(dv, axis=-1)
                step_limit = cfg.max_linear_acceleration * dt
                scale = np.where(dv_norm > step_limit, step_limit / np.maximum(dv_norm, 1e-12), 1.0)
                vel = r.velocity + dv * scale[..., None]
            turning = np.linalg.norm(vel, axis=-1) > 1e-6
            new_heading = np.where(turning, np.arctan2(vel[..., 1], vel[..., 0]), r.heading)
            r.angular = wrap_angle(new_heading - r.heading) / dt
            r.heading = new_heading
            r.velocity = vel
            r.linear = np.linalg.norm(vel, axis=-1)
            r.position = r.position + vel * dt

    def _update_pedestrian_goals(self, previous_position: FloatArray) -> BoolArray:
        """Apply each pedestrian's goal mode; return (E, N) arrivals of this step.

        An arrival is entering the goal tolerance in this step: a pedestrian standing at its goal
        (``STOP``) arrives once, not on every step it stays there.
        """
        p = self.state.pedestrians
        tolerance = self.config.pedestrian_goal_tolerance
        dist = _length(p.goal - p.position)
        before = _length(p.goal - previous_position)
        arrived = p.valid & (dist < tolerance) & (before >= tolerance)
        back = arrived & (p.goal_mode == GoalMode.RETURN)
        if back.any():
            old_goal = p.goal[back].copy()
            p.goal[back] = p.start[back]
            p.start[back] = old_goal
        fresh = arrived & (p.goal_mode == GoalMode.NEW_GOAL)
        for e, i in zip(*np.nonzero(fresh), strict=True):
            p.start[e, i] = p.goal[e, i]
            p.goal[e, i] = self.sample_free_point(int(e), float(p.radius[e, i]), near=p.position[e, i])
        result: BoolArray = arrived
        return result

    def sample_free_point(
        self, env: int, radius: float, near: FloatArray | None = None, tries: int = 200
    ) -> FloatArray:
        """A point of the environment's region clear of obstacles by ``radius``, drawn from its generator.

        When ``near`` is given the point is at least the scene's ``min_goal_distance`` from it.
        After ``tries`` draws it returns the last free one that was too near (or ``near`` itself):
        never a point inside an obstacle, never an endless loop.
        """
        scene = self.scenes[env]
        x0, y0, x1, y1 = scene.region()
        assert self.rngs is not None
        rng = self.rngs[env]
        fallback = near.copy() if near is not None else np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        for _ in range(tries):
            candidate = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
            if scene.obstacle_overlap(candidate, radius):
                continue
            if near is not None and np.linalg.norm(candidate - near) < scene.min_goal_distance:
                fallback = candidate  # free, only too near: better than nothing
                continue
            return candidate
        return fallback

    def _detect_events(self, pedestrian_arrived: BoolArray, index: NeighborIndex) -> StepEvents:
        st = self.state
        p, r = st.pedestrians, st.robots
        present = r.present
        e_count, r_count = present.shape
        # Pedestrian-pedestrian overlaps, each pair once, from the step's index (built before the move).
        ped_pairs = index.count_overlaps(p.position, p.radius, p.valid)
        if r_count == 0:  # no robot slots: every robot event is an empty (E, 0) array
            none = np.zeros((e_count, 0), bool)
            no_index = np.zeros((e_count, 0), np.int64)
            return StepEvents(
                robot_pedestrian=none,
                robot_pedestrian_index=no_index,
                robot_robot=none.copy(),
                robot_obstacle=none.copy(),
                robot_arrived=none.copy(),
                pedestrian_collisions=ped_pairs,
                pedestrian_arrived=pedestrian_arrived,
                nearest_pedestrian_distance=np.zeros((e_count, 0)),
                nearest_pedestrian_index=no_index.copy(),
            )
        # Robot-pedestrian: the nearest pedestrian of each robot by surface distance, searched on the
        # step's index (built before the move: the search widens by the farthest anyone walked).
        nearest, nearest_index = index.nearest(r.position, r.radius, present, p.position, p.radius, p.valid)
        robot_ped = nearest < 0.0
        collided_index = np.where(robot_ped, nearest_index, -1)
        # Robot-robot.
        if r_count > 1:
            gap = np.linalg.norm(r.position[:, :, None] - r.position[:, None, :], axis=-1)
            gap -= r.radius[:, :, None] + r.radius[:, None, :]
            pair = present[:, :, None] & present[:, None, :] & ~np.eye(r_count, dtype=bool)[None]
            robot_robot = np.any(pair & (gap < 0.0), axis=-1)
        else:
            robot_robot = np.zeros((e_count, r_count), bool)
        robot_obstacle = self._robot_obstacle_overlap() & present
        arrived = present & (np.linalg.norm(r.goal - r.position, axis=-1) < self.config.robot_goal_tolerance)
        return StepEvents(
            robot_pedestrian=robot_ped & present,
            robot_pedestrian_index=collided_index.astype(np.int64),
            robot_robot=robot_robot & present,
            robot_obstacle=robot_obstacle,
            robot_arrived=arrived,
            pedestrian_collisions=ped_pairs,
            pedestrian_arrived=pedestrian_arrived,
            nearest_pedestrian_distance=np.where(present, nearest, np.inf),
            nearest_pedestrian_index=nearest_index.astype(np.int64),
        )

    def _robot_obstacle_overlap(self) -> BoolArray:
        """(E, R) bool: robot disc overlaps a polygon, a circle, or crosses the bounds."""
        st = self.state
        r, o = st.robots, st.obstacles
        hit = np.zeros(r.present.shape, bool)
        if o.vertices.shape[1]:
            e_idx = np.arange(self.num_envs)[:, None]
            starts = o.vertices  # (E, V, 2)
            ends = o.vertices[e_idx, o.next_index]
            dist = point_segment_distance(r.position[:, :, None, :], starts[:, None], ends[:, None])  # (E, R, V)
            near_edge = np.any((dist < r.radius[..., None]) & o.vertex_valid[:, None, :], axis=-1)
            inside = inside_convex_polygons(r.position, starts, ends, o.polygon_id, o.vertex_valid)
            hit |= near_edge | inside
        if o.circles.shape[1]:
            d = np.linalg.norm(r.position[:, :, None, :] - o.circles[:, None, :, :2], axis=-1)
            hit |= np.any((d < o.circles[:, None, :, 2] + r.radius[..., None]) & o.circle_valid[:, None, :], axis=-1)
        b = o.bounds
        has_b = o.has_bounds[:, None]
        out = (
            (r.position[..., 0] - r.radius < b[:, None, 0])
            | (r.position[..., 0] + r.radius > b[:, None, 2])
            | (r.position[..., 1] - r.radius < b[:, None, 1])
            | (r.position[..., 1] + r.radius > b[:, None, 3])
        )
        hit |= has_b & out
        return hit


def _length(vectors: FloatArray) -> FloatArray:
    """(...,) m: lengths of (..., 2) vectors, the floats ``np.linalg.norm(vectors, axis=-1)`` gives.

    The same ``sqrt(x * x + y * y)`` (two products, one sum), without numpy's reduction over an
    axis of two, which was a fifth of a pedestrian-only world's step (realism runs, cProfile).
    """
    x, y = vectors[..., 0], vectors[..., 1]
    length: FloatArray = np.sqrt(x * x + y * y)
    return length


def _pad_axis1(array: NDArray[Any], extra: int, fill: float) -> NDArray[Any]:
    """Append ``extra`` slots filled with ``fill`` along axis 1."""
    shape = list(array.shape)
    shape[1] = extra
    return np.concatenate([array, np.full(shape, fill, dtype=array.dtype)], axis=1)
