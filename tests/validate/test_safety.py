"""Safety in validation: laser clearance (synthetic geometry and a real laser bag), unavoidable starts,
ADE/FDE from the recorded path, and the synthetic-robot rule."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from testsupport.tracks import line_track, make_dataset, straight_robot

from pedsimkit.eval._replay_open_loop import (
    OpenLoopConfig,
    clearance_summary,
    laser_clearance_now,
    predicted_laser_clearance,
    quantile_interval,
    straight_commands,
)
from pedsimkit.eval.validate import ReplayConfig, validate
from pedsimkit.io import Bag, ImportOptions, import_bag

T = 20


def _wall_dataset(with_person: bool = False):
    """A robot standing at the origin facing +x, a wall of returns at x = 1 m (2 cm apart); optionally a
    tracked person at (0.5, 0) whose legs are returns at x = 0.45 and 0.55 m."""
    wall = np.stack([np.full(101, 1.0), np.linspace(-1.0, 1.0, 101)], axis=-1)
    points = [wall]
    tracks = {}
    if with_person:
        points.append(np.array([[0.45, 0.0], [0.55, 0.0]]))
        tracks = {7: line_track(T, (0.5, 0.0), (0.0, 0.0))}
    laser = np.tile(np.concatenate(points)[None], (T, 1, 1))
    return make_dataset(straight_robot(T, 0.0), tracks, laser_points=laser)


def test_predicted_laser_clearance_against_a_wall() -> None:
    d = _wall_dataset()
    cfg = OpenLoopConfig(horizon=1.5)
    commands = np.array([[0.0, 0.0], [0.5, 0.0], [0.6, 0.0]])
    clearance = predicted_laser_clearance(d, np.repeat(commands, [T - 2, 1, 1], axis=0), cfg)
    # Standing: 1 m - 0.17 m; 0.5 m/s for 1.5 s stops 0.25 m short; 0.6 m/s ends 0.1 m short, inside the footprint.
    np.testing.assert_allclose(clearance[[0, T - 2, T - 1]], [0.83, 0.08, -0.07], atol=1e-6)
    rows = clearance_summary(clearance, cfg, "laser")
    assert rows["laser_collision_rate"][0] == pytest.approx(1 / T)  # only -0.07 is below the 0.05 m margin
    assert rows["laser_near_rate"][0] == pytest.approx(2 / T) and rows["laser_min"][0] == pytest.approx(-0.07)
    np.testing.assert_allclose(laser_clearance_now(d), np.full(T, 0.83), atol=1e-6)


def test_a_tracked_persons_returns_are_not_static() -> None:
    d = _wall_dataset(with_person=True)
    cfg = OpenLoopConfig(horizon=1.5)
    # The legs at 0.45 m are the person's: the rollout meets the wall, the person is the tracks' business.
    clearance = predicted_laser_clearance(d, np.tile([0.5, 0.0], (T, 1)), cfg)
    np.testing.assert_allclose(clearance, 0.08, atol=1e-6)
    # Where the robot stands, every return counts: the nearest is a leg.
    np.testing.assert_allclose(laser_clearance_now(d), 0.45 - 0.17, atol=1e-6)
    # No laser in a dataset: NaN (not measured), never 0 or inf.
    plain = make_dataset(straight_robot(T, 0.0), {})
    assert np.isnan(predicted_laser_clearance(plain, np.zeros((T, 2)), cfg)).all()
    assert np.isnan(laser_clearance_now(plain)).all() and clearance_summary(laser_clearance_now(plain), cfg, "x") == {}


def test_quantile_intervals_and_straight_commands() -> None:
    values = np.arange(1.0, 101.0)
    median, low, high = quantile_interval(values, 0.5)
    assert median == 50.0 and low < 50.0 < high and high - low < 25
    assert quantile_interval(np.array([1.0, np.inf, np.inf]), 0.5)[0] == math.inf  # nothing in range: inf
    assert all(math.isnan(v) for v in quantile_interval(np.array([np.nan]), 0.5))
    goal = np.array([[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.01, 0.0, 0.0]])
    np.testing.assert_allclose(straight_commands(goal), [[0.6, 0.0], [0.0, 0.9], [0.1, 0.0]])


def test_unavoidable_start_is_flagged_and_reported_apart(tmp_path: Path) -> None:
    """Window 0 starts with a pedestrian 0.6 m ahead running at the robot at 1.9 m/s (contact in 0.07 s)."""
    robot = straight_robot(100, 0.5)
    tracks = {1: line_track(100, (0.6, 0.0), (-1.9, 0.0), last=10), 2: line_track(100, (40.0, 9.0), (0.0, 0.0))}
    path = make_dataset(robot, tracks).save(tmp_path / "d.npz")
    result = validate("straight", path, "replay", replay_config=ReplayConfig(window=4.0, stride=2.0))
    assert [s["unavoidable"] for s in result.starts] == [True, False, False]  # starts 0, 2 and 4 s
    assert result.starts[0]["ttc_s"] == pytest.approx(0.1)  # the first 0.1 s sample after contact
    assert result.starts[1]["ttc_s"] == math.inf
    run = result.runs[0]
    assert run.summary.episodes == 2 and run.unavoidable is not None and run.unavoidable.episodes == 1
    assert run.unavoidable.mean("collision_pedestrian_rate") == 1.0 and run.summary.mean("success_rate") == 1.0
    assert any("1 of 3 window(s) start in an unavoidable collision" in note for note in result.notes)
    rows = [r for r in result.to_json()["replay"]["results"] if r["window"] == 0]
    assert all(r["flags"] == ["unavoidable_start"] for r in rows)


def test_ade_fde_is_zero_for_a_robot_on_the_recorded_path(tmp_path: Path) -> None:
    """`straight` drives the recorded robot's line at its speed (0.6 m/s): its path is the recorded one."""
    config = ReplayConfig(window=20.0, goal_horizon=20.0)  # the goal 12 m away: no arrival before 4.8 s
    far = {1: line_track(300, (5.0, 30.0), (0.0, 0.0))}
    path = make_dataset(straight_robot(300, 0.6), far).save(tmp_path / "d.npz")
    result = validate("straight", path, "replay", replay_config=config, reactive=())
    assert [r.mode.name for r in result.runs] == ["non-reactive"]
    for key in ("ade_2.4", "fde_2.4", "ade_4.8", "fde_4.8"):
        assert result.runs[0].imitation[key][0] == pytest.approx(0.0, abs=1e-6), key
    slow = make_dataset(straight_robot(300, 0.3), far).save(tmp_path / "slow.npz")
    behind = validate("straight", slow, "replay", replay_config=config, reactive=())
    # At 0.6 m/s against a recorded 0.3 m/s the gap grows 0.3 m per s: 1.44 m after 4.8 s.
    assert behind.runs[0].imitation["fde_4.8"][0] == pytest.approx(1.44, abs=1e-6)
    assert behind.runs[0].imitation["ade_2.4"][0] == pytest.approx(0.3 * np.mean(np.arange(1, 25) * 0.1), abs=1e-6)


@pytest.fixture
def demo_bag(shared_data: Path) -> Path:
    path = shared_data / "leg_tracker" / "demo_stationary_simple_environment.bag"
    if not path.is_file():
        pytest.skip(f"{path} is not present")
    return path


def test_laser_only_bag_validates_in_open_loop(demo_bag: Path, tmp_path: Path, cli, psd_policy: Path) -> None:
    """A real laser-only recording (no tracks, no odometry): the laser clearance is measured and predicted."""
    dataset = tmp_path / "demo.npz"
    done = cli("import-bag", str(demo_bag), "--out", str(dataset))
    assert done.returncode == 0, done.stderr
    out = tmp_path / "v.json"
    jsonl = tmp_path / "w.jsonl"
    # About 10 s alone; the limit leaves room for a machine shared with a training run.
    done = cli("validate", str(psd_policy), str(dataset), "--json", str(out), "--jsonl", str(jsonl), timeout=1200)
    assert done.returncode == 0, done.stderr
    assert "note: replay skipped:" in done.stdout and "no window in which the recorded robot moves" in done.stdout
    assert "| laser: predicted collision rate |" in done.stdout
    assert "people: predicted collision rate" not in done.stdout  # nobody is tracked: no rate that says nothing
    data = json.loads(out.read_text())
    ol = data["open_loop"]
    assert ol["frames_with_laser"] == data["frames"] == 1260 and "replay" not in data
    # Independently: the stationary robot's clearance is the nearest valid range of each frame's scan - 0.17 m.
    stamps, nearest = [], []
    with Bag([demo_bag]) as bag:
        for _, _, msg in bag.messages(["/scan"]):
            r = np.asarray(msg.ranges, np.float64)
            ok = np.isfinite(r) & (r >= msg.range_min) & (r <= msg.range_max)
            stamps.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            nearest.append(r[ok].min())
    d = import_bag([demo_bag], ImportOptions()).dataset
    used = np.searchsorted(np.asarray(stamps), d.stamp_ns, side="right") - 1
    expected = np.asarray(nearest)[used] - 0.17
    assert ol["recorded"]["measured_laser_min"] == pytest.approx(expected.min(), abs=1e-5)
    assert ol["recorded"]["measured_laser_p50"] == pytest.approx(
        np.quantile(expected, 0.5, method="inverted_cdf"), abs=1e-5
    )
    for row in ("policy", "straight", "recorded"):
        assert 0.0 <= ol[row]["laser_collision_rate"] <= 1.0 and ol[row]["laser_min"] is not None
        low, high = ol[row]["laser_p05_ci95"]
        assert low <= ol[row]["laser_p05"] <= high
    # The standing robot and `straight` (whose target is where it stands) predict exactly what was measured.
    assert ol["straight"]["laser_min"] == pytest.approx(ol["recorded"]["measured_laser_min"], abs=1e-5)
    assert jsonl.read_text() == ""  # no replay window


def test_ego_pedestrian_keeps_agreement_and_gets_ade(shared_data: Path, tmp_path: Path, cli) -> None:
    obsmat = shared_data / "opentraj" / "UCY" / "zara01" / "obsmat.txt"
    if not obsmat.is_file():
        pytest.skip(f"{obsmat} is not present")
    bag, dataset = tmp_path / "ego8.mcap", tmp_path / "ego8.npz"
    for step in (
        ("convert-trajectories", str(obsmat), "--ego-id", "8", "--out", str(bag)),
        ("import-bag", str(bag), "--out", str(dataset)),
    ):
        done = cli(*step)
        assert done.returncode == 0, done.stderr
    out = tmp_path / "v.json"
    done = cli("validate", "orca", str(dataset), "--goal-horizon", "6", "--reactive", "none", "--json", str(out))
    assert done.returncode == 0, done.stderr
    data = json.loads(out.read_text())
    assert data["synthetic_robot"] is False and "synthetic" not in done.stdout
    runs = data["replay"]["runs"]
    assert [(r["mode"], r["policy"]) for r in runs] == [("non-reactive", "orca"), ("non-reactive", "straight")]
    for run in runs:  # a real person's path to compare with: finite, positive distances
        assert 0.0 < run["imitation"]["ade_2.4"] <= run["imitation"]["ade_4.8"] < 5.0
    assert "ADE 4.8 s from the recorded path, m" in done.stdout
