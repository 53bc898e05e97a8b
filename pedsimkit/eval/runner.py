"""Batched evaluation of a policy on a scenario with a fixed list of scene seeds.

Scene ``k`` of a scenario is drawn from ``default_rng([seed, k])`` (its world stream from
``default_rng([seed, k, 1])``), whatever the batch size, so results do not depend on how many
environments run at once. Every robot's first episode in a scene counts; a robot that finishes
leaves the scene (``park``), and an environment takes the next scene once all its robots are done.
"""

from __future__ import annotations

import contextlib
import math
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pedsimkit.core.behavior_choice import parse_plugin_call
from pedsimkit.core.plugins import get_registry
from pedsimkit.core.policy import Policy, PolicySpec, check_policy_spec
from pedsimkit.core.scenarios import SCENARIOS, BehaviorChoice, make_scene
from pedsimkit.core.scene import Scene
from pedsimkit.core.world import WorldConfig
from pedsimkit.envs.batched import CrowdNavVecEnv, StepInfo
from pedsimkit.envs.config import DEFAULT_SENSORS, EnvConfig, EnvGroup
from pedsimkit.errors import ConfigError, PluginError, did_you_mean
from pedsimkit.eval._tracking import EpisodeTracker
from pedsimkit.eval.metrics import EpisodeRecord, episode_outcome

__all__ = [
    "EVAL_SCENARIOS",
    "EvalScenario",
    "check_env_matches",
    "evaluate",
    "resolve_policy",
    "resolve_scenario",
    "trained_env",
]


@dataclass(frozen=True)
class EvalScenario:
    """A named evaluation scenario: a generated scenario and the pedestrians' strategy (or mixture)."""

    name: str
    scenario: str
    behavior: BehaviorChoice
    description: str
    behavior_params: dict[str, dict[str, Any]] = field(default_factory=dict, hash=False)
    """Parameters per strategy (``--behavior 'sfm(social_factor=3)'``), over the strategies' defaults."""


EVAL_SCENARIOS: dict[str, EvalScenario] = {
    s.name: s
    for s in [
        EvalScenario("random-orca", "random", "orca", "paper: random scenario with ORCA pedestrians"),
        EvalScenario("random-sfm", "random", "sfm", "paper: random scenario with SFM pedestrians"),
        EvalScenario("circular-orca", "circular", "orca", "paper: circular scenario with ORCA pedestrians"),
        EvalScenario("circular-sfm", "circular", "sfm", "paper: circular scenario with SFM pedestrians"),
        EvalScenario("robots-circular", "robots-circular", "orca", "paper: PPO-circular, 5 robots, no pedestrians"),
        EvalScenario(
            "random-mixed", "random", {"orca": 0.5, "sfm": 0.5}, "random scenario, each pedestrian ORCA or SFM"
        ),
        EvalScenario(
            "random-constant-velocity",
            "random",
            "constant-velocity",
            "random scenario, pedestrians walk straight and ignore the robot",
        ),
    ]
}
"""The fixed evaluation scenarios (``pedsimkit evaluate --scenario NAME``)."""


def resolve_scenario(name: str, behavior: BehaviorChoice | None) -> EvalScenario:
    """An evaluation scenario by name, or a generated scenario with ``behavior`` (default ``orca``)."""
    if name in EVAL_SCENARIOS:
        preset = EVAL_SCENARIOS[name]
        if behavior is None:
            return preset
        label = behavior if isinstance(behavior, str) else "+".join(behavior)
        return EvalScenario(f"{preset.scenario}-{label}", preset.scenario, behavior, f"{preset.scenario} with {label}")
    if name in SCENARIOS:
        chosen = behavior if behavior is not None else "orca"
        label = chosen if isinstance(chosen, str) else "+".join(chosen)
        return EvalScenario(f"{name}-{label}", name, chosen, f"{name} with {label}")
    known = sorted(EVAL_SCENARIOS) + sorted(set(SCENARIOS) - set(EVAL_SCENARIOS))
    raise ConfigError(f"scenario: unknown scenario {name!r}{did_you_mean(name, known)}; known: {', '.join(known)}")


def resolve_policy(text: str) -> Policy:
    """A checkpoint / policy file path, or a registered policy plug-in by name (``orca``), with
    parameters if it takes any (``lookahead-unicycle(switch_time=1.0)``,
    ``ppo(checkpoint=policy.pt, shield_horizon=0.3)``)."""
    registry = get_registry()
    path = Path(text)
    if path.suffix == ".pt" or path.exists():
        if not path.exists():
            raise ConfigError(f"{path}: policy checkpoint not found")
        return registry.policy("ppo", {"checkpoint": str(path)})
    name, params = parse_plugin_call(text, "policy")
    if name == "ppo" and "checkpoint" not in params:
        raise ConfigError("policy 'ppo' needs a checkpoint: pass the path of a .pt file or ppo(checkpoint=PATH, ...)")
    return registry.policy(name, params)


def _env_config(
    spec: PolicySpec, scenario: EvalScenario, batch: int, max_steps: int, scenario_params: dict[str, Any] | None
) -> EnvConfig:
    """The evaluation environments for a policy: its training env's sensors, world and reward when it
    was trained (without the pedestrian map unless it reads one), robots of its kinematics, parked
    when done."""
    base = trained_env(spec)
    if base is not None:
        sensors = (
            base.sensors
            if base.sensors != DEFAULT_SENSORS or "ped_map" in spec.observation_keys
            else {k: v for k, v in base.sensors.items() if k != "ped-map"}
        )
        world = base.world
        reward = base.reward
    else:
        sensors = {} if not spec.observations else dict(DEFAULT_SENSORS)
        world = WorldConfig()
        reward = EnvConfig().reward
    world = world.model_copy(update={"kinematics": spec.kinematics})
    return EnvConfig(
        groups=[
            EnvGroup(
                scenario=scenario.scenario,
                behavior=scenario.behavior,
                count=batch,
                scenario_params=dict(scenario_params or {}),
            )
        ],
        world=world,
        sensors=sensors,
        behavior_params=scenario.behavior_params,
        reward=reward,
        max_episode_steps=max_steps,
        robot_reset="park",
        scene_max_steps=None,
    )


def trained_env(spec: PolicySpec) -> EnvConfig | None:
    """The environment configuration a policy was trained in (``spec.trained_env`` validated), or None."""
    return None if spec.trained_env is None else EnvConfig.model_validate(spec.trained_env)


def check_env_matches(policy: Policy, spec: PolicySpec, env: CrowdNavVecEnv) -> None:
    """Refuse to run ``policy`` in ``env`` unless the env produces every observation its spec lists,
    in the listed per-robot shape, and drives robots of its kinematics.

    Raises:
        PluginError: naming the policy, the observation and both shapes (or the kinematics).
    """
    who = f"policy {policy.name!r}" + (f" ({spec.source})" if spec.source else "")
    produced = {key: tuple(s.shape) for key, s in env.observation_specs.items()}
    for wanted in spec.observations:
        have = produced.get(wanted.key)
        if have is None:
            raise PluginError(
                f"{who} reads observation {wanted.key!r}, which the environment does not produce "
                f"(it produces {', '.join(produced) or 'none'})",
                plugin=policy.name,
            )
        if have != wanted.shape:
            raise PluginError(
                f"{who} reads {wanted.key!r} of shape {wanted.shape}, the environment gives {have}",
                plugin=policy.name,
            )
    if env.world.config.kinematics != spec.kinematics:
        raise PluginError(
            f"{who} commands {spec.kinematics} robots, the environment has {env.world.config.kinematics} ones",
            plugin=policy.name,
        )


@contextlib.contextmanager
def _one_torch_thread() -> Iterator[None]:
    """Policies see 64-128 observations a step: one torch thread is fastest (and far faster on a busy CPU)."""
    torch = sys.modules.get("torch")
    if torch is None:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _scene_streams(seed: int, index: int) -> tuple[np.random.Generator, np.random.Generator]:
    return np.random.default_rng([seed, index]), np.random.default_rng([seed, index, 1])


StepCallback = Callable[[CrowdNavVecEnv, dict[str, np.ndarray], np.ndarray, StepInfo], None]


@_one_torch_thread()
def evaluate(
    policy: Policy,
    scenario: EvalScenario,
    episodes: int = 500,
    seed: int = 0,
    batch: int = 64,
    max_steps: int = 200,
    scenario_params: dict[str, Any] | None = None,
    policy_label: str = "",
    on_step: StepCallback | None = None,
) -> list[EpisodeRecord]:
    """Run ``episodes`` robot episodes of ``scenario`` and return one record per episode.

    Args:
        policy: any policy plug-in; its :meth:`~pedsimkit.core.policy.Policy.spec` decides the
            robots' kinematics, sensors and world (a holonomic one, ORCA, gets holonomic robots).
        scenario: what to run (see :data:`EVAL_SCENARIOS`).
        episodes: robot episodes to collect (scenes x robots per scene, the last scene partly).
        seed: base seed of the scene list.
        batch: environments stepped together.
        max_steps: time-out, steps.
        on_step: called after every batched step with (env, observation, commands, info).

    Raises:
        ConfigError: ``episodes`` < 1, or a scenario without robots.
        PluginError: the policy's spec is malformed or does not match the environment.
    """
    if episodes < 1:
        raise ConfigError(f"episodes: must be >= 1, got {episodes}")
    spec = check_policy_spec(policy)
    scenes = _SceneList(scenario, seed, scenario_params, episodes)
    num_envs = max(1, min(batch, scenes.needed))
    env = CrowdNavVecEnv(_env_config(spec, scenario, num_envs, max_steps, scenario_params), auto_reset=False)
    check_env_matches(policy, spec, env)
    run = _EvaluationRun(env, scenes, policy_label)
    observation = run.start()
    while run.any_scene_running():
        commands = _commands(policy, env, observation)
        acted_on = observation
        observation, info = run.step(commands)
        if on_step is not None:
            on_step(env, acted_on, commands, info)
        run.record_finished_episodes(info)
        observation = run.next_scenes(observation)
    return sorted(run.records, key=lambda rec: (rec.seed, rec.robot))


@dataclass
class _SceneList:
    """The fixed scene list of an evaluation: scene ``k`` from ``default_rng([seed, k])``."""

    scenario: EvalScenario
    seed: int
    scenario_params: dict[str, Any] | None
    episodes: int
    robots: int = field(init=False)
    """robots per scene (every scene of a generated scenario has the same number)."""
    needed: int = field(init=False)
    """scenes to run for ``episodes`` robot episodes."""

    def __post_init__(self) -> None:
        probe = self.make(0)[0]
        self.robots = len(probe.robots)
        if self.robots == 0:
            raise ConfigError(f"scenario {self.scenario.name!r} has no robot to evaluate")
        self.needed = math.ceil(self.episodes / self.robots)

    def make(self, index: int) -> tuple[Scene, np.random.Generator]:
        """Scene ``index`` and its world stream."""
        scene_rng, world_rng = _scene_streams(self.seed, index)
        return make_scene(self.scenario.scenario, scene_rng, self.scenario.behavior, self.scenario_params), world_rng


class _EvaluationRun:
    """The state of one evaluation: which scene each environment runs, the robots' running episode
    sums, and the records so far. :func:`evaluate` drives it step by step."""

    def __init__(self, env: CrowdNavVecEnv, scenes: _SceneList, policy_label: str) -> None:
        self.env, self.scenes, self.policy_label = env, scenes, policy_label
        world = env.world.config
        self.dt, self.max_speed, self.tolerance = world.dt, world.max_linear_speed, world.robot_goal_tolerance
        self.holonomic = world.kinematics == "holonomic"
        self.scene_of_env = np.full(env.config.num_envs, -1)  # (E,) scene index, -1 once an env is done
        self.next_scene = 0
        self.tracker = EpisodeTracker(np.zeros(env.num_agents))
        self.nearest_strategy = np.full(env.num_agents, -1)  # (A,) strategy of the closest pedestrian so far
        self.records: list[EpisodeRecord] = []

    def start(self) -> dict[str, np.ndarray]:
        """Load the first scene into every environment; the first observation {key: (A, ...)}."""
        self._load(list(range(len(self.scene_of_env))))
        return self._observe()

    def any_scene_running(self) -> bool:
        return bool((self.scene_of_env >= 0).any())

    def step(self, commands: np.ndarray) -> tuple[dict[str, np.ndarray], StepInfo]:
        """One world step with (E, R, 2) ``commands``; folds its motion into the episode sums."""
        env, r = self.env, self.env.world.state.robots
        before = r.position[env.agent_env, env.agent_robot].copy()
        observation, _, _, _, info = env.step_commands(commands)  # the sensors run once per step
        moved = r.position[env.agent_env, env.agent_robot] - before
        angular = r.angular[env.agent_env, env.agent_robot]
        closer = self.tracker.add_step(
            info.active, moved, angular, env.episode_length, info.nearest_pedestrian_distance
        )
        self.nearest_strategy[closer] = info.nearest_pedestrian_strategy[closer]
        return observation, info

    def record_finished_episodes(self, info: StepInfo) -> None:
        """An :class:`EpisodeRecord` for every robot whose episode ended this step (up to ``episodes``)."""
        env, names = self.env, self.env.strategy_names
        for agent in (int(a) for a in np.nonzero(info.done)[0]):
            e, robot = int(env.agent_env[agent]), int(env.agent_robot[agent])
            scene = int(self.scene_of_env[e])
            if scene * self.scenes.robots + robot >= self.scenes.episodes:
                continue
            hit = int(info.collided_strategy[agent])
            involved = hit if hit >= 0 else int(self.nearest_strategy[agent])
            length = int(info.episode_length[agent])
            self.records.append(
                EpisodeRecord(
                    scenario=self.scenes.scenario.name,
                    seed=scene,
                    robot=robot,
                    outcome=episode_outcome(info, agent),
                    steps=length,
                    time=length * self.dt,
                    **self.tracker.record_fields(agent, length, self.holonomic),
                    involved_strategy=names[involved] if involved >= 0 else "",
                    episode_return=float(info.episode_return[agent]),
                    policy=self.policy_label,
                )
            )

    def next_scenes(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Give every environment whose robots are all done the next scene of the list, or retire it
        when the list is used up; the observation to act on next."""
        present = self.env.world.state.robots.present
        finished = [e for e in range(len(self.scene_of_env)) if self.scene_of_env[e] >= 0 and not present[e].any()]
        if not finished:
            return observation
        more = finished[: max(0, self.scenes.needed - self.next_scene)]
        for e in finished[len(more) :]:
            self.scene_of_env[e] = -1
        if not more:
            return observation
        self._load(more)
        return self._observe()

    def _load(self, envs: list[int]) -> None:
        scenes, rngs = [], []
        for e in envs:
            scene, world_rng = self.scenes.make(self.next_scene)
            scenes.append(scene)
            rngs.append(world_rng)
            self.scene_of_env[e] = self.next_scene
            self.next_scene += 1
        self.env.load_scenes(np.asarray(envs, dtype=np.int64), scenes, rngs)
        self._restart_episodes(np.isin(self.env.agent_env, envs))

    def _restart_episodes(self, agents: np.ndarray) -> None:
        env, r = self.env, self.env.world.state.robots
        self.nearest_strategy[agents] = -1
        # Arrival counts within the goal tolerance, so the straight drive is that much shorter.
        distance = np.linalg.norm(r.goal - r.position, axis=-1)[env.agent_env, env.agent_robot]
        self.tracker.restart(agents, np.maximum(distance - self.tolerance, 0.0) / self.max_speed)

    def _observe(self) -> dict[str, np.ndarray]:
        return self.env.observe() if self.env.sensors else {}


def _commands(policy: Policy, env: CrowdNavVecEnv, observation: dict[str, np.ndarray]) -> np.ndarray:
    """The policy's (E, R, 2) commands for the per-agent observation {key: (A, ...)}, reshaped to (E, R, ...)."""
    num_envs, robots = env.config.num_envs, env.world.state.robots.count
    per_robot = {k: v.reshape(num_envs, robots, *v.shape[1:]) for k, v in observation.items()}
    return np.asarray(policy.act(per_robot, env.world.state), dtype=np.float64)
