"""Reactive replay: windows, scenes, closed-loop episodes and the recorded reference."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from testsupport.tracks import line_track, make_dataset, straight_robot

from pedsimkit.behaviors.replay import recorded_tracks, window_tracks
from pedsimkit.core.scene import RobotSpec
from pedsimkit.errors import ConfigError
from pedsimkit.eval import resolve_policy, summarize
from pedsimkit.eval._replay_closed_loop import recorded_records, run_replay
from pedsimkit.eval.validate import ReplayConfig, replay_scene, replay_windows, validate
from pedsimkit.io import load_dataset


def _save(tmp_path: Path, name: str, robot: np.ndarray, tracks: dict[int, np.ndarray]) -> Path:
    return make_dataset(robot, tracks).save(tmp_path / name)


def test_windows_stride_goal_and_skipped_standing_robot(tmp_path: Path) -> None:
    robot = straight_robot(300, 0.5)  # 30 s at 10 Hz
    robot[100:200] = robot[100]  # stands still from 10 s to 20 s, then drives on
    robot[200:, 0] = robot[100, 0] + 0.05 * np.arange(100)
    d = make_dataset(robot, {})
    windows, skipped = replay_windows(d, ReplayConfig(window=10.0, stride=5.0, goal_horizon=4.0))
    # Starts 0, 5, 10, 15 (t0 + 10 s within the 29.9 s); at 10 s and 15 s the robot stands for 4 s.
    assert [w.start for w in windows] == [0.0, 5.0] and skipped == 2
    assert [w.goal_frame - w.start_frame for w in windows] == [40, 40]
    short, _ = replay_windows(make_dataset(straight_robot(50, 0.5), {}), ReplayConfig(window=20.0))
    assert len(short) == 1 and short[0].length == pytest.approx(4.9)  # a recording shorter than a window
    with pytest.raises(ConfigError, match=re.escape("the dataset has 1 frame(s); a replay needs at least two")):
        replay_windows(make_dataset(straight_robot(1, 0.5), {}), ReplayConfig())


def test_scene_entries_overlaps_and_speeds(tmp_path: Path) -> None:
    tracks = {
        1: line_track(60, (2.0, 0.0), (1.2, 0.0)),
        2: line_track(60, (2.3, 0.1), (1.2, 0.0)),  # walks beside 1, discs overlapping
        3: line_track(60, (0.1, 0.0), (0.0, 1.0)),  # starts on the robot
        4: line_track(60, (9.0, 9.0), (0.0, -0.5), first=25),
    }
    path = _save(tmp_path, "d.npz", straight_robot(60, 0.0), tracks)
    window = window_tracks(recorded_tracks(path), 0.0, 5.0, 0.1)
    scene = replay_scene(window, RobotSpec((0.0, 0.0), (3.0, 0.0)))
    scene.validate()
    appear = [p.appear_time for p in scene.pedestrians]
    assert window.ids.tolist() == [1, 2, 3, 4]
    # 1 starts clear; 2 overlaps 1 and 3 overlaps the robot, so both enter one step later; 4 enters at 2.5 s.
    assert appear == pytest.approx([0.0, 0.1, 0.1, 2.5])
    np.testing.assert_allclose(scene.pedestrians[1].position, window.positions[1, 1])
    assert [p.leave_time for p in scene.pedestrians] == pytest.approx([5.05] * 4)
    assert scene.pedestrians[0].max_speed == pytest.approx(1.05 * 1.2 + 0.05)
    np.testing.assert_allclose(scene.pedestrians[0].goal, window.final_position[0])


OFFSET = 0.15
TOUCH_X = 4.0 - math.sqrt(0.47**2 - OFFSET**2)
"""x of the robot centre at which its disc first touches the standing pedestrian's (radii 0.17 + 0.3 m)."""


@pytest.fixture(scope="module")
def crossing(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A robot driving +x at 0.5 m/s for 20 s; a pedestrian standing on its path at (4, 0.15) m.

    Slightly off the line: head-on on it, ORCA robot and ORCA pedestrian would lock each other (a
    symmetric ORCA deadlock, not what the test is about).
    """
    t_count = 200
    tracks = {11: np.tile([4.0, OFFSET], (t_count, 1)), 12: line_track(t_count, (0.0, 8.0), (0.6, 0.0))}
    return make_dataset(straight_robot(t_count, 0.5), tracks).save(tmp_path_factory.mktemp("x") / "crossing.npz")


def test_straight_robot_hits_a_pedestrian_that_never_reacts_and_the_strategy_is_named(crossing: Path) -> None:
    d = load_dataset(crossing)
    straight = resolve_policy("straight")
    never = ReplayConfig(window=10.0, stride=10.0, goal_horizon=10.0, trigger_radius=0.0)
    records, windows, _ = run_replay(straight, d, str(crossing), never, "straight")
    assert [w.start for w in windows] == [0.0]  # 19.9 s of recording: one 10 s window every 10 s
    first = records[0]
    assert first.outcome == "collision_pedestrian" and first.involved_strategy == "replay"
    # Straight at 0.6 m/s from x = 0: the discs touch after about 5.9 s.
    assert first.time == pytest.approx(TOUCH_X / 0.6, abs=0.15)
    reacting = ReplayConfig(window=10.0, stride=10.0, goal_horizon=10.0, trigger_radius=2.0, base="orca")
    again, _, _ = run_replay(straight, d, str(crossing), reacting, "straight")
    assert again[0].involved_strategy == "orca" and again[0].extra["handed_over"] >= 1
    assert summarize(again).by_strategy.keys() >= {"orca"}


def test_replay_is_deterministic_and_batch_independent(crossing: Path) -> None:
    d = load_dataset(crossing)
    cfg = ReplayConfig(window=6.0, stride=2.0, goal_horizon=5.0)
    a, _, _ = run_replay(resolve_policy("straight"), d, str(crossing), cfg, "s")
    b, _, _ = run_replay(
        resolve_policy("straight"),
        d,
        str(crossing),
        ReplayConfig(window=6.0, stride=2.0, goal_horizon=5.0, batch=2),
        "s",
    )
    assert len(a) == len(b) > 3
    assert [r.to_json() for r in a] == [r.to_json() for r in b]


def test_holonomic_orca_robot_and_recorded_reference(crossing: Path) -> None:
    d = load_dataset(crossing)
    cfg = ReplayConfig(window=14.0, stride=14.0, goal_horizon=10.0)
    records, windows, _ = run_replay(resolve_policy("orca"), d, str(crossing), cfg, "orca")
    assert all(math.isnan(r.angular_velocity_change) for r in records)  # holonomic robot
    assert records[0].outcome == "success" and records[0].min_pedestrian_distance > 0.0
    reference = recorded_records(d, windows, cfg)
    # The recorded robot drove through the standing pedestrian.
    assert reference[0].outcome == "collision_pedestrian"
    assert reference[0].time == pytest.approx(TOUCH_X / 0.5, abs=0.11)
    assert reference[0].policy == "recorded"


def test_validate_replay_summary_and_json(crossing: Path) -> None:
    result = validate("straight", crossing, "replay", replay_config=ReplayConfig(window=8.0))
    assert result.replay is not None and result.recorded is not None
    flagged = sum(s["unavoidable"] for s in result.starts)
    assert result.replay.episodes + flagged == len(result.windows) == len(result.recorded_records)
    # The validated policy is `straight` itself: no second straight reference, one run per mode.
    assert [(r.mode.name, r.policy) for r in result.runs] == [
        ("non-reactive", "straight"),
        ("reactive orca:2.0", "straight"),
    ]
    data = result.to_json()
    assert set(data["replay"]) == {"config", "runs", "recorded", "recorded_unavoidable", "windows", "results"} | {
        "skipped_windows"
    }
    assert data["replay"]["config"]["stride"] == 4.0 and data["replay"]["config"]["goal_horizon"] == 4.0
    assert len(data["replay"]["results"]) == 3 * len(result.windows)  # two runs and the recorded robot
    assert "open_loop" not in data


def test_config_errors() -> None:
    with pytest.raises(ConfigError, match=re.escape("goal_horizon: 30 s is longer than the window (20 s)")):
        ReplayConfig(goal_horizon=30.0)
    with pytest.raises(ConfigError, match=re.escape("window: must be a positive number of seconds, got -1.0")):
        ReplayConfig(window=-1.0)
    with pytest.raises(ConfigError, match=re.escape("trigger_radius: must be >= 0 m")):
        ReplayConfig(trigger_radius=float("nan"))


def test_bounds_delay_entries_and_reject_a_robot_outside(tmp_path: Path) -> None:
    from pedsimkit.errors import ScenarioError

    tracks = {1: line_track(60, (-2.05, 1.0), (1.0, 0.0)), 2: line_track(60, (20.0, 1.0), (0.0, 0.0))}
    path = _save(tmp_path, "b.npz", straight_robot(60, 0.0, start=(1.0, 2.0)), tracks)
    window = window_tracks(recorded_tracks(path), 0.0, 5.0, 0.1)
    bounds = (0.0, 0.0, 6.0, 4.0)
    scene = replay_scene(window, RobotSpec((1.0, 2.0), (5.0, 2.0)), bounds=bounds)
    scene.validate()
    # Track 1 walks in from x = -2.05: it enters once its disc is inside (x >= 0.3: 0.35 m after 2.4 s);
    # track 2 never is, and stays out of the scene.
    first, never = scene.pedestrians
    assert first.appear_time == pytest.approx(2.4) and first.position == pytest.approx((0.35, 1.0))
    assert never.appear_time > never.leave_time - 0.1 and never.appear_time < never.leave_time
    with pytest.raises(ScenarioError, match=re.escape("robots[0].position: the start (1, 2) overlaps the bounds")):
        replay_scene(window, RobotSpec((1.0, 2.0), (5.0, 2.0)), bounds=(2.0, 0.0, 6.0, 4.0)).validate("w")
