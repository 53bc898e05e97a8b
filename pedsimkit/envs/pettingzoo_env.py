"""A PettingZoo ``ParallelEnv`` for scenes with several robots: each robot is an agent.

    from pedsimkit.envs.pettingzoo_env import CrowdNavParallelEnv
    env = CrowdNavParallelEnv(scenario="random", behavior="sfm")     # the paper's two-robot scene
    observations, infos = env.reset(seed=0)                          # {"robot_0": {...}, "robot_1": {...}}
    while env.agents:
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)

One scene of :class:`~pedsimkit.envs.batched.CrowdNavVecEnv`; every robot of it is an agent
``robot_<slot>`` with the single env's observation and action spaces. A robot whose episode ends
(arrival, collision: terminated; time-out: truncated) gets its last observation in that step and then
leaves the scene (it is no longer seen, hit or in ``agents``), as in PettingZoo's convention that
finished agents are removed; the episode is over when ``agents`` is empty. Needs the ``rl`` extra
(``pip install pedsimkit[rl]``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from pedsimkit.envs.batched import CrowdNavVecEnv
from pedsimkit.envs.gym_env import (
    available_render_modes,
    check_render_mode,
    draw_frame,
    make_env_config,
    single_spaces,
)
from pedsimkit.envs.render import FramePresenter, TopDownRenderer

__all__ = ["CrowdNavParallelEnv"]

AgentObservation = dict[str, np.ndarray]


class CrowdNavParallelEnv(ParallelEnv[str, AgentObservation, Any]):  # type: ignore[misc]  # pettingzoo is untyped (Any)
    """The robots of one scene as PettingZoo agents (see the module docstring).

    Args:
        scenario: a generated scenario (``random``, ``circular`` with 2 robots, ``robots-circular``
            with 5) or a scenario file.
        behavior, sensors, action: as for :class:`~pedsimkit.envs.gym_env.CrowdNavEnv`.
        scenario_params: overrides of :class:`pedsimkit.core.scenarios.ScenarioParams` (``robots``
            sets the number of agents of a generated scenario).
        render_mode, render_size, render_maps: as for the single env (the maps of ``robot_0``).
        config: further :class:`~pedsimkit.envs.config.EnvConfig` fields.

    Attributes:
        possible_agents: ``["robot_0", "robot_1", ...]``.
        agents: the robots still in their episode.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 - PettingZoo's documented class attribute
        "name": "pedsimkit_crowdnav_v0",
        "render_modes": ["rgb_array", "human"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: str = "random",
        behavior: str | dict[str, float] = "orca",
        sensors: dict[str, dict[str, Any]] | None = None,
        action: str = "discrete",
        scenario_params: dict[str, Any] | None = None,
        render_mode: str | None = None,
        render_size: int = 400,
        render_maps: bool = True,
        **config: Any,
    ) -> None:
        check_render_mode(render_mode)
        self.config = make_env_config(1, scenario, behavior, sensors, action, scenario_params, config, one_robot=False)
        self.env = CrowdNavVecEnv(self.config, auto_reset=False, keep_final_observation=True)
        self.possible_agents = [f"robot_{slot}" for slot in self.env.agent_robot.tolist()]
        self.agents: list[str] = []
        self._observation_space, self._action_space = single_spaces(self.env)
        self.observation_spaces = dict.fromkeys(self.possible_agents, self._observation_space)
        self.action_spaces = dict.fromkeys(self.possible_agents, self._action_space)
        self.render_mode = render_mode
        self.metadata = {
            **self.metadata,
            "render_modes": available_render_modes(),
            "render_fps": 1.0 / self.config.world.dt,
        }
        self._renderer = TopDownRenderer(render_size, render_maps)
        self._presenter = FramePresenter(render_mode, self.metadata["render_fps"])
        self._np_random: np.random.Generator | None = None
        self._observation: dict[str, np.ndarray] | None = None
        self._index = {agent: i for i, agent in enumerate(self.possible_agents)}

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        """The Dict observation space of every robot (one shared object)."""
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space[Any]:
        """``Discrete(28)`` or ``Box`` (v m/s, w rad/s), one shared object."""
        return self.action_spaces[agent]

    def _per_agent(self, observation: dict[str, np.ndarray], agents: list[str]) -> dict[str, AgentObservation]:
        return {
            agent: {key: value[self._index[agent]].copy() for key, value in observation.items()} for agent in agents
        }

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, AgentObservation], dict[str, dict[str, Any]]]:
        """A new scene; with ``seed`` the scene stream restarts from it, without it continues."""
        if seed is not None or self._np_random is None:
            self._np_random, _ = seeding.np_random(seed)
        scene_seed = int(self._np_random.integers(0, 2**63 - 1))
        self.env.restart_envs(np.array([0]), [scene_seed])
        self.agents = list(self.possible_agents)
        self._observation = self.env.observe()
        if self.render_mode == "human":
            self.render()
        scene = self.env.world.scenes[0].name
        return self._per_agent(self._observation, self.agents), {agent: {"scene": scene} for agent in self.agents}

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[
        dict[str, AgentObservation],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """Step the scene with one action per agent still in ``agents``.

        Returns:
            (observations, rewards, terminations, truncations, infos), each keyed by the agents that
            were live before this step; finished agents leave ``agents`` afterwards.
        """
        if not self.agents:
            raise RuntimeError("the episode has ended (no agents left): call reset()")
        missing = [agent for agent in self.agents if agent not in actions]
        if missing:
            raise ValueError(f"no action for live agents {missing}")
        stand_still = 0 if self.config.action == "discrete" else np.zeros(2)
        per_agent = [
            actions.get(agent, stand_still) if agent in self.agents else stand_still for agent in self.possible_agents
        ]
        if self.config.action == "discrete":
            batch = np.array([int(np.asarray(a).reshape(-1)[0]) for a in per_agent], dtype=np.int64)
        else:
            batch = np.stack([np.asarray(a, dtype=np.float64).reshape(2) for a in per_agent])
        observation, reward, terminated, truncated, info = self.env.step(batch)
        self._observation = observation
        live = list(self.agents)
        index = [self._index[agent] for agent in live]
        observations = self._per_agent(observation, live)
        rewards = {agent: float(reward[i]) for agent, i in zip(live, index, strict=True)}
        terminations = {agent: bool(terminated[i]) for agent, i in zip(live, index, strict=True)}
        truncations = {agent: bool(truncated[i]) for agent, i in zip(live, index, strict=True)}
        infos = {
            agent: {
                "arrived": bool(info.arrived[i]),
                "collision_pedestrian": bool(info.collision_pedestrian[i]),
                "collision_robot": bool(info.collision_robot[i]),
                "collision_obstacle": bool(info.collision_obstacle[i]),
                "nearest_pedestrian_distance": float(info.nearest_pedestrian_distance[i]),
            }
            for agent, i in zip(live, index, strict=True)
        }
        self.agents = [agent for agent in live if not (terminations[agent] or truncations[agent])]
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        """``"rgb_array"``: the scene's frame (H, W, 3) uint8 RGB with ``robot_0``'s maps; ``"human"``: show it."""
        if self.render_mode is None:
            return None
        maps = None if self._observation is None else {k: v[0] for k, v in self._observation.items()}
        frame = draw_frame(self._renderer, self.env, 0, maps, self._observation_space)
        return self._presenter.present(frame)

    def close(self) -> None:
        self._presenter.close()
