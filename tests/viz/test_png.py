"""Trajectory pictures: real episodes drawn to real PNG files and decoded again."""

from __future__ import annotations

import re

import cv2
import numpy as np
import pytest
from viz_helpers import registered_strategies

from pedsimkit.core.plugins import get_registry
from pedsimkit.core.scenarios import make_scene
from pedsimkit.core.world import World
from pedsimkit.errors import ConfigError
from pedsimkit.viz import ROBOT_COLOR, EpisodeTrace, save_trajectory_png, strategy_color


def _episode(steps: int = 60) -> EpisodeTrace:
    name = registered_strategies("sfm", "orca", "constant-velocity")[0]
    world = World([make_scene("random", np.random.default_rng(2), name)], seed=2)
    policy = get_registry().policy("straight")
    trace = EpisodeTrace(world.state)
    for _ in range(steps):
        world.step(policy.act({}, world.state))
        trace.add(world.state)
    return trace


def _has_colour(image_bgr: np.ndarray, rgb: tuple[int, int, int], tol: int = 40) -> int:
    target = np.array(rgb[::-1], dtype=np.int32)
    return int(np.sum(np.all(np.abs(image_bgr.astype(np.int32) - target) <= tol, axis=-1)))


def test_png_decodes_with_the_requested_size_and_colours(tmp_path):
    trace = _episode()
    assert trace.steps == 61
    assert trace.pedestrian_xy.shape[0] == trace.robot_xy.shape[0] == 61
    path = save_trajectory_png(trace, tmp_path / "episode.png", size_px=600, dpi=100, title="test")
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert image is not None and image.shape == (600, 600, 3)
    # The robot's blue dots and the pedestrians' strategy colour are in the picture, and black obstacles.
    assert _has_colour(image, ROBOT_COLOR) > 50
    strategies = {s for s in trace.strategies if s}
    for name in strategies:
        assert _has_colour(image, strategy_color(name)) > 50, name
    assert _has_colour(image, (0, 0, 0), tol=10) > 500
    assert not list(tmp_path.glob(".*.tmp"))


def test_trace_from_recorded_positions(tmp_path):
    trace = _episode(10)
    again = EpisodeTrace.from_positions(
        World([make_scene("random", np.random.default_rng(2), trace.strategies[0] or "static")], seed=2).state,
        trace.pedestrian_xy,
        trace.robot_xy,
    )
    np.testing.assert_array_equal(again.pedestrian_xy, trace.pedestrian_xy)
    assert again.steps == trace.steps
    save_trajectory_png(again, tmp_path / "again.png", size_px=200)
    assert cv2.imread(str(tmp_path / "again.png")).shape == (200, 200, 3)


def test_png_errors(tmp_path):
    trace = _episode(2)
    with pytest.raises(ConfigError, match=re.escape("does not exist")):
        save_trajectory_png(trace, tmp_path / "no" / "x.png")
    with pytest.raises(ConfigError, match=re.escape("PNG size must be >= 16 px")):
        save_trajectory_png(trace, tmp_path / "x.png", size_px=4)
    with pytest.raises(ConfigError, match=re.escape("dot_every must be >= 1")):
        save_trajectory_png(trace, tmp_path / "x.png", dot_every=0)
    assert not (tmp_path / "x.png").exists()
