"""The batched navigation environment: E environments x their robots, one shared policy.

Every robot of every environment is one *agent*; agents are numbered environment by environment
(``A`` agents in all, ``agent_env[a]`` and ``agent_robot[a]`` say whose slot it is). Per step:

    actions (A,) or (A, 2) -> robot commands -> World.step (behaviours, integration, collisions)
    -> reward, terminated (arrival or collision), truncated (time-out)
    -> finished agents restart (``robot_reset="respawn"``) or leave the scene (``"park"``)
    -> sensors -> observations {key: (A, *shape)}

Terminated and truncated stay apart all the way to the rsl-rl and Gymnasium adapters.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.plugins import PluginRegistry, get_registry
from pedsimkit.core.scenario_file import load_scenario_file
from pedsimkit.core.scenarios import make_scene
from pedsimkit.core.scene import Scene
from pedsimkit.core.sensor import Sensor, SensorSpec
from pedsimkit.core.world import StepEvents, World
from pedsimkit.envs.actions import continuous_to_commands, discrete_to_commands
from pedsimkit.envs.config import EnvConfig, EnvGroup
from pedsimkit.envs.reward import compute_reward
from pedsimkit.errors import ConfigError

__all__ = ["CrowdNavVecEnv", "StepInfo"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass
class StepInfo:
    """Per-agent outcome of one step (all arrays (A,)).

    Attributes:
        active: the agent's robot was in the scene during this step.
        terminated: the episode ended by arrival or collision.
        truncated: the episode ended by time-out (or its scene was re-sampled).
        cut: truncated by its scene's re-sample (``scene_max_steps``) before its own time limit: it
            ended neither in success nor in failure, and :attr:`finished` leaves it out.
        arrived: reached the target without collision.
        collision_pedestrian / collision_robot / collision_obstacle: collision kinds.
        collided_pedestrian: index of the pedestrian hit, -1 if none.
        collided_strategy: strategy name index of the pedestrian hit, -1 if none.
        nearest_pedestrian_distance: m, surface distance to the nearest pedestrian.
        nearest_pedestrian_strategy: strategy index of that pedestrian, -1 if none.
        episode_return: summed reward of the episode that just ended (0 elsewhere).
        episode_length: its length in steps (0 elsewhere).
        reward_terms: {"goal", "safe", "step", "shaping"} each (A,).
        events: the world's raw events (E, R) of this step.
    """

    active: BoolArray
    terminated: BoolArray
    truncated: BoolArray
    arrived: BoolArray
    collision_pedestrian: BoolArray
    collision_robot: BoolArray
    collision_obstacle: BoolArray
    collided_pedestrian: NDArray[np.int64]
    collided_strategy: NDArray[np.int64]
    nearest_pedestrian_distance: FloatArray
    nearest_pedestrian_strategy: NDArray[np.int64]
    episode_return: FloatArray
    episode_length: NDArray[np.int64]
    reward_terms: dict[str, FloatArray]
    events: StepEvents
    cut: BoolArray | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def done(self) -> BoolArray:
        """terminated | truncated."""
        finished: BoolArray = self.terminated | self.truncated
        return finished

    @property
    def finished(self) -> BoolArray:
        """Episodes that ended on their own terms (arrival, collision, time-out): :attr:`done`
        without the :attr:`cut` ones; what success and failure rates count."""
        return self.done if self.cut is None else self.done & ~self.cut


class CrowdNavVecEnv:
    """A numpy batch of navigation environments (see the module docstring).

    Args:
        config: environments, sensors, reward, episode rules.
        registry: plug-in registry (installed entry points by default).
        auto_reset: restart finished agents and exhausted scenes inside :meth:`step`. The
            Gymnasium adapters turn it off and restart scenes themselves (:meth:`restart_envs`).
        keep_final_observation: without ``auto_reset``, the observation :meth:`step` returns for an
            agent whose episode ends in it is its last one, taken with the robot still in place; the
            robot leaves the scene after it. Off: finished robots leave first and read zeros.

    Attributes:
        num_agents: A.
        agent_env: (A,) environment of each agent.
        agent_robot: (A,) robot slot of each agent.
        agent_group: (A,) index into ``config.groups``.
        observation_specs: {key: SensorSpec} of the observation.
    """

    def __init__(
        self,
        config: EnvConfig,
        registry: PluginRegistry | None = None,
        auto_reset: bool = True,
        keep_final_observation: bool = False,
    ) -> None:
        self.config = config
        self.registry = registry or get_registry()
        self.auto_reset = auto_reset
        self.keep_final_observation = keep_final_observation and not auto_reset
        self.env_group = np.concatenate([np.full(g.count, i) for i, g in enumerate(config.groups)]).astype(np.int64)
        self._file_scenes: dict[int, Scene] = {}
        for i, group in enumerate(config.groups):
            if _is_scenario_file(group.scenario):
                scene, file_dt = load_scenario_file(group.scenario)
                if abs(file_dt - config.world.dt) > 1e-12:
                    raise ConfigError(
                        f"groups[{i}].scenario: {group.scenario} has dt {file_dt} but the world runs at "
                        f"dt {config.world.dt}; set world.dt to match"
                    )
                self._file_scenes[i] = scene
        self.sensors: list[Sensor] = [self.registry.sensor(name, params) for name, params in config.sensors.items()]
        self.observation_specs: dict[str, SensorSpec] = {}
        for sensor in self.sensors:
            spec = sensor.spec()
            if spec.key in self.observation_specs:
                raise ConfigError(f"sensors: two sensors produce the observation key {spec.key!r}")
            self.observation_specs[spec.key] = spec
        self.seed(config.seed)

    # --- seeding and resets --------------------------------------------------------------------

    def seed(self, seed: int) -> None:
        """Re-create every stream from ``seed`` and re-sample all scenes (a full reset)."""
        num_envs = self.config.num_envs
        children = np.random.SeedSequence(seed).spawn(num_envs)
        streams = [c.spawn(2) for c in children]
        self.scene_rngs = [np.random.default_rng(s[0]) for s in streams]
        world_rngs = [np.random.default_rng(s[1]) for s in streams]
        scenes = [self._sample_scene(e) for e in range(num_envs)]
        self.world = World(
            scenes,
            self.config.world,
            rngs=world_rngs,
            registry=self.registry,
            behavior_params=self.config.behavior_params,
        )
        robots_per_env = np.array([len(s.robots) for s in scenes])
        if np.any(robots_per_env == 0):
            e = int(np.argmin(robots_per_env))
            raise ConfigError(f"groups[{self.env_group[e]}]: scenario {scenes[e].name!r} has no robot to control")
        self.agent_env = np.repeat(np.arange(num_envs), robots_per_env)
        self.agent_robot = np.concatenate([np.arange(n) for n in robots_per_env])
        self.agent_group = self.env_group[self.agent_env]
        self.num_agents = len(self.agent_env)
        # Every environment fills all robot slots: (E, R, ...) -> (A, ...) is a reshape, not a gather.
        self._dense_agents = bool(np.all(robots_per_env == self.world.state.robots.count))
        self.scene_steps = np.zeros(num_envs, np.int64)
        self._pending_respawn: set[int] = set()
        self.episode_length = np.zeros(self.num_agents, np.int64)
        self.episode_return = np.zeros(self.num_agents)
        self.goal_distance = self._goal_distance()
        for sensor in self.sensors:
            sensor.reset(self.world.state, np.ones(num_envs, bool), self.world.context)

    def _sample_scene(self, env: int) -> Scene:
        group_index = int(self.env_group[env])
        if group_index in self._file_scenes:
            return copy.deepcopy(self._file_scenes[group_index])
        group: EnvGroup = self.config.groups[group_index]
        return make_scene(group.scenario, self.scene_rngs[env], group.behavior, group.scenario_params)

    def reset(self, seed: int | None = None) -> dict[str, NDArray[np.float32]]:
        """Full reset; with ``seed`` the streams restart from it. Returns the observation."""
        self.seed(self.config.seed if seed is None else seed)
        return self.observe()

    def _reset_scenes(self, envs: NDArray[np.int64]) -> None:
        """Re-sample whole scenes; their agents start new episodes."""
        if envs.size == 0:
            return
        self.world.reset_envs(envs, [self._sample_scene(int(e)) for e in envs])
        self._scenes_changed(envs)

    def _scenes_changed(self, envs: NDArray[np.int64]) -> None:
        """Bookkeeping after environments ``envs`` got new scenes: fresh episodes, sensor resets."""
        self.scene_steps[envs] = 0
        self._pending_respawn = {a for a in self._pending_respawn if self.agent_env[a] not in set(envs.tolist())}
        agents = np.isin(self.agent_env, envs)
        self.episode_length[agents] = 0
        self.episode_return[agents] = 0.0
        mask = np.zeros(self.config.num_envs, bool)
        mask[envs] = True
        for sensor in self.sensors:
            sensor.reset(self.world.state, mask, self.world.context)

    def load_scenes(self, envs: NDArray[np.int64], scenes: list[Scene], world_rngs: list[np.random.Generator]) -> None:
        """Put given scenes (and their world generators) into environments ``envs``: evaluation with
        scene seeds that do not depend on the batch size."""
        for e, rng in zip(envs, world_rngs, strict=True):
            assert self.world.rngs is not None
            self.world.rngs[int(e)] = rng
        counts = [len(s.robots) for s in scenes]
        for e, count in zip(envs, counts, strict=True):
            if count != int(np.sum(self.agent_env == e)):
                raise ConfigError(
                    f"scene for env {e} has {count} robots; the environment has {np.sum(self.agent_env == e)}"
                )
        self.world.reset_envs(envs, scenes)
        self._scenes_changed(envs)
        self.goal_distance = self._goal_distance()

    def restart_envs(self, envs: NDArray[np.int64], seeds: list[int | None] | None = None) -> None:
        """Start new scenes in environments ``envs`` (k,); their agents begin new episodes.

        Args:
            envs: environment indices.
            seeds: per environment, None to draw the next scene from its stream, or an int that
                restarts its scene and world streams exactly as environment 0 of a batch seeded
                with it (so a one-environment batch and a slot of a larger one agree).
        """
        envs = np.asarray(envs, dtype=np.int64)
        if envs.size == 0:
            return
        assert self.world.rngs is not None
        world_rngs = []
        for i, e in enumerate(envs.tolist()):
            seed = None if seeds is None else seeds[i]
            if seed is None:
                world_rngs.append(self.world.rngs[e])
                continue
            scene_stream, world_stream = np.random.SeedSequence(seed).spawn(1)[0].spawn(2)
            self.scene_rngs[e] = np.random.default_rng(scene_stream)
            world_rngs.append(np.random.default_rng(world_stream))
        self.load_scenes(envs, [self._sample_scene(int(e)) for e in envs], world_rngs)

    def _respawn(self, agent: int) -> bool:
        """Start a new episode for one robot in its running scene; False when no free spot was found."""
        e, r = int(self.agent_env[agent]), int(self.agent_robot[agent])
        world = self.world
        st = world.state
        scene = world.scenes[e]
        rng = self.scene_rngs[e]
        radius = float(st.robots.radius[e, r])
        clearance = self.config.spawn_clearance
        robots = [
            (st.robots.position[e, j], float(st.robots.radius[e, j]))
            for j in np.nonzero(st.robots.present[e])[0]
            if j != r
        ]
        p = st.pedestrians
        index = st.neighbor_index()
        # Only pedestrians within reach of the disc can make a start unfree: ask the index for those.
        reach = radius + clearance + (float(p.radius[e][p.valid[e]].max()) if p.valid[e].any() else 0.0) + 1e-6
        x0, y0, x1, y1 = scene.region()
        for _ in range(100):
            if scene.start_circle is not None:
                cx, cy, cr = scene.start_circle
                angle = rng.uniform(-np.pi, np.pi)
                direction = np.array([np.cos(angle), np.sin(angle)])
                start, goal = np.array([cx, cy]) + cr * direction, np.array([cx, cy]) - cr * direction
            else:
                start = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
                goal = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
                if np.linalg.norm(goal - start) < scene.min_goal_distance:
                    continue
            near = index.within(e, start, reach, mask=p.valid[e])
            others = [(p.position[e, i], float(p.radius[e, i])) for i in near] + robots
            if scene.is_free(start, radius + clearance, others) and not scene.obstacle_overlap(goal, radius):
                heading = float(np.arctan2(*(goal - start)[::-1]))
                world.place_robot(e, r, start, rng.uniform(-np.pi, np.pi), goal, heading)
                return True
        return False

    # --- stepping ------------------------------------------------------------------------------

    def _goal_distance(self) -> FloatArray:
        r = self.world.state.robots
        distance: FloatArray = np.linalg.norm(
            r.goal[self.agent_env, self.agent_robot] - r.position[self.agent_env, self.agent_robot], axis=-1
        )
        return distance

    def commands_from_actions(self, actions: NDArray[np.generic]) -> FloatArray:
        """(A,)/(A, 1) indices or (A, 2) continuous actions -> (E, R, 2) robot commands."""
        cfg = self.config
        arr = np.asarray(actions)
        if cfg.action == "discrete":
            if arr.size != self.num_agents:
                raise ConfigError(f"expected {self.num_agents} discrete actions, got shape {arr.shape}")
            per_agent = discrete_to_commands(arr)
        else:
            per_agent = continuous_to_commands(
                arr.reshape(self.num_agents, -1) if arr.size == 2 * self.num_agents else arr,
                cfg.world.max_linear_speed,
                cfg.world.max_angular_speed,
            )
        commands = np.zeros((self.config.num_envs, self.world.state.robots.count, 2))
        commands[self.agent_env, self.agent_robot] = per_agent
        return commands

    def step(
        self,
        actions: NDArray[np.generic],
        restart: NDArray[np.int64] | None = None,
        restart_seeds: list[int | None] | None = None,
    ) -> tuple[dict[str, NDArray[np.float32]], FloatArray, BoolArray, BoolArray, StepInfo]:
        """Advance all environments by one step.

        Args:
            actions: discrete: (A,) or (A, 1) indices into the 28 (v, w) pairs; continuous: (A, 2)
                (v m/s, w rad/s), clipped to the limits.
            restart: environments whose scenes restart (:meth:`restart_envs`, with ``restart_seeds``)
                after the world has moved and before the observation, so that the observation is
                their first: Gymnasium's next-step autoreset without a second sensor pass.

        Returns:
            (observation {key: (A, *shape) float32}, reward (A,), terminated (A,), truncated (A,), info).
            With ``auto_reset`` the observation of a finished agent is the first of its next episode.
        """
        return self.step_commands(self.commands_from_actions(actions), restart, restart_seeds)

    def step_commands(
        self,
        commands: FloatArray,
        restart: NDArray[np.int64] | None = None,
        restart_seeds: list[int | None] | None = None,
    ) -> tuple[dict[str, NDArray[np.float32]], FloatArray, BoolArray, BoolArray, StepInfo]:
        """:meth:`step` with robot commands (E, R, 2) in the world's kinematics (baselines such as ORCA)."""
        cfg = self.config
        st = self.world.state
        a_env, a_robot = self.agent_env, self.agent_robot
        for agent in sorted(self._pending_respawn):
            if self._respawn(agent):
                self._pending_respawn.discard(agent)
                self.goal_distance[agent] = self._goal_distance()[agent]
        active = st.robots.present[a_env, a_robot].copy()
        events = self.world.step(commands)
        goal_distance = self._goal_distance()
        hit_ped = events.robot_pedestrian[a_env, a_robot]
        hit_robot = events.robot_robot[a_env, a_robot]
        hit_obstacle = events.robot_obstacle[a_env, a_robot]
        collided = hit_ped | hit_robot | hit_obstacle
        arrived = events.robot_arrived[a_env, a_robot] & ~collided
        nearest = events.nearest_pedestrian_distance[a_env, a_robot]  # surface distance, for the metrics
        reward_distance = nearest if cfg.reward.distance == "surface" else self._nearest_centre_distance()
        if cfg.reward.robots_in_d_min:
            reward_distance = np.minimum(reward_distance, self._nearest_robot_distance(cfg.reward.distance))
        reward, terms = compute_reward(
            cfg.reward, self.goal_distance, goal_distance, arrived, collided, reward_distance
        )
        reward = np.where(active, reward, 0.0)
        for key in terms:
            terms[key] = np.where(active, terms[key], 0.0)
        self.episode_length += active
        self.episode_return += reward
        terminated = active & (arrived | collided)
        truncated = active & ~terminated & (self.episode_length >= cfg.max_episode_steps)
        self.scene_steps += 1
        expired = np.zeros(cfg.num_envs, bool)
        if cfg.robot_reset == "respawn" and cfg.scene_max_steps is not None:
            expired = self.scene_steps >= cfg.scene_max_steps
            truncated |= active & ~terminated & expired[a_env]
        done = terminated | truncated
        cut = truncated & (self.episode_length < cfg.max_episode_steps)
        strategy = st.pedestrians.strategy
        ped_hit = events.robot_pedestrian_index[a_env, a_robot]
        nearest_index = events.nearest_pedestrian_index[a_env, a_robot]
        info = StepInfo(
            active=active,
            terminated=terminated,
            truncated=truncated,
            arrived=arrived & active,
            collision_pedestrian=hit_ped & active,
            collision_robot=hit_robot & active,
            collision_obstacle=hit_obstacle & active,
            collided_pedestrian=np.where(active, ped_hit, -1),
            collided_strategy=_strategy_of(strategy, a_env, ped_hit),
            nearest_pedestrian_distance=nearest,
            nearest_pedestrian_strategy=_strategy_of(strategy, a_env, nearest_index),
            episode_return=np.where(done, self.episode_return, 0.0),
            episode_length=np.where(done, self.episode_length, 0),
            reward_terms=terms,
            events=events,
            cut=cut,
        )
        if restart is not None and len(restart):
            # Agents of restarting scenes start afresh there: nothing of theirs is parked afterwards.
            done = done & ~np.isin(a_env, restart)
        if not self.keep_final_observation:
            self._finish_episodes(done, expired)
        if restart is not None:
            self.restart_envs(restart, restart_seeds)
        self.goal_distance = self._goal_distance()
        observation = self.observe()
        if self.keep_final_observation:
            self._finish_episodes(done, expired)
        return observation, reward, terminated, truncated, info

    def _finish_episodes(self, done: BoolArray, expired: BoolArray) -> None:
        """Park or restart finished agents, and re-sample finished scenes."""
        cfg = self.config
        finished = np.nonzero(done)[0]
        park = np.zeros_like(self.world.state.robots.valid)
        park[self.agent_env[finished], self.agent_robot[finished]] = True
        if not self.auto_reset:
            self.world.park_robots(park)
            return
        if cfg.robot_reset == "park":
            self.world.park_robots(park)
            present = self.world.state.robots.present
            empty = np.nonzero(~present.any(axis=1))[0]
            self._reset_scenes(empty)
        else:
            self._reset_scenes(np.nonzero(expired)[0])
            for agent in finished:
                if expired[self.agent_env[agent]]:
                    continue
                if not self._respawn(int(agent)):
                    # No free spot now: the robot waits outside the scene and retries every step, so
                    # the other robots' running episodes are not cut short.
                    self._pending_respawn.add(int(agent))
                    lone = np.zeros_like(self.world.state.robots.valid)
                    lone[self.agent_env[agent], self.agent_robot[agent]] = True
                    self.world.park_robots(lone)
        self.episode_length[finished] = 0
        self.episode_return[finished] = 0.0

    def _nearest_robot_distance(self, kind: str) -> FloatArray:
        """(A,) m: each agent's distance to the nearest other robot present in its scene, between
        centres (``kind="center"``) or surfaces (inf: none)."""
        r = self.world.state.robots
        delta = r.position[:, :, None, :] - r.position[:, None, :, :]  # (E, R, R, 2)
        distance = np.linalg.norm(delta, axis=-1)
        if kind == "surface":
            distance = distance - r.radius[:, :, None] - r.radius[:, None, :]
        others = r.present[:, :, None] & r.present[:, None, :] & ~np.eye(r.count, dtype=bool)[None]
        nearest: FloatArray = np.where(others, distance, np.inf).min(axis=-1, initial=np.inf)
        per_agent: FloatArray = nearest[self.agent_env, self.agent_robot]
        return per_agent

    def _nearest_centre_distance(self) -> FloatArray:
        """(A,) m: each agent's distance to the nearest valid pedestrian's centre (inf: none), from the
        neighbour index (a surface distance with both radii zero)."""
        st = self.world.state
        r, p = st.robots, st.pedestrians
        distance, _ = st.neighbor_index().nearest(
            r.position, np.zeros(r.radius.shape), r.valid, p.position, np.zeros(p.radius.shape), p.valid
        )
        nearest: FloatArray = distance[self.agent_env, self.agent_robot]
        return nearest

    def observe(self) -> dict[str, NDArray[np.float32]]:
        """Every sensor's observation for every agent: {key: (A, *shape) float32}; zeros for parked robots."""
        st = self.world.state
        ctx = self.world.context
        present = st.robots.present[self.agent_env, self.agent_robot]
        out: dict[str, NDArray[np.float32]] = {}
        for sensor in self.sensors:
            spec = self.observation_specs[sensor.spec().key]
            batch = np.asarray(sensor.observe(st, ctx))
            expected = (self.config.num_envs, st.robots.count, *spec.shape)
            if batch.shape != expected:
                raise ConfigError(f"sensor {sensor.name!r} returned shape {batch.shape}, expected {expected}")
            if self._dense_agents:
                per_agent = batch.reshape(self.num_agents, *spec.shape).astype(np.float32, copy=False)
            else:
                per_agent = batch[self.agent_env, self.agent_robot].astype(np.float32, copy=False)
            if not present.all():
                per_agent = per_agent.copy()  # never write into an array a sensor may keep
                per_agent[~present] = 0.0
            out[spec.key] = per_agent
        return out

    @property
    def strategy_names(self) -> list[str]:
        """Strategy names; ``StepInfo.collided_strategy`` indexes this list."""
        return self.world.state.strategy_names

    def group_labels(self) -> list[str]:
        """A label per group (``"random/orca"``)."""
        return [g.label for g in self.config.groups]

    def sensor_debug(self) -> Mapping[str, Any]:
        """Debug arrays of all sensors, keyed ``"<sensor>/<name>"``."""
        merged: dict[str, Any] = {}
        for sensor in self.sensors:
            for key, value in sensor.debug_info().items():
                merged[f"{sensor.name}/{key}"] = value
        return merged


def _strategy_of(
    strategy: NDArray[np.int64], agent_env: NDArray[np.int64], index: NDArray[np.int64]
) -> NDArray[np.int64]:
    """Strategy index of pedestrian ``index[a]`` of each agent's environment; -1 where index is -1."""
    if strategy.shape[1] == 0:
        return np.full(index.shape, -1, np.int64)
    return np.where(index >= 0, strategy[agent_env, np.maximum(index, 0)], -1)


def _is_scenario_file(name: str) -> bool:
    return name.endswith((".yaml", ".yml")) or Path(name).is_file()
