"""``sfm``: the social force model of libpedsim (chgloor/pedsim), the SFM the paper's simulator used.

Forces (full formulas and constants in docs/behaviors/sfm.md), for pedestrian i with desired
direction e (unit vector to the goal) and max speed v_max (``world.pedestrians.max_speed``):

- desired force: libpedsim's v·e (``integration="pedsim"``), or the relaxation (v·e - u)/τ of the
  current velocity u (``integration="relaxation"``, the default); in both, the desired speed is
  v = min(v_max, |g - p| / t_slow) so that a pedestrian slows down at its goal (libpedsim uses v_max);
- social force: Moussaïd et al. (2009) in libpedsim's form (λ 2.0, γ 0.35, n 2, n' 3, factor 2.1),
  summed over every valid pedestrian of the environment within 8 m (``social_cutoff``), whatever
  its strategy, and over the present robots when ``robot_mode="agent"``; the neighbours come from
  the world's neighbour index (``WorldState.neighbor_index``), so a step costs O(N) at a given density;
- obstacle force: exp(-(d - r)/σ)·n from the nearest obstacle surface only (σ 0.8 m, r the
  pedestrian's radius), over polygon edges, room walls and circles;
- look-ahead force: 0.5·(a unit normal of e), away from the side where more oncoming walkers are.

Velocity update, from the pre-step state (h = dt):

- ``"pedsim"``: v' = 0.5·v + h·a, |v'| <= v_max (libpedsim's ``Tagent::move`` velocity recursion;
  libpedsim moves p with the old v before this update, pedsimkit's world moves it with v' after it);
- ``"relaxation"``: v' = v + h·a (semi-implicit Euler: the world then moves p by h·v'), |v'| <= v_max.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numba
import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from pedsimkit.behaviors._sfm_kernel import Settings, sfm_step
from pedsimkit.core.behavior import Behavior, StepContext
from pedsimkit.core.hookspecs import hookimpl
from pedsimkit.core.params import PluginParams
from pedsimkit.core.state import WorldState
from pedsimkit.errors import ConfigError

__all__ = ["SocialForce", "SocialForceParams"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_PARALLEL_MIN_WALKERS = 1024
"""Below this many walkers (about 1 ms of work) the kernel runs on one thread, as ``orca`` does: waking
the thread pool costs tens of µs, and a parallel step waits for its slowest thread when other
processes keep a core busy. ``numba.set_num_threads(1)`` makes it serial always; the result is the
same bit for bit at any thread count."""


class SocialForceParams(PluginParams):
    """Parameters of ``sfm``; the defaults are libpedsim's (``Ped::Tagent``) unless said otherwise."""

    integration: Literal["relaxation", "pedsim"] = Field(
        "relaxation",
        description="velocity update: 'relaxation' (free speed = max speed at any dt) or 'pedsim' "
        "(libpedsim's v' = 0.5 v + h a; free speed min(v_max, 2 h v_max))",
    )
    robot_mode: Literal["agent", "ignore"] = Field(
        "agent",
        description="'agent': present robots exert the social force like pedestrians; 'ignore': they do not",
    )
    relaxation_time: float = Field(0.5, gt=0, description="τ of the relaxation desired force, s (relaxation mode)")
    slowdown_time: float = Field(
        1.0, gt=0, description="desired speed min(v_max, distance to goal / this), s: a damped stop at a goal"
    )
    momentum: float = Field(0.5, ge=0, lt=1, description="libpedsim's velocity carry-over per step (pedsim mode)")
    desired_factor: float = Field(1.0, ge=0, description="factor of the desired force")
    social_factor: float = Field(2.1, ge=0, description="factor of the social force (libpedsim: 2.1)")
    obstacle_factor: float = Field(1.0, ge=0, description="factor of the obstacle force")
    look_ahead_factor: float = Field(1.0, ge=0, description="factor of the look-ahead force")
    obstacle_sigma: float = Field(0.8, gt=0, description="decay length of the obstacle force, m")
    obstacle_radius: float | None = Field(
        None, ge=0, description="obstacle distance offset, m; None: each pedestrian's radius (libpedsim: 0.2)"
    )
    lambda_importance: float = Field(2.0, ge=0, description="λ, weight of the velocity difference in D")
    gamma: float = Field(0.35, gt=0, description="γ in B = γ|D|")
    n: float = Field(2.0, ge=0, description="n, angular decay of the sideways term")
    n_prime: float = Field(3.0, ge=0, description="n', angular decay of the deceleration term")
    social_cutoff: float = Field(8.0, gt=0, description="neighbours farther away exert no social force, m")
    force_tolerance: float = Field(
        1e-3,
        ge=0,
        lt=1,
        description="a pair whose social force is bounded below this fraction of the largest a pair can "
        "exert (|d| > B ln(1/tolerance)) is skipped; 0: every pair within social_cutoff (libpedsim)",
    )
    look_ahead_range: float = Field(20.0, ge=0, description="oncoming walkers within this range vote, m")


class SocialForce(Behavior[SocialForceParams]):
    """libpedsim's social force model, batched over environments (numba kernel)."""

    name = "sfm"
    description = "libpedsim's social force model: Moussaïd social, nearest-obstacle and look-ahead forces"

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(params)
        self._debug: dict[str, FloatArray] = {}

    def compute_velocities(self, world: WorldState, controlled: BoolArray, ctx: StepContext) -> FloatArray:
        """New velocities (E, N, 2) m/s of the ``controlled`` (E, N) pedestrians; zero elsewhere."""
        prm = self.params
        dt = float(ctx.dt)
        if prm.integration == "relaxation" and dt >= 2.0 * prm.relaxation_time:
            raise ConfigError(
                f"behavior 'sfm': dt = {dt} s is unstable for relaxation_time = {prm.relaxation_time} s "
                "(need dt < 2 relaxation_time); raise relaxation_time or lower dt"
            )
        p, r, o = world.pedestrians, world.robots, world.obstacles
        mask = np.ascontiguousarray(controlled & p.valid)
        c = np.ascontiguousarray
        f64 = np.float64
        index = world.neighbor_index()  # the step's grid: only neighbours within the cut-offs are visited
        # Ask numba for its threads only for large crowds (orca's rule and threshold): the query starts
        # numba's OpenMP layer, which resets the thread count torch shares with it.
        threads = numba.get_num_threads() if int(np.count_nonzero(mask)) >= _PARALLEL_MIN_WALKERS else 1
        seg_a, seg_b, seg_valid = o.segments()
        walls = np.full((o.polygon_id.shape[0], seg_a.shape[1] - o.polygon_id.shape[1]), -1, np.int64)
        seg_group = np.concatenate([o.polygon_id.astype(np.int64), walls], axis=1)
        new_velocity, desired, social, obstacle, look = sfm_step(
            c(p.position, f64),
            c(p.velocity, f64),
            c(p.goal, f64),
            c(p.radius, f64),
            c(p.max_speed, f64),
            c(p.valid, np.bool_),
            mask,
            c(r.position, f64),
            c(r.velocity, f64),
            c(r.present, np.bool_),
            index.origin,
            index.cell,
            index.dims,
            index.cell_start,
            index.cell_items,
            c(seg_a, f64),
            c(seg_b, f64),
            c(seg_valid, np.bool_),
            c(seg_group),
            c(o.circles, f64),
            c(o.circle_valid, np.bool_),
            self._kernel_settings(dt),
            threads,
        )
        self._debug = {
            "sfm/desired": desired,
            "sfm/social": social,
            "sfm/obstacle": obstacle,
            "sfm/look_ahead": look,
        }
        return new_velocity

    def _kernel_settings(self, dt: float) -> Settings:
        """The kernel's scalars: the parameters of the same name, and those derived from the options."""
        prm = self.params
        tolerance = prm.force_tolerance
        derived: dict[str, float | bool] = {
            "force_reach": math.inf if tolerance == 0.0 else -math.log(tolerance),
            "obstacle_radius": -1.0 if prm.obstacle_radius is None else float(prm.obstacle_radius),
            "pedsim_integration": prm.integration == "pedsim",
            "robots_as_agents": prm.robot_mode == "agent",
            "dt": float(dt),
        }
        # Every other field is a float parameter of the same name (an AttributeError if one is missing).
        return Settings._make(derived[k] if k in derived else float(getattr(prm, k)) for k in Settings._fields)

    def debug_info(self) -> dict[str, FloatArray]:
        """Forces of the last call, each (E, N, 2) m/s^2 and already multiplied by its factor.

        Keys ``sfm/desired``, ``sfm/social``, ``sfm/obstacle``, ``sfm/look_ahead``; their sum is the
        acceleration a of the velocity update. Zero for pedestrians this strategy did not drive.
        """
        return dict(self._debug)


@hookimpl
def pedsimkit_behaviors() -> Sequence[type[Behavior]]:
    return [SocialForce]
