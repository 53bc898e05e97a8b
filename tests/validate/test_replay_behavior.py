"""The ``replay`` behaviour: recorded tracks followed exactly, entry and exit on time, hand-over near a robot."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from testsupport.tracks import line_track, make_dataset, straight_robot

from pedsimkit.behaviors.replay import Replay, recorded_tracks, window_tracks
from pedsimkit.core.plugins import get_registry
from pedsimkit.core.scene import RobotSpec
from pedsimkit.core.world import World, WorldConfig
from pedsimkit.errors import ConfigError, DataError, PluginError
from pedsimkit.eval.validate import replay_scene
from pedsimkit.testing import check_behavior

DT = 0.1


def _circle_track(t_count: int, rate: float, centre, radius: float, speed: float, first: int = 0, last=None):
    """(T, 2) positions on a circle at ``speed`` m/s, present in frames [first, last]."""
    angle = speed / radius * (np.arange(t_count) - first) / rate
    out = np.stack([centre[0] + radius * np.cos(angle), centre[1] + radius * np.sin(angle)], axis=-1)
    k = np.arange(t_count)
    out[(k < first) | (k > (t_count - 1 if last is None else last))] = np.nan
    return out


@pytest.fixture(scope="module")
def eth_like(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[int, np.ndarray]]:
    """A 2.5 Hz recording (ETH/UCY's annotation rate): curved, late and early-leaving tracks."""
    rate, t_count = 2.5, 40  # 16 s
    tracks = {
        7: _circle_track(t_count, rate, (0.0, 0.0), 3.0, 1.2),
        3: _circle_track(t_count, rate, (8.0, 0.0), 2.0, 0.9, first=5),  # enters at 2 s
        5: line_track(t_count, (-4.0, 5.0), (1.1, -0.2), last=20, rate_hz=rate),  # leaves at 8 s
        9: line_track(t_count, (20.0, 20.0), (0.0, 0.0), first=12, last=12, rate_hz=rate),  # one frame
    }
    dataset = make_dataset(straight_robot(t_count, 0.5, rate_hz=rate), tracks, rate_hz=rate)
    path = dataset.save(tmp_path_factory.mktemp("eth") / "eth_like.npz")
    return path, tracks


def _world(path: Path, scenes, windows, window: float, **extra) -> World:
    params = {"dataset": str(path), "windows": windows, "window": window, **extra}
    return World(scenes, WorldConfig(dt=DT), behavior_params={"replay": params})


def _expected(tracks: dict[int, np.ndarray], rate: float, track_id: int, times: np.ndarray) -> np.ndarray:
    """Linear interpolation of the recorded frames at ``times`` (NaN outside the track), computed independently."""
    p = tracks[track_id]
    frame_t = np.arange(len(p)) / rate
    have = np.isfinite(p[:, 0])
    out = np.stack([np.interp(times, frame_t[have], p[have, c]) for c in range(2)], axis=-1)
    out[(times < frame_t[have][0] - 1e-9) | (times > frame_t[have][-1] + 1e-9)] = np.nan
    return out


def test_window_order_interpolation_and_speeds(eth_like) -> None:
    path, tracks = eth_like
    window = window_tracks(recorded_tracks(path), 1.0, 10.0, DT)
    # Ordered by first grid sample, then id; a track seen only between two grid times is kept when a
    # grid time falls on its frame (id 9 at 4.8 s lies on the grid).
    assert window.ids.tolist() == [5, 7, 3, 9]
    assert window.steps == 101
    times = 1.0 + DT * np.arange(window.steps)
    for j, track_id in enumerate(window.ids):
        np.testing.assert_allclose(window.positions[:, j], _expected(tracks, 2.5, int(track_id), times), atol=1e-9)
    assert window.first_step.tolist() == [0, 0, 10, 38]
    assert window.last_step.tolist() == [70, 100, 100, 38]
    np.testing.assert_allclose(window.preferred_speed[[0, 2]], [np.hypot(1.1, 0.2), 0.9], rtol=0.02)
    np.testing.assert_allclose(window.preferred_speed[3], 0.5)  # never walks: the default speed
    excluded = window_tracks(recorded_tracks(path), 1.0, 10.0, DT, exclude_ids=[7])
    assert excluded.ids.tolist() == [5, 3, 9]


def test_pedestrians_follow_their_tracks_exactly_and_enter_and_leave_on_time(eth_like) -> None:
    path, _ = eth_like
    window = window_tracks(recorded_tracks(path), 1.0, 10.0, DT)
    far_robot = RobotSpec(position=(50.0, 50.0), goal=(60.0, 50.0))  # never within the trigger radius
    world = _world(path, [replay_scene(window, far_robot)], [1.0], 10.0)
    p = world.state.pedestrians
    for k in range(window.steps):
        present = (window.first_step <= k) & (k <= window.last_step)
        assert p.valid[0, : window.count].tolist() == present.tolist(), f"step {k}"
        np.testing.assert_allclose(p.position[0, : window.count][present], window.positions[k][present], atol=1e-9)
        world.step()
    replay = world.behaviors["replay"]
    assert isinstance(replay, Replay) and not replay.handed_over.any()
    # A pedestrian that left stands where its track ended; one that never entered stayed at its start.
    np.testing.assert_allclose(p.position[0, 0], window.final_position[0], atol=1e-9)


def test_hand_over_near_a_robot_to_the_base(tmp_path: Path) -> None:
    t_count = 101
    tracks = {1: line_track(t_count, (0.0, 0.0), (1.0, 0.0)), 2: line_track(t_count, (0.0, -6.0), (1.0, 0.0))}
    path = make_dataset(straight_robot(t_count, 0.0), tracks).save(tmp_path / "d.npz")
    window = window_tracks(recorded_tracks(path), 0.0, 10.0, DT)
    robot = RobotSpec(position=(5.0, 0.3), goal=(5.0, 5.0), heading=np.pi / 2)  # stands on track 1's path
    world = _world(path, [replay_scene(window, robot)], [0.0], 10.0, trigger_radius=2.0)
    p = world.state.pedestrians
    replay = world.behaviors["replay"]
    handed_at = None
    gaps = []
    for k in range(window.steps - 1):
        world.step()
        handed = replay.handed_over[0, :2]
        if handed_at is None and handed[0]:
            handed_at = k
        if handed_at is None:
            np.testing.assert_allclose(p.position[0, :2], window.positions[k + 1], atol=1e-9)
        gaps.append(np.linalg.norm(p.position[0, 0] - np.array(robot.position)))
        assert not handed[1]  # 6 m away: still on its track
        np.testing.assert_allclose(p.position[0, 1], window.positions[k + 1, 1], atol=1e-9)
    # The trigger fires on the state before the step in which the centre distance drops below 2 m.
    first_near = int(np.argmax(np.linalg.norm(window.positions[:, 0] - [5.0, 0.3], axis=-1) < 2.0))
    assert handed_at == first_near
    # The track passes 0.3 m from the robot's centre; ORCA keeps the pedestrian's disc off the robot's.
    assert min(gaps) > 0.3 + 0.1
    assert min(gaps) > 0.17 + 0.3 - 0.02
    # After the hand-over the pedestrian walks on toward its recorded end at its preferred speed.
    speed = np.linalg.norm(p.velocity[0, 0])
    assert speed <= window.preferred_speed[0] + 1e-9
    assert p.position[0, 0, 0] > 8.0


def test_each_environment_replays_its_own_window(eth_like) -> None:
    path, _ = eth_like
    starts = [0.0, 4.0]
    windows = [window_tracks(recorded_tracks(path), t0, 6.0, DT) for t0 in starts]
    world = _world(path, [replay_scene(w, None) for w in windows], starts, 6.0)
    track = world.behaviors["replay"].track_of(world.state)
    assert windows[0].ids.tolist() != windows[1].ids.tolist()
    for e, w in enumerate(windows):  # slot j of environment e replays track j of e's own window
        assert track[e].tolist() == list(range(w.count)) + [-1] * (track.shape[1] - w.count)
    for k in range(30):
        world.step()
        for e, w in enumerate(windows):
            on = (w.first_step <= k + 1) & (k + 1 <= w.last_step)
            np.testing.assert_allclose(
                world.state.pedestrians.position[e, : w.count][on], w.positions[k + 1][on], atol=1e-9
            )


def test_no_dataset_means_every_pedestrian_is_the_bases() -> None:
    from pedsimkit.core.scenarios import make_scene

    scene = make_scene("random", np.random.default_rng(1), "replay")
    replay_world = World([scene], WorldConfig(dt=DT), seed=3)
    orca_scene = make_scene("random", np.random.default_rng(1), "orca")
    orca_world = World([orca_scene], WorldConfig(dt=DT), seed=3)
    for _ in range(10):
        replay_world.step()
        orca_world.step()
    np.testing.assert_allclose(replay_world.state.pedestrians.position, orca_world.state.pedestrians.position)


@pytest.mark.parametrize("base", ["orca", "sfm"])
def test_conformance_kit(eth_like, base: str) -> None:
    path, _ = eth_like
    # One window for all environments: the kit's batch_invariant check rebuilds environment k alone
    # as environment 0 of a one-environment world, and windows are assigned by environment index.
    # Replayed people walk their recorded tracks, not toward the kit's scene goals: no goal-arrival check.
    report = check_behavior(
        Replay, {"dataset": str(path), "windows": [1.0], "window": 8.0, "base": base}, goal_arrival=False
    )
    assert report.passed, report


def test_bad_parameters(eth_like, tmp_path: Path) -> None:
    path, _ = eth_like
    registry = get_registry()
    missing = tmp_path / "missing.npz"
    with pytest.raises(DataError, match=re.escape(f"{missing}: no such dataset file")):
        Replay({"dataset": str(missing)})
    with pytest.raises(ConfigError, match=re.escape("the base cannot be 'replay' itself")):
        registry.behavior("replay", {"dataset": str(path), "base": "replay"})
    with pytest.raises(PluginError, match=re.escape("unknown behavior 'orcaa' (did you mean 'orca'?)")):
        Replay({"dataset": str(path), "base": "orcaa"})
    window = window_tracks(recorded_tracks(path), 0.0, 5.0, DT)
    world = _world(path, [replay_scene(window, None), replay_scene(window, None)], [0.0, 1.0, 2.0], 5.0)
    with pytest.raises(PluginError, match=re.escape("params.windows has 3 entries but the world has 2 environments")):
        world.step()
