"""The pieces under the recorder: trails, colours, map channel styles, columnar buffers."""

from __future__ import annotations

import numpy as np
import pytest
import rerun as rr

from pedsimkit.viz._columns import ColumnStore
from pedsimkit.viz._layers import Trails
from pedsimkit.viz._panels import MAP_CHANNELS, map_channels, render_channel
from pedsimkit.viz.colors import ROBOT_COLOR, diverging_rgb, grey_u8, pack_rgba, strategy_color


def _reference_trail(history: list[np.ndarray], moving: list[np.ndarray], stride: int, agent: int) -> np.ndarray:
    """One agent's strip, naively: its points on sample frames, its first frame and the frame it left."""
    kept = []
    for t, m in enumerate(moving):
        was = t > 0 and moving[t - 1][agent]
        if (m[agent] and (t % stride == 0 or not was)) or (was and not m[agent]):
            kept.append(history[t][agent])
    return np.array(kept)


def test_trails_sample_every_stride_frames_and_keep_starts_and_stops():
    rng = np.random.default_rng(0)
    trails = Trails(3, max_points=1000, stride=3, z=0.0)
    history, moving, rows, last = [], [], [], None
    for t in range(20):
        xy = rng.normal(size=(3, 2))
        m = np.array([True, t < 10, t >= 5])
        history.append(xy)
        moving.append(m)
        out = trails.update(xy, m, t)
        if out is not None:
            rows.append(t)
            last = out
    assert last is not None
    points, lengths, agents = last
    strips = np.split(points[:, :2], np.cumsum(lengths)[:-1])
    by_agent = dict(zip(agents.tolist(), strips, strict=True))
    # Agent 0 moved all along; agent 1 left at frame 10 (its trail ends there); agent 2 entered at 5.
    for agent in range(3):
        np.testing.assert_allclose(by_agent[agent], _reference_trail(history, moving, 3, agent), atol=1e-6)
    # A row only when something was added: the samples, plus frames 5 (entry) and 10 (exit).
    assert rows == sorted({*range(0, 20, 3), 5, 10})


def test_trail_cap_drops_the_oldest_half_and_restart_empties():
    trails = Trails(1, max_points=10, stride=1, z=0.5)
    for t in range(25):
        points, lengths, _ = trails.update(np.array([[float(t), 0.0]]), np.array([True]), t)
    assert lengths[0] <= 10
    np.testing.assert_allclose(points[:, 0], np.arange(25 - lengths[0], 25))  # contiguous, newest last
    np.testing.assert_allclose(points[:, 2], 0.5)
    trails.restart(np.array([True]))
    points, lengths, _ = trails.update(np.array([[99.0, 0.0]]), np.array([True]), 25)
    assert len(lengths) == 0  # one point is no strip yet
    points, lengths, _ = trails.update(np.array([[100.0, 0.0]]), np.array([True]), 26)
    np.testing.assert_allclose(points[:, 0], [99.0, 100.0])


def test_strategy_colours_are_stable_and_distinct():
    assert strategy_color("orca") == (235, 120, 20)
    assert strategy_color("sfm") == (40, 160, 70)
    # Unknown names hash with CRC-32: the same in every process, never the robots' blue.
    assert strategy_color("my-plugin") == strategy_color("my-plugin")
    assert all(strategy_color(f"s{i}") != ROBOT_COLOR for i in range(50))
    assert pack_rgba((1, 2, 3), 4) == np.uint32(0x01020304)


def test_map_images():
    np.testing.assert_array_equal(grey_u8(np.array([0.0, 0.5, 1.0, 2.0])), [0, 128, 255, 255])
    rgb = diverging_rgb(np.array([-1.0, 0.0, 1.0]))
    assert rgb[0, 2] > rgb[0, 0]  # negative: blue
    assert rgb[2, 0] > rgb[2, 2]  # positive: red
    assert tuple(rgb[1]) == (247, 247, 247)  # zero: white
    styles = map_channels("ped_map", (3, 48, 48), -1.0, 1.0)
    assert styles == MAP_CHANNELS["ped_map"]
    assert [s.name for s in map_channels("other", (2, 16, 16), 0.0, 5.0)] == ["c0", "c1"]
    assert map_channels("other", (2, 16, 16), -2.0, 1.0)[0].style == "diverging"
    assert map_channels("goal", (3,), -np.inf, np.inf) is None
    assert render_channel(np.zeros((4, 5), np.float32), styles[1]).shape == (4, 5, 3)


def test_column_store_rejects_inconsistent_rows(tmp_path):
    store = ColumnStore()
    store.instances("a", rr.Points3D, 0, positions=np.zeros((2, 3), np.float32), radii=np.ones(2, np.float32))
    with pytest.raises(ValueError, match="different instance counts"):
        store.instances("a", rr.Points3D, 1, positions=np.zeros((2, 3), np.float32), radii=np.ones(3, np.float32))
    with pytest.raises(ValueError, match="differ from earlier rows"):
        store.instances("a", rr.Points3D, 1, positions=np.zeros((2, 3), np.float32))
    with pytest.raises(ValueError, match="logged as Points3D"):
        store.instances("a", rr.Arrows3D, 1, vectors=np.zeros((2, 3), np.float32))
