"""The realism score on synthetic recordings whose answers are known, and on ETH/UCY when present."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from realism_synthetic import ANNOTATION_DT, HEAD_ON, SEPARATED, Walker, write_obsmat
from scipy.stats import wasserstein_distance

from pedsimkit.core.plugins import get_registry
from pedsimkit.errors import ConfigError
from pedsimkit.eval._realism_tracks import load_scene
from pedsimkit.eval.realism import (
    METRICS,
    RealismConfig,
    _w1,
    load_scenes,
    realism,
    score_behavior,
    score_behaviors,
    scored_tracks,
)

FAST = RealismConfig(bootstrap=50)


@pytest.fixture
def separated(tmp_path):
    return load_scene("separated", write_obsmat(tmp_path / "separated" / "obsmat.txt", SEPARATED))


@pytest.fixture
def head_on(tmp_path):
    return load_scene("head_on", write_obsmat(tmp_path / "head_on" / "obsmat.txt", HEAD_ON))


def test_scene_tracks_follow_the_file(separated):
    assert separated.frame_dt == pytest.approx(ANNOTATION_DT)
    assert separated.ids.tolist() == [1, 3, 2]  # by first sample, then id
    walker = SEPARATED[0]
    u = 0
    got = separated.positions[separated.first[u] : separated.last[u] + 1, u]
    np.testing.assert_allclose(got, walker.positions(), atol=1e-6)
    assert separated.preferred_speed[u] == pytest.approx(1.2)
    assert scored_tracks(separated, FAST).tolist() == [0, 2]  # the one standing about is not scored


def test_straight_walkers_alone_are_reproduced_by_both_references(separated):
    for name in ("constant-velocity", "keep-velocity"):
        score, _ = score_behavior(separated, name, FAST)
        m = score.metrics
        assert m["ade"].value < 0.02, name
        assert m["ade_4.8"].value < 0.02, name
        assert m["speed_w1"].value < 0.05, name
        assert m["path_ratio"].value == pytest.approx(1.0, abs=0.03), name
        assert m["overlap"].value == 0.0
        assert m["ade"].count == 2
    score, _ = score_behavior(separated, "constant-velocity", FAST)
    assert score.metrics["arrival"].value == 1.0
    # Arrives within the goal tolerance (0.3 m) of the end: up to 0.3 / 1.0 m/s earlier.
    assert 0.95 < score.metrics["time_ratio"].value <= 1.0


def test_standing_still_scores_the_distance_walked(separated):
    score, _ = score_behavior(separated, "static", FAST)
    # Walker 1 (1.2 m/s) and walker 2 (1.0 m/s): the error at 0.4 k s is v * 0.4 k.
    ade_48 = np.mean([v * np.mean(np.arange(1, 13) * ANNOTATION_DT) for v in (1.2, 1.0)])
    assert score.metrics["ade_4.8"].value == pytest.approx(ade_48, abs=1e-6)
    assert score.metrics["fde"].value == pytest.approx(np.mean([1.2 * 8.0, 1.0 * 8.0]), abs=1e-6)
    assert score.metrics["arrival"].value == 0.0
    assert math.isnan(score.metrics["time_ratio"].value)
    assert score.metrics["path_ratio"].value == 0.0
    lo, hi = score.metrics["ade_4.8"].low, score.metrics["ade_4.8"].high
    assert lo <= score.metrics["ade_4.8"].value <= hi


def test_recorded_people_walk_their_recordings(head_on):
    # Straight at the goal, the simulated walker meets the recorded one exactly as in the recording.
    score, samples = score_behavior(head_on, "constant-velocity", FAST)
    np.testing.assert_allclose(samples["min_dist_sim"], samples["min_dist_rec"], atol=0.05)
    assert score.metrics["overlap"].value == 1.0
    assert score.metrics["min_dist_w1"].value < 0.05


def test_a_batch_equals_its_tracks_one_at_a_time(tmp_path):
    walkers = [*HEAD_ON, Walker(5, 2, (1.0, -3.0), (0.3, 0.9), 15), Walker(6, 1, (6.0, 3.0), (-0.8, -0.8), 12)]
    scene = load_scene("mixed", write_obsmat(tmp_path / "obsmat.txt", walkers))
    together, _ = score_behavior(scene, "sfm", FAST.model_copy(update={"batch_size": 64}))
    alone, _ = score_behavior(scene, "sfm", FAST.model_copy(update={"batch_size": 1}))
    for key in ("ade", "fde", "path_ratio"):
        np.testing.assert_allclose(together.per_track[key], alone.per_track[key], atol=1e-9, err_msg=key)
    again, _ = score_behavior(scene, "sfm", FAST.model_copy(update={"batch_size": 64}))
    np.testing.assert_array_equal(together.simulated.positions, again.simulated.positions)


def test_strategies_run_together_equal_their_runs_alone(tmp_path):
    walkers = [*HEAD_ON, Walker(5, 2, (1.0, -3.0), (0.3, 0.9), 15), Walker(6, 1, (6.0, 3.0), (-0.8, -0.8), 12)]
    scene = load_scene("mixed", write_obsmat(tmp_path / "obsmat.txt", walkers))
    names = ["sfm", "orca", "constant-velocity", "static"]
    if "distracted" in get_registry().names("behavior"):
        names.append("distracted")  # draws from its environment's generator: the same stream jointly
    for mode in ("focal", "all"):
        config = FAST.model_copy(update={"mode": mode})
        joint = score_behaviors(scene, dict.fromkeys(names), config)
        for name in names:
            alone, _ = score_behavior(scene, name, config)
            together = joint[name][0]
            assert together.simulated is not None and alone.simulated is not None
            np.testing.assert_array_equal(together.simulated.positions, alone.simulated.positions, err_msg=name)
            np.testing.assert_array_equal(together.simulated.nearest, alone.simulated.nearest, err_msg=name)
            assert together.metrics == alone.metrics, name
    # The walkers do interact: the strategies differ, so equality above is not trivial.
    assert joint["sfm"][0].metrics["ade"] != joint["constant-velocity"][0].metrics["ade"]


def test_bootstrap_w1_equals_scipy_per_resample():
    rng = np.random.default_rng(3)
    sim = rng.normal(1.0, 0.3, (12, 7))
    rec = rng.normal(1.2, 0.2, (12, 7))
    sim[rng.random(sim.shape) < 0.2] = np.nan  # tracks of different lengths
    rec[:, 5:] = np.nan
    weights = rng.multinomial(12, np.full(12, 1 / 12), size=30).astype(float)
    got = _w1(sim, rec, weights)
    for row, w in zip(got, weights, strict=True):
        ws, wr = np.broadcast_to(w[:, None], sim.shape), np.broadcast_to(w[:, None], rec.shape)
        fs, fr = np.isfinite(sim) & (ws > 0), np.isfinite(rec) & (wr > 0)
        assert row == pytest.approx(wasserstein_distance(sim[fs], rec[fr], ws[fs], wr[fr]), rel=1e-12, abs=1e-12)
    assert _w1(sim, rec)[0] == pytest.approx(wasserstein_distance(sim[np.isfinite(sim)], rec[np.isfinite(rec)]))
    assert np.isnan(_w1(sim, np.full_like(rec, np.nan))).all()


def test_everyone_simulated_mode(separated):
    config = FAST.model_copy(update={"mode": "all"})
    score, _ = score_behavior(separated, "constant-velocity", config)
    assert score.metrics["ade"].value < 0.02
    assert score.metrics["arrival"].value == 1.0
    # Walker 2 enters 2 s after the start: it too keeps its recorded initial velocity.
    score, _ = score_behavior(separated, "keep-velocity", config)
    assert score.metrics["ade"].value < 0.02 and score.metrics["ade"].count == 2


def test_pooled_scores_and_references_are_included(separated, head_on):
    result = realism({"separated": separated, "head_on": head_on}, ["static"], FAST)
    names = {(s.scene, s.behavior) for s in result.scores}
    for scene in ("separated", "head_on", "all"):
        for name in ("static", "constant-velocity", "keep-velocity"):
            assert (scene, name) in names
    pooled = result.score("static", "all")
    assert pooled.metrics["ade"].count == 4
    assert set(pooled.metrics) == set(METRICS)
    assert result.recorded["head_on"]["overlap"].value == 1.0


def test_bad_inputs_name_the_problem(tmp_path, separated):
    with pytest.raises(ConfigError, match="must divide the annotation interval"):
        score_behavior(separated, "static", FAST.model_copy(update={"dt": 0.3}))
    with pytest.raises(ConfigError, match="no such file or folder"):
        load_scenes([str(tmp_path / "missing.txt")])
    with pytest.raises(ConfigError, match="--data-root"):
        load_scenes(["zara01"], None)


def test_cli_writes_every_output(tmp_path, cli, separated):
    from realism_rrd import read_line_strips

    data = separated.source
    out = tmp_path / "out"
    out.mkdir()
    result = cli(
        "realism", data, "--behavior", "static", "--bootstrap", "20",
        "--markdown", str(out / "t.md"), "--json", str(out / "t.json"), "--png", str(out / "t.png"),
        "--rrd", str(out / "t.rrd"),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "constant-velocity" in result.stdout and "keep-velocity" in result.stdout
    table = (out / "t.md").read_text()
    assert table.startswith("| scene | behavior |") and "| separated | static |" in table
    body = json.loads((out / "t.json").read_text())
    rows = {s["behavior"]: s for s in body["scores"]}
    assert rows["static"]["metrics"]["arrival"]["value"] == 0.0
    assert (out / "t.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    strips = read_line_strips(out / "t.rrd")
    assert {"/separated/recorded", "/separated/static", "/separated/constant-velocity"} <= set(strips)
    np.testing.assert_allclose(strips["/separated/recorded"][0], SEPARATED[0].positions(), atol=1e-4)


def test_cli_errors_are_one_line(cli, separated):
    result = cli("realism", separated.source, "--behavior", "no-such-strategy", "--bootstrap", "0")
    assert result.returncode == 2
    assert result.stderr.startswith("error: unknown behavior 'no-such-strategy'")
    assert "Traceback" not in result.stderr
    result = cli("realism", separated.source, "--dt", "0.3")
    assert result.returncode == 2 and "must divide" in result.stderr


def test_a_third_party_plugin_is_scored(separated):
    if "distracted" not in get_registry().names("behavior"):
        pytest.skip("the example plug-in pedsimkit-distracted is not installed")
    score, _ = score_behavior(separated, "distracted", FAST)
    assert score.metrics["ade"].count == 2 and np.isfinite(score.metrics["ade"].value)


def test_eth_ucy_scene_when_present(shared_data):
    root = shared_data / "opentraj"
    scenes = load_scenes(["zara01"], root)
    config = RealismConfig(max_tracks=8, bootstrap=50)
    result = realism(scenes, ["sfm", "static"], config)
    sfm, static = result.score("sfm"), result.score("static")
    assert sfm.metrics["ade"].count == 8
    assert sfm.metrics["ade_4.8"].value < static.metrics["ade_4.8"].value
    assert sfm.metrics["arrival"].value > 0.5


def test_everyone_simulated_on_a_real_scene(shared_data):
    """``--mode all`` on zara01's first 30 s: the crowd's own interactions are scored."""
    scene = load_scenes(["zara01"], shared_data / "opentraj")["zara01"]
    t0 = int(scene.first.min())
    early = scene.subset(scene.first < t0 + round(30.0 / scene.frame_dt))  # those who enter in the first 30 s
    config = RealismConfig(mode="all", bootstrap=50)
    names = ["sfm", "orca", "constant-velocity", "static"]
    everyone = score_behaviors(early, dict.fromkeys(names), config)
    focal = score_behaviors(
        early, dict.fromkeys(["sfm", "constant-velocity"]), config.model_copy(update={"mode": "focal"})
    )
    tracks = scored_tracks(early, config)
    assert tracks.size >= 10
    # Ignoring everyone, constant-velocity walks the same path whoever the others are (those entering
    # at t0 may start one step late: separated from a recorded partner they overlap).
    later = early.first[tracks] > t0
    np.testing.assert_allclose(
        everyone["constant-velocity"][0].per_track["ade"][later], focal["constant-velocity"][0].per_track["ade"][later],
        atol=1e-9,
    )  # fmt: skip
    # Standing still, every pedestrian's final error is its recorded displacement.
    np.testing.assert_allclose(everyone["static"][0].per_track["fde"], early.displacement[tracks], atol=1e-9)
    # With simulated neighbours SFM walks other paths than among the recordings ...
    assert not np.allclose(everyone["sfm"][0].per_track["ade"], focal["sfm"][0].per_track["ade"])
    for name in ("sfm", "orca"):
        m = everyone[name][0].metrics
        assert m["arrival"].value >= 0.9, name
        # ... and the avoiding strategies overlap each other less often than walkers who ignore everyone.
        assert m["overlap"].value < everyone["constant-velocity"][0].metrics["overlap"].value, name
        assert m["ade"].value < everyone["static"][0].metrics["ade"].value, name


def test_an_imported_dataset_is_scored_like_a_text_file(tmp_path):
    from testsupport import tracks as synthetic

    frames = 81  # 8 s at 10 Hz
    tracks = {
        7: synthetic.line_track(frames, (0.0, 0.0), (1.1, 0.0)),
        9: synthetic.line_track(frames, (40.0, 5.0), (0.0, -1.0)),
    }
    dataset = synthetic.make_dataset(synthetic.straight_robot(frames, 0.3, start=(0.0, -20.0)), tracks)
    path = synthetic.save(dataset, tmp_path / "recording.npz")
    scene = load_scene("recording", path, frame_dt=0.4)
    assert scene.ids.tolist() == [7, 9] and scene.duration.tolist() == pytest.approx([8.0, 8.0])
    score, _ = score_behavior(scene, "constant-velocity", FAST)
    assert score.metrics["ade"].count == 2 and score.metrics["ade"].value < 0.02
