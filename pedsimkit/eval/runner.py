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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pedsimkit.core.plugins import get_registry
from pedsimkit.core.policy import Policy
from pedsimkit.core.scenarios import BehaviorChoice, make_scene
from pedsimkit.core.world import WorldConfig
from pedsimkit.envs.batched import CrowdNavVecEnv, StepInfo
from pedsimkit.envs.config import DEFAULT_SENSORS, EnvConfig, EnvGroup
from pedsimkit.errors import ConfigError, did_you_mean
from pedsimkit.eval._tracking import EpisodeTracker
from pedsimkit.eval.metrics import EpisodeRecord, episode_outcome

__all__ = ["EVAL_SCENARIOS", "EvalScenario", "evaluate", "resolve_policy", "resolve_scenario"]


@dataclass(frozen=True)
class EvalScenario:
    """A named evaluation scenario: a generated scenario and the pedestrians' strategy (or mixture)."""

    name: str
    scenario: str
    behavior: BehaviorChoice
    description: str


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
    from pedsimkit.core.scenarios import SCENARIOS

    if name in SCENARIOS:
        chosen = behavior if behavior is not None else "orca"
        label = chosen if isinstance(chosen, str) else "+".join(chosen)
        return EvalScenario(f"{name}-{label}", name, chosen, f"{name} with {label}")
    known = sorted(EVAL_SCENARIOS) + sorted(set(SCENARIOS) - set(EVAL_SCENARIOS))
    raise ConfigError(f"--scenario: unknown scenario {name!r}{did_you_mean(name, known)}; known: {', '.join(known)}")


def resolve_policy(text: str) -> Policy:
    """A checkpoint / policy file path, or the name of a registered policy plug-in (``orca``)."""
    registry = get_registry()
    path = Path(text)
    if path.suffix == ".pt" or path.exists():
        if not path.exists():
            raise ConfigError(f"{path}: policy checkpoint not found")
        return registry.policy("ppo", {"checkpoint": str(path)})
    if text == "ppo":
        raise ConfigError("policy 'ppo' needs a checkpoint: pass the path of a .pt file")
    return registry.policy(text)


def _env_config(
    policy: Policy, scenario: EvalScenario, batch: int, max_steps: int, scenario_params: dict[str, Any] | None
) -> EnvConfig:
    loaded = getattr(policy, "loaded", None)
    if loaded is not None:
        base = loaded.config.env
        sensors = (
            base.sensors
            if base.sensors != DEFAULT_SENSORS or "ped_map" in loaded.groups
            else {k: v for k, v in base.sensors.items() if k != "ped-map"}
        )
        world = base.world
        reward = base.reward
    else:
        sensors = {} if policy.uses_world_state else dict(DEFAULT_SENSORS)
        world = WorldConfig()
        reward = EnvConfig().reward
    world = world.model_copy(update={"kinematics": policy.kinematics})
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
        reward=reward,
        max_episode_steps=max_steps,
        robot_reset="park",
        scene_max_steps=None,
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
        policy: any policy plug-in; a holonomic one (ORCA) gets holonomic robots.
        scenario: what to run (see :data:`EVAL_SCENARIOS`).
        episodes: robot episodes to collect (scenes x robots per scene, the last scene partly).
        seed: base seed of the scene list.
        batch: environments stepped together.
        max_steps: time-out, steps.
        on_step: called after every batched step with (env, observation, commands, info).
    """
    if episodes < 1:
        raise ConfigError(f"--episodes: must be >= 1, got {episodes}")
    probe = make_scene(scenario.scenario, _scene_streams(seed, 0)[0], scenario.behavior, scenario_params)
    robots = len(probe.robots)
    if robots == 0:
        raise ConfigError(f"scenario {scenario.name!r} has no robot to evaluate")
    scenes_needed = math.ceil(episodes / robots)
    num_envs = max(1, min(batch, scenes_needed))
    env = CrowdNavVecEnv(_env_config(policy, scenario, num_envs, max_steps, scenario_params), auto_reset=False)
    world = env.world
    dt = world.config.dt
    max_speed = world.config.max_linear_speed
    tolerance = world.config.robot_goal_tolerance
    num_agents = env.num_agents
    scene_of_env = np.full(num_envs, -1)
    next_scene = 0

    def load(envs: list[int]) -> None:
        nonlocal next_scene
        scenes, rngs = [], []
        for e in envs:
            scene_rng, world_rng = _scene_streams(seed, next_scene)
            scenes.append(make_scene(scenario.scenario, scene_rng, scenario.behavior, scenario_params))
            rngs.append(world_rng)
            scene_of_env[e] = next_scene
            next_scene += 1
        env.load_scenes(np.asarray(envs, dtype=np.int64), scenes, rngs)
        reset_trackers(np.isin(env.agent_env, envs))

    tracker = EpisodeTracker(np.zeros(num_agents))
    min_strategy = np.full(num_agents, -1)

    def reset_trackers(agents: np.ndarray) -> None:
        r = world.state.robots
        min_strategy[agents] = -1
        # Arrival counts within the goal tolerance, so the straight drive is that much shorter.
        distance = np.linalg.norm(r.goal - r.position, axis=-1)[env.agent_env, env.agent_robot]
        tracker.restart(agents, np.maximum(distance - tolerance, 0.0) / max_speed)

    load(list(range(num_envs)))
    records: list[EpisodeRecord] = []
    holonomic = world.config.kinematics == "holonomic"
    names = env.strategy_names
    observation = env.observe() if env.sensors else {}
    while True:
        live = scene_of_env >= 0
        if not live.any():
            break
        r_count = world.state.robots.count
        per_env = {k: v.reshape(num_envs, r_count, *v.shape[1:]) for k, v in observation.items()}
        commands = np.asarray(policy.act(per_env, world.state), dtype=np.float64)
        r = world.state.robots
        before = r.position[env.agent_env, env.agent_robot].copy()
        acted_on = observation
        observation, _, _, _, info = env.step_commands(commands)  # the sensors run once per step
        after = r.position[env.agent_env, env.agent_robot]
        w = r.angular[env.agent_env, env.agent_robot]
        closer = tracker.add_step(info.active, after - before, w, env.episode_length, info.nearest_pedestrian_distance)
        min_strategy[closer] = info.nearest_pedestrian_strategy[closer]
        if on_step is not None:
            on_step(env, acted_on, commands, info)
        for agent in np.nonzero(info.done)[0]:
            e, robot = int(env.agent_env[agent]), int(env.agent_robot[agent])
            index = int(scene_of_env[e]) * robots + robot
            if index >= episodes:
                continue
            outcome = episode_outcome(info, agent)
            hit = int(info.collided_strategy[agent])
            involved = hit if hit >= 0 else int(min_strategy[agent])
            length = int(info.episode_length[agent])
            records.append(
                EpisodeRecord(
                    scenario=scenario.name,
                    seed=int(scene_of_env[e]),
                    robot=robot,
                    outcome=outcome,
                    steps=length,
                    time=length * dt,
                    **tracker.record_fields(agent, length, holonomic),
                    involved_strategy=names[involved] if involved >= 0 else "",
                    episode_return=float(info.episode_return[agent]),
                    policy=policy_label,
                )
            )
        finished = [e for e in range(num_envs) if scene_of_env[e] >= 0 and not world.state.robots.present[e].any()]
        if finished:
            more = [e for e in finished if next_scene < scenes_needed][: max(0, scenes_needed - next_scene)]
            for e in finished:
                if e not in more:
                    scene_of_env[e] = -1
            if more:
                load(more)
                if env.sensors:
                    observation = env.observe()
    records.sort(key=lambda rec: (rec.seed, rec.robot))
    return records
