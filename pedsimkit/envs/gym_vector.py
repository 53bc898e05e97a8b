"""A native Gymnasium vector env: ``num_envs`` one-robot scenes stepped as one numpy batch.

    import gymnasium, pedsimkit
    envs = gymnasium.make_vec("pedsimkit/CrowdNav-v0", num_envs=64, scenario="random", behavior="sfm")
    obs, infos = envs.reset(seed=0)            # {"sensor_map": (64, 1, 48, 48), "ped_map": ..., "goal": (64, 3)}
    obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())

This is the id's ``vector_entry_point``: one :class:`~pedsimkit.envs.batched.CrowdNavVecEnv` in this
process (numba kernels, one sensor pass per step, no sub-processes). Sub-environment ``i`` behaves
exactly as ``gymnasium.make("pedsimkit/CrowdNav-v0", ...)`` would inside Gymnasium's
``SyncVectorEnv``: the same seeds (``reset(seed=s)`` gives it ``s + i``) give the same scenes,
observations, rewards and infos, in each of Gymnasium's three autoreset modes
(``autoreset_mode=``, declared in ``metadata["autoreset_mode"]``):

- ``NEXT_STEP`` (default): the step that ends an episode returns its last observation; the next
  ``step`` ignores that sub-environment's action and returns the first observation of a new
  episode with reward 0 (the scene restarts after the others have moved, so no second sensor pass).
- ``SAME_STEP``: the ending step returns the new episode's first observation and puts the last one
  in ``infos["final_obs"]`` (an object array of per-environment dicts) and that step's infos in
  ``infos["final_info"]``; costs a second sensor pass on steps where an episode ends.
- ``DISABLED``: finished sub-environments wait for ``reset(options={"reset_mask": mask})``.

Infos are dicts of arrays with a ``"_key"`` boolean mask per key (Gymnasium's vector convention).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from pedsimkit.envs.batched import CrowdNavVecEnv, StepInfo
from pedsimkit.envs.gym_env import (
    RENDER_MODES,
    STAND_STILL_INDEX,
    available_render_modes,
    check_render_mode,
    draw_frame,
    make_env_config,
    single_spaces,
)
from pedsimkit.envs.render import FramePresenter, TopDownRenderer, tile_frames

__all__ = ["CrowdNavVectorEnv"]

Observation = dict[str, NDArray[np.float32]]

_STEP_INFO_KEYS = ("arrived", "collision_pedestrian", "collision_robot", "collision_obstacle")


class CrowdNavVectorEnv(VectorEnv[Observation, NDArray[Any], NDArray[Any]]):
    """``num_envs`` sub-environments of ``pedsimkit/CrowdNav-v0`` in one batch (module docstring).

    Args:
        num_envs: E, the number of sub-environments (one controlled robot each).
        scenario, behavior, sensors, action, scenario_params: as for
            :class:`~pedsimkit.envs.gym_env.CrowdNavEnv`.
        autoreset_mode: an :class:`gymnasium.vector.AutoresetMode` or its value (``"NextStep"``,
            ``"SameStep"``, ``"Disabled"``).
        render_mode: ``"rgb_array"`` (:meth:`render` returns a tuple of E frames) or ``"human"`` (a
            window with the first ``render_envs`` frames tiled).
        render_size, render_maps: frame size and map strip, as for the single env.
        render_envs: how many sub-environments the ``"human"`` window shows.
        config: further :class:`~pedsimkit.envs.config.EnvConfig` fields.

    Attributes:
        single_observation_space: Dict of ``sensor_map`` (1, 48, 48), ``ped_map`` (3, 48, 48),
            ``goal`` (3,) with the default sensors.
        observation_space: the same keys batched: (E, ...).
        single_action_space: ``Discrete(28)`` or ``Box`` (v m/s, w rad/s).
        action_space: ``MultiDiscrete([28] * E)`` or ``Box`` (E, 2).
        env: the underlying :class:`CrowdNavVecEnv`.
    """

    metadata: dict[str, Any] = {"render_modes": RENDER_MODES, "render_fps": 10}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str = "random",
        behavior: str | dict[str, float] = "orca",
        sensors: dict[str, dict[str, Any]] | None = None,
        action: str = "discrete",
        scenario_params: dict[str, Any] | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        render_size: int = 400,
        render_maps: bool = True,
        render_envs: int = 4,
        **config: Any,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        check_render_mode(render_mode)
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self.config = make_env_config(num_envs, scenario, behavior, sensors, action, scenario_params, config)
        self.env = CrowdNavVecEnv(self.config, auto_reset=False, keep_final_observation=True)
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = single_spaces(self.env)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.metadata = {
            **self.metadata,
            "render_modes": available_render_modes(),
            "render_fps": 1.0 / self.config.world.dt,
            "autoreset_mode": self.autoreset_mode,
        }
        self.render_mode = render_mode
        self._renderer = TopDownRenderer(render_size, render_maps)
        self._render_envs = max(1, min(render_envs, num_envs))
        self._presenter = FramePresenter(render_mode, self.metadata["render_fps"])
        # Robot 0 of every environment is the controlled one; further robots of a scenario file stand still.
        self._controlled = np.flatnonzero(self.env.agent_robot == 0)
        self._one_robot_each = self.env.num_agents == num_envs
        self._env_rngs: list[np.random.Generator | None] = [None] * num_envs
        self._ended = np.zeros(num_envs, bool)  # the last step ended these episodes
        self._observation: Observation | None = None

    # --- seeding and resets --------------------------------------------------------------------

    def _scene_seed(self, env: int, seed: int | None) -> int:
        """The next scene seed of sub-environment ``env``, as ``CrowdNavEnv.reset(seed=seed)`` draws it."""
        rng = self._env_rngs[env]
        if seed is not None or rng is None:
            rng, _ = seeding.np_random(seed)
            self._env_rngs[env] = rng
        return int(rng.integers(0, 2**63 - 1))

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        """Reset all sub-environments, or those in ``options["reset_mask"]`` (E,) bool.

        Args:
            seed: None (continue every sub-environment's stream), an int ``s`` (sub-environment ``i``
                gets ``s + i``), or a list of E ints or Nones.
            options: ``{"reset_mask": (E,) bool}`` to reset only some (the others keep their state
                and observation).

        Returns:
            (observation {key: (E, ...) float32}, infos {"scene": (E,) object, "_scene": mask}).
        """
        if isinstance(seed, int):
            super().reset(seed=seed)
            seeds: list[int | None] = [seed + i for i in range(self.num_envs)]
        elif seed is None:
            seeds = [None] * self.num_envs
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset(seed=list) needs {self.num_envs} seeds, got {len(seeds)}")
        mask = np.ones(self.num_envs, bool)
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({self.num_envs},) with a True value, "
                    f"got dtype {mask.dtype}, shape {mask.shape}"
                )
        envs = np.flatnonzero(mask)
        self.env.restart_envs(envs, [self._scene_seed(int(e), seeds[e]) for e in envs])
        observation = self._controlled_view(self.env.observe())
        if self._observation is not None and not mask.all():
            observation = {k: np.where(_expand(mask, v), v, self._observation[k]) for k, v in observation.items()}
        self._ended[mask] = False
        self._observation = observation
        if self.render_mode == "human":
            self.render()
        return observation, self._reset_infos(mask)

    def _reset_infos(self, mask: NDArray[np.bool_]) -> dict[str, Any]:
        names = np.full(self.num_envs, None, dtype=object)
        for e in np.flatnonzero(mask):
            names[e] = self.env.world.scenes[e].name
        return {"scene": names, "_scene": mask.copy()}

    # --- stepping ------------------------------------------------------------------------------

    def _agent_actions(self, actions: Any) -> NDArray[Any]:
        """(E,) or (E, 2) sub-environment actions -> one action per agent of the batch."""
        arr = np.asarray(actions)
        discrete = self.config.action == "discrete"
        expected = (self.num_envs,) if discrete else (self.num_envs, 2)
        if arr.shape != expected and not (discrete and arr.shape == (self.num_envs, 1)):
            raise ValueError(f"expected actions of shape {expected} (one per sub-environment), got {arr.shape}")
        if self._one_robot_each:
            return arr
        if discrete:
            full = np.full(self.env.num_agents, STAND_STILL_INDEX, dtype=np.int64)
            full[self._controlled] = arr.reshape(-1)
            return full
        full_c = np.zeros((self.env.num_agents, 2))
        full_c[self._controlled] = arr
        return full_c

    def _controlled_view(self, observation: Observation) -> Observation:
        if self._one_robot_each:
            return observation
        return {key: value[self._controlled] for key, value in observation.items()}

    def step(
        self, actions: Any
    ) -> tuple[Observation, NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        """Step every sub-environment (see the module docstring for what happens at episode ends).

        Args:
            actions: (E,) action indices or (E, 2) (v, w), one per sub-environment.

        Returns:
            (observation {key: (E, ...) float32}, rewards (E,) float64, terminated (E,) bool,
            truncated (E,) bool, infos dict of arrays).
        """
        if self._observation is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        mode = self.autoreset_mode
        if mode == AutoresetMode.DISABLED and self._ended.any():
            raise gym.error.ResetNeeded(
                f"sub-environments {np.flatnonzero(self._ended).tolist()} have ended; with autoreset_mode "
                "DISABLED reset them with reset(options={'reset_mask': mask}) before stepping"
            )
        restart = np.flatnonzero(self._ended) if mode == AutoresetMode.NEXT_STEP else None
        restart_seeds: list[int | None] | None = None
        if restart is not None:
            restart_seeds = [self._scene_seed(int(e), None) for e in restart]
        observation, reward, terminated, truncated, info = self.env.step(
            self._agent_actions(actions), restart, restart_seeds
        )
        c = self._controlled
        observation = self._controlled_view(observation)
        rewards = reward[c].astype(np.float64)
        terminated, truncated = terminated[c].copy(), truncated[c].copy()
        done = terminated | truncated
        stepped = np.ones(self.num_envs, bool)
        infos: dict[str, Any] = {}
        if restart is not None and len(restart):
            # These sub-environments were reset, not stepped: reward 0 and the reset's infos.
            stepped[restart] = False
            rewards[restart] = 0.0
            infos.update(self._reset_infos(~stepped))
        step_infos = self._step_infos(info, stepped & ~done if mode == AutoresetMode.SAME_STEP else stepped)
        infos.update(step_infos)
        if mode == AutoresetMode.SAME_STEP and done.any():
            ended = np.flatnonzero(done)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for e in ended:
                final_obs[e] = {key: value[e] for key, value in observation.items()}
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = self._step_infos(info, done), done.copy()
            self.env.restart_envs(ended, [self._scene_seed(int(e), None) for e in ended])
            fresh = self._controlled_view(self.env.observe())
            observation = {k: np.where(_expand(done, v), fresh[k], v) for k, v in observation.items()}
            infos.update(self._reset_infos(done))
        self._ended = done.copy()
        self._observation = observation
        if self.render_mode == "human":
            self.render()
        return observation, rewards, terminated, truncated, infos

    def _step_infos(self, info: StepInfo, mask: NDArray[np.bool_]) -> dict[str, Any]:
        """The single env's step infos of the sub-environments in ``mask``, batched with masks."""
        if not mask.any():
            return {}
        c = self._controlled
        out: dict[str, Any] = {}
        for key in _STEP_INFO_KEYS:
            out[key] = np.where(mask, getattr(info, key)[c], False)
            out[f"_{key}"] = mask.copy()
        out["reward_terms"] = {}
        for key, value in info.reward_terms.items():
            out["reward_terms"][key] = np.where(mask, value[c], 0.0)
            out["reward_terms"][f"_{key}"] = mask.copy()
        out["_reward_terms"] = mask.copy()
        out["nearest_pedestrian_distance"] = np.where(mask, info.nearest_pedestrian_distance[c], 0.0)
        out["_nearest_pedestrian_distance"] = mask.copy()
        return out

    # --- rendering -----------------------------------------------------------------------------

    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        """``"rgb_array"``: one (H, W, 3) uint8 RGB frame per sub-environment; ``"human"``: show the
        first ``render_envs`` of them tiled in a window."""
        if self.render_mode is None:
            gym.logger.warn('render() was called without a render_mode; pass render_mode="rgb_array"')
            return None
        count = self.num_envs if self.render_mode == "rgb_array" else self._render_envs
        frames = tuple(self._frame(e) for e in range(count))
        if self.render_mode == "rgb_array":
            return frames
        self._presenter.present(tile_frames(list(frames)))
        return None

    def _frame(self, e: int) -> NDArray[np.uint8]:
        observation = None
        if self._observation is not None:
            observation = {key: value[e] for key, value in self._observation.items()}
        return draw_frame(self._renderer, self.env, e, observation, self.single_observation_space)

    def close_extras(self, **kwargs: Any) -> None:
        self._presenter.close()


def _expand(mask: NDArray[np.bool_], like: NDArray[Any]) -> NDArray[np.bool_]:
    """(E,) mask broadcastable against an (E, ...) array."""
    return mask.reshape((-1,) + (1,) * (like.ndim - 1))
