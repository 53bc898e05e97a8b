"""``pedsimkit validate``: the command's contract, bad input, and ETH/UCY end to end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from testsupport.tracks import line_track, make_dataset, straight_robot

from pedsimkit.cli.main import main


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """30 s of a robot driving at 0.5 m/s past two pedestrians, with cmd_vel."""
    t_count = 300
    robot = straight_robot(t_count, 0.5)
    tracks = {1: line_track(t_count, (6.0, 3.0), (0.0, -0.4)), 2: line_track(t_count, (14.0, -1.0), (-0.3, 0.1))}
    d = make_dataset(robot, tracks, cmd_vel=np.tile([0.5, 0.0], (t_count, 1)))
    return d.save(tmp_path_factory.mktemp("cli") / "recording.npz")


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(["validate", *args])
    out, err = capsys.readouterr()
    return code, out, err


def test_learned_policy_both_modes_and_json(capsys, recording: Path, psd_policy: Path, tmp_path: Path) -> None:
    out_json, out_jsonl, out_rrd = tmp_path / "v.json", tmp_path / "v.jsonl", tmp_path / "v.rrd"
    code, out, err = _run(
        capsys,
        str(psd_policy),
        str(recording),
        "--window",
        "10",
        "--horizon",
        "1.0",
        "--reactive",
        "sfm:1.5",
        "--json",
        str(out_json),
        "--jsonl",
        str(out_jsonl),
        "--rrd",
        str(out_rrd),
    )
    assert code == 0, err
    assert "**open loop:" in out and "**replay:" in out
    header = next(line for line in out.splitlines() if line.startswith("| metric | non-reactive"))
    assert header == (
        "| metric | non-reactive: policy | non-reactive: straight | reactive sfm:1.5: policy | "
        "reactive sfm:1.5: straight | recorded |"
    )
    assert "note: the recording has no laser scans" in out
    data = json.loads(out_json.read_text())
    assert data["mode"] == "both" and data["frames"] == 300 and data["synthetic_robot"] is False
    assert data["open_loop"]["config"]["horizon"] == 1.0 and data["open_loop"]["frames_with_cmd_vel"] == 300
    assert 0.0 <= data["open_loop"]["policy"]["predicted_collision_rate"] <= 1.0
    assert data["open_loop"]["command_agreement"] is True and "mae_v" in data["open_loop"]["policy"]
    assert "mae_v" not in data["open_loop"]["straight"] and data["open_loop"]["straight"]["mean_v"] > 0.5
    assert len(data["open_loop"]["distribution"]["policy_action_counts"]) == 28
    replay = data["replay"]
    runs = [(r["mode"], r["policy"], r["trigger_radius"]) for r in replay["runs"]]
    name = str(psd_policy)
    assert runs == [
        ("non-reactive", name, 0.0),
        ("non-reactive", "straight", 0.0),
        ("reactive sfm:1.5", name, 1.5),
        ("reactive sfm:1.5", "straight", 1.5),
    ]
    assert [w["start_s"] for w in replay["windows"]] == [0.0, 5.0, 10.0, 15.0]
    assert all(r["avoidable"]["episodes"] == 4 for r in replay["runs"]) and replay["recorded"]["episodes"] == 4
    assert set(data["wall_time_s"]) == {"open_loop", "replay"}
    # One line per window and run (4 runs, the recorded robot), each consistent with the episodes in the JSON.
    lines = [json.loads(line) for line in out_jsonl.read_text().splitlines()]
    assert len(lines) == 5 * 4 and lines == replay["results"]
    first = replay["runs"][0]["episodes"]
    assert [r["outcome"] for r in lines[:4]] == [e["outcome"] for e in first]
    assert {"window", "start_s", "outcome", "min_clearance_m", "flags", "ttc_start_s", "ade_4.8"} <= set(lines[0])
    assert out_rrd.stat().st_size > 0 and not list(tmp_path.glob(".v.rrd.*"))
    # Every window of every mode is in the recording (read back with rerun's reader), then the recorded frames.
    from rerun.chunk import RrdReader

    texts = []
    for chunk in RrdReader(str(out_rrd)).stream().to_chunks():
        batch = chunk.to_record_batch()
        for column in (n for n in batch.schema.names if "text" in n.lower()):
            texts += [str(v) for v in batch.column(column).to_pylist() if v]
    for mode in ("non-reactive", "reactive sfm:1.5"):
        for k, t0 in enumerate((0.0, 5.0, 10.0, 15.0)):
            assert any(f"{mode} replay, {name}, window {k} (t0 = {t0:.1f} s)" in t for t in texts), (mode, k)
    assert any("open loop (recorded frames)" in t for t in texts)


def test_world_state_policy_runs_the_replay_only(capsys, recording: Path) -> None:
    code, out, _ = _run(capsys, "orca", str(recording), "--window", "10", "--goal-horizon", "6")
    assert code == 0
    assert out.startswith("note: open loop skipped: policy 'orca' reads the world state")
    assert "**open loop" not in out and "goal 6 s ahead" in out


def _bad(capsys, *args: str) -> str:
    code, out, err = _run(capsys, *args)
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def test_bad_input_is_one_line_and_exit_2(capsys, recording: Path, sd_policy: Path, tmp_path: Path) -> None:
    missing = tmp_path / "missing.npz"
    assert _bad(capsys, "orca", str(missing)) == f"error: {missing}: no such dataset file"
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(b"PK\x03\x04 not really a zip file")
    assert _bad(capsys, "orca", str(corrupt)).startswith(f"error: {corrupt}: not a readable .npz dataset (")
    empty = make_dataset(np.zeros((0, 3)), {}).save(tmp_path / "empty.npz")
    assert _bad(capsys, "orca", str(empty)) == f"error: {empty}: the dataset has no frames"
    assert "reads only the sensor map: it would see nobody" in _bad(capsys, str(sd_policy), str(recording))
    assert _bad(capsys, "straight", str(recording), "--mode", "open-loop").endswith("; use --mode replay")
    assert _bad(capsys, "orca", str(recording), "--mode", "closed") == (
        "error: --mode: expected one of open-loop, replay, both, got 'closed'"
    )
    assert "unknown behavior 'sfn' (did you mean 'sfm'?)" in _bad(capsys, "orca", str(recording), "--reactive", "sfn")
    assert _bad(capsys, "orca", str(recording), "--reactive", "orca:-1") == (
        "error: --reactive: expected STRATEGY:DIST with DIST > 0 m (e.g. orca:2.0), got 'orca:-1'"
    )
    assert "--goal-horizon: 25 s is longer than the window (20 s)" in _bad(
        capsys, "orca", str(recording), "--goal-horizon", "25"
    )
    assert _bad(capsys, "orca", str(recording), "--bounds", "0,0,1").startswith("error: --bounds: expected")
    assert _bad(capsys, str(tmp_path / "nope.pt"), str(recording)).endswith("policy checkpoint not found")
    assert "unknown policy 'orka'" in _bad(capsys, "orka", str(recording))
    assert _bad(capsys, "orca", str(recording), "--collision-margin", "-0.1").startswith("error: --collision-margin")


def test_outputs_are_checked_before_any_work_and_none_is_left_behind(capsys, recording: Path, tmp_path: Path) -> None:
    for flag in ("--json", "--jsonl", "--rrd"):
        target = tmp_path / "missing_dir" / "out"
        code, out, err = _run(
            capsys,
            "orca",
            str(recording),
            flag,
            str(target),
            "--rrd" if flag != "--rrd" else "--jsonl",
            str(tmp_path / "other"),
        )
        assert code == 2 and err == f"error: {flag}: the directory {target.parent} does not exist\n"
        assert out == ""  # failed before the replay ran
        assert list(tmp_path.iterdir()) == []
    same = tmp_path / "same.json"
    assert "must be different files" in _bad(capsys, "orca", str(recording), "--json", str(same), "--jsonl", str(same))
    # A failing run (here: a world-state policy in open loop) leaves no recording behind.
    rrd = tmp_path / "v.rrd"
    _bad(capsys, "orca", str(recording), "--mode", "open-loop", "--rrd", str(rrd))
    assert list(tmp_path.iterdir()) == []


def test_a_bag_where_a_dataset_is_expected(capsys, tmp_path: Path) -> None:
    from rosbags.rosbag1 import Writer

    bag = tmp_path / "real.bag"
    with Writer(bag):
        pass
    assert _bad(capsys, "orca", str(bag)) == (
        f"error: {bag}: this is a ROS1 bag, not a dataset: import it first with "
        f"`pedsimkit import-bag {bag} --out DATASET.npz`"
    )
    renamed = tmp_path / "real.npz"
    renamed.write_bytes(bag.read_bytes())
    assert "this is a ROS1 bag, not a dataset" in _bad(capsys, "orca", str(renamed))


def test_help_lists_the_options(cli) -> None:
    result = cli("validate", "--help")
    assert result.returncode == 0
    for option in (
        "--mode",
        "--horizon",
        "--reactive",
        "--collision-ma",  # rich's help may shorten the longest names
        "--jsonl",
        "--rrd",
        "--window",
        "--stride",
        "--goal-horizon",
        "--json",
        "--bounds",
        "--exclude-id",
    ):
        assert option in result.stdout


def test_eth_ucy_end_to_end(shared_data: Path, tmp_path: Path, cli, psd_policy: Path) -> None:
    """convert-trajectories (a virtual robot crossing UCY zara01) -> import-bag -> validate."""
    obsmat = shared_data / "opentraj" / "UCY" / "zara01" / "obsmat.txt"
    if not obsmat.is_file():
        pytest.skip(f"{obsmat} is not present")
    bag, dataset = tmp_path / "zara01.mcap", tmp_path / "zara01.npz"
    steps = [
        ("convert-trajectories", str(obsmat), "--virtual-robot=-2,2,-2,24", "--robot-speed", "0.4", "--out", str(bag)),
        ("import-bag", str(bag), "--out", str(dataset), "--rate", "10"),
    ]
    for step in steps:
        done = cli(*step)
        assert done.returncode == 0, done.stderr
    out_json = tmp_path / "orca.json"
    done = cli("validate", "orca", str(dataset), "--json", str(out_json))
    assert done.returncode == 0, done.stderr
    orca = json.loads(out_json.read_text())["replay"]
    assert len(orca["windows"]) == 4 and orca["skipped_windows"] == 0  # 55 s of recording, 20 s windows every 10 s
    reactive = next(r for r in orca["runs"] if r["mode"] == "reactive orca:2.0" and r["policy"] == "orca")
    flagged = sum(w["unavoidable_start"] for w in orca["windows"])
    assert reactive["avoidable"]["episodes"] == 4 - flagged
    assert set(reactive["avoidable"].get("by_strategy", {})) <= {"replay", "orca"}
    assert any(e["extra"]["handed_over"] > 0 for e in reactive["episodes"])  # real people met the robot
    non_reactive = next(r for r in orca["runs"] if r["mode"] == "non-reactive" and r["policy"] == "orca")
    assert all(e["extra"]["handed_over"] == 0 for e in non_reactive["episodes"])  # nobody reacts
    learned_json = tmp_path / "learned.json"
    done = cli("validate", str(psd_policy), str(dataset), "--mode", "open-loop", "--json", str(learned_json))
    assert done.returncode == 0, done.stderr
    assert "note: the recorded robot is synthetic (virtual-robot from convert-trajectories)" in done.stdout
    learned = json.loads(learned_json.read_text())["open_loop"]
    assert learned["frames_with_cmd_vel"] > 500 and learned["command_agreement"] is False
    assert "mae_v" not in learned["policy"] and "within_tolerance" not in learned["policy"]
    # The recorded robot drove 0.4 m/s straight through the crowd: some of its rollouts hit someone.
    assert 0.0 < learned["recorded"]["predicted_collision_rate"] < 1.0
    assert learned["recorded"]["mean_v"] == pytest.approx(0.4, abs=0.01)
