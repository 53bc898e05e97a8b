"""Tests of the ``distracted`` strategy: pedsimkit's conformance kit, then its own behaviour."""

from __future__ import annotations

import re
from typing import Any, ClassVar

import numpy as np
import pytest
from pedsimkit_distracted import Distracted

from pedsimkit.behaviors.sfm import SocialForce
from pedsimkit.core import PedestrianSpec, RobotSpec, Scene, World
from pedsimkit.core.plugins import get_registry
from pedsimkit.errors import ConfigError, PluginError
from pedsimkit.testing import BehaviorConformance, SceneRecipe

ALWAYS_DISTRACTED = {"mean_attentive_time": 1e-9, "mean_distracted_time": 1e9}
NEVER_DISTRACTED = {"mean_attentive_time": 1e9, "mean_distracted_time": 1e-9}


class TestDistractedConforms(BehaviorConformance):
    """The kit's ten checks with the default parameters (base ``sfm``)."""

    behavior = Distracted


class TestDistractedAloneConforms(BehaviorConformance):
    """... and ignoring the other pedestrians too, over short stretches so the states flip often."""

    behavior = Distracted
    params: ClassVar[dict[str, Any]] = {
        "ignore_pedestrians": True, "mean_attentive_time": 0.5, "mean_distracted_time": 0.5,
    }
    scenes = ("random", SceneRecipe("circular", mixed=True), SceneRecipe("random", mixed=True))


def _head_on(behavior: str = "distracted", params: dict | None = None, robot: bool = True) -> World:
    """A pedestrian walking +x with a robot standing 1.5 m ahead of it, in an open scene."""
    scene = Scene(
        pedestrians=[PedestrianSpec((0.0, 0.0), (8.0, 0.1), behavior)],
        robots=[RobotSpec((1.5, 0.0), (1.5, 5.0))] if robot else [],
        behavior_params={behavior: params or {}},
    )
    return World([scene], seed=3)


def _decide(world: World, name: str) -> np.ndarray:
    state = world.state
    return world.behaviors[name].compute_velocities(state, state.strategy_mask(name), world.context)


def test_attentive_walker_is_its_base() -> None:
    out = _decide(_head_on(params={**NEVER_DISTRACTED, "speed_factor": 1.0}), "distracted")
    reference = _decide(_head_on("sfm"), "sfm")
    np.testing.assert_array_equal(out, reference)


def test_distracted_walker_does_not_see_the_robot() -> None:
    out = _decide(_head_on(params={**ALWAYS_DISTRACTED, "speed_factor": 1.0}), "distracted")
    blind = _decide(_head_on("sfm", robot=False), "sfm")
    sees = _decide(_head_on("sfm"), "sfm")
    np.testing.assert_array_equal(out, blind)
    assert not np.allclose(out, sees)  # the robot does matter to an attentive walker


def test_ignore_pedestrians_walks_as_if_alone() -> None:
    spec = [PedestrianSpec((0.0, 0.0), (6.0, 0.0), "distracted"),
            PedestrianSpec((1.2, 0.1), (-6.0, 0.0), "sfm")]
    params = {"distracted": {**ALWAYS_DISTRACTED, "speed_factor": 1.0, "ignore_pedestrians": True}}
    room = (-8.0, -3.0, 8.0, 3.0)
    world = World([Scene(pedestrians=spec, bounds=room, behavior_params=params)])
    alone = World([Scene(pedestrians=spec[:1], bounds=room, behavior_params=params)])
    np.testing.assert_array_equal(_decide(world, "distracted")[0, 0], _decide(alone, "distracted")[0, 0])
    base = SocialForce()
    crowd = base.compute_velocities(world.state, world.state.strategy_mask("distracted"), world.context)
    assert not np.allclose(crowd[0, 0], _decide(world, "distracted")[0, 0])


def test_walks_slower_by_the_factor() -> None:
    world = _head_on(params={**NEVER_DISTRACTED, "speed_factor": 0.6}, robot=False)
    # The relaxation closes 20 % of the gap per step of 0.1 s: after 100 steps 0.8^100 ~ 2e-10 remains.
    for _ in range(100):
        world.step()
    speed = np.linalg.norm(world.state.pedestrians.velocity[0, 0])
    assert speed == pytest.approx(0.6 * 0.5, rel=1e-6)


def test_stretches_follow_the_configured_means() -> None:
    # 40 environments x 6 pedestrians, 400 steps of 0.1 s: the share of distracted time is
    # mean_distracted / (mean_attentive + mean_distracted) = 1/3, and the states flip.
    params = {"mean_attentive_time": 2.0, "mean_distracted_time": 1.0}
    scenes = [
        Scene(pedestrians=[PedestrianSpec((float(i), 0.0), (float(i), 50.0), "distracted") for i in range(6)],
              behavior_params={"distracted": params})
        for _ in range(40)
    ]
    world = World(scenes, seed=11)
    behavior = world.behaviors["distracted"]
    shares, flips, previous = [], 0, None
    for _ in range(400):
        world.step()
        state = behavior.debug_info()["distracted/state"]
        shares.append(state.mean())
        if previous is not None:
            flips += int(np.sum(state != previous))
        previous = state
    assert np.mean(shares) == pytest.approx(1 / 3, abs=0.03)
    # Expected flips: 240 walkers x 40 s / 1.5 s mean half-cycle = 6400.
    assert 5000 < flips < 8000


def test_states_restart_on_reset() -> None:
    world = _head_on(params={"mean_attentive_time": 0.3, "mean_distracted_time": 0.3})
    for _ in range(5):
        world.step()
    behavior = world.behaviors["distracted"]
    world.reset_envs([0], [world.scenes[0]])
    assert np.isnan(behavior._time_left[0]).all()
    world.step()
    assert np.isfinite(behavior.debug_info()["distracted/time_left"]).all()


def test_bad_parameters_are_named() -> None:
    expected = "behavior 'distracted' (pedsimkit-distracted 0.1.0): base: Value error, the base cannot be"
    with pytest.raises(ConfigError, match=re.escape(f"{expected} 'distracted' itself")):
        get_registry().behavior("distracted", {"base": "distracted"})
    with pytest.raises(PluginError, match=re.escape("unknown behavior 'sfn' (did you mean 'sfm'?)")):
        Distracted({"base": "sfn"})
    with pytest.raises(ConfigError, match=re.escape("speed_factor: Input should be less than or equal to 1")):
        get_registry().behavior("distracted", {"speed_factor": 1.5})
