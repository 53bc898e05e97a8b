import math

import pytest

from pedsimkit.eval.metrics import EpisodeRecord, mean_interval, summarize, wilson_interval


def episode(outcome="success", time=10.0, straight=8.0, dw=0.5, strategy="orca", min_dist=0.8, **kw):
    base = dict(
        scenario="s",
        seed=0,
        robot=0,
        outcome=outcome,
        steps=int(time * 10),
        time=time,
        straight_line_time=straight,
        path_length=5.0,
        angular_velocity_change=dw,
        min_pedestrian_distance=min_dist,
        intimate_fraction=0.0,
        personal_fraction=0.2,
        involved_strategy=strategy,
        episode_return=100.0,
    )
    base.update(kw)
    return EpisodeRecord(**base)


def test_hand_computed_episodes():
    eps = [
        episode(time=10.0, straight=8.0, dw=0.4),  # extra 2.0
        episode(time=9.0, straight=8.0, dw=0.6),  # extra 1.0
        episode("collision_pedestrian", strategy="sfm"),
        episode("timeout"),
    ]
    s = summarize(eps)
    assert s.episodes == 4
    assert s.mean("success_rate") == 0.5
    assert s.mean("collision_rate") == 0.25
    assert s.mean("collision_pedestrian_rate") == 0.25
    assert s.mean("timeout_rate") == 0.25
    # Extra time and angular-velocity change over successful episodes only.
    assert s.mean("extra_time") == pytest.approx(1.5)
    assert s.mean("angular_velocity_change") == pytest.approx(0.5)
    assert s.mean("time") == pytest.approx(9.5)


def test_breakdown_by_involved_strategy():
    eps = [
        episode(strategy="orca"),
        episode(strategy="orca", outcome="timeout"),
        episode("collision_pedestrian", strategy="sfm"),
        episode(strategy="sfm"),
    ]
    s = summarize(eps)
    assert set(s.by_strategy) == {"orca", "sfm"}
    assert s.by_strategy["orca"].mean("success_rate") == 0.5
    assert s.by_strategy["orca"].mean("timeout_rate") == 0.5
    assert s.by_strategy["sfm"].mean("collision_pedestrian_rate") == 0.5
    assert s.by_strategy["sfm"].episodes == 2


def test_wilson_interval_known_values():
    low, high = wilson_interval(50, 100)
    assert low == pytest.approx(0.4038, abs=1e-4) and high == pytest.approx(0.5962, abs=1e-4)
    low, high = wilson_interval(0, 20)
    assert low == 0.0 and high == pytest.approx(0.1611, abs=1e-4)
    assert all(math.isnan(x) for x in wilson_interval(0, 0))


def test_mean_interval():
    mean, low, high = mean_interval([1.0, 2.0, 3.0, float("nan")])
    assert mean == 2.0
    assert high - mean == pytest.approx(1.96 * 1.0 / math.sqrt(3))
    assert mean - low == pytest.approx(high - mean)


def test_json_has_no_nan():
    s = summarize([episode("timeout")])
    data = s.to_json()
    assert data["extra_time"] is None and data["success_rate"] == 0.0
    assert episode("timeout").to_json()["extra_time"] is None


def test_success_difference_interval_matches_newcombe_1998():
    # Newcombe (1998), Stat. Med. 17:873, Table II, method 10 (hybrid score): 56/70 - 48/80 and 9/10 - 3/10.
    from pedsimkit.eval.metrics import success_difference_interval

    diff, low, high = success_difference_interval(56, 70, 48, 80)
    assert diff == pytest.approx(0.2)
    assert (round(low, 4), round(high, 4)) == (0.0524, 0.3339)
    _, low, high = success_difference_interval(9, 10, 3, 10)
    assert (round(low, 4), round(high, 4)) == (0.1705, 0.8090)
    # It stays within [-1, 1] at the extremes, where a normal interval would not.
    _, low, high = success_difference_interval(10, 10, 0, 20)
    assert 0 < low < high <= 1.0
    assert all(math.isnan(x) for x in success_difference_interval(0, 0, 3, 10))
