"""``pedsimkit validate``: the command's contract, bad input, and ETH/UCY end to end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _synthetic import line_track, make_dataset, straight_robot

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
    out_json = tmp_path / "v.json"
    code, out, err = _run(
        capsys,
        str(psd_policy),
        str(recording),
        "--window",
        "10",
        "--horizon",
        "1.0",
        "--base",
        "sfm",
        "--trigger-radius",
        "1.5",
        "--json",
        str(out_json),
    )
    assert code == 0, err
    assert "**open loop:" in out and "**reactive replay:" in out and "base sfm, trigger 1.5 m" in out
    assert "note: the recording has no laser scans" in out
    data = json.loads(out_json.read_text())
    assert data["mode"] == "both" and data["frames"] == 300
    assert data["open_loop"]["config"]["horizon"] == 1.0 and data["open_loop"]["frames_with_cmd_vel"] == 300
    assert 0.0 <= data["open_loop"]["policy"]["predicted_collision_rate"] <= 1.0
    assert len(data["open_loop"]["distribution"]["policy_action_counts"]) == 28
    replay = data["replay"]
    assert replay["config"]["base"] == "sfm" and replay["config"]["trigger_radius"] == 1.5
    assert [w["start_s"] for w in replay["windows"]] == [0.0, 5.0, 10.0, 15.0]
    assert replay["policy"]["episodes"] == 4 == replay["recorded"]["episodes"]
    assert set(data["wall_time_s"]) == {"open_loop", "replay"}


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
    assert "unknown behavior 'sfn' (did you mean 'sfm'?)" in _bad(capsys, "orca", str(recording), "--base", "sfn")
    assert "--goal-horizon: 25 s is longer than the window (20 s)" in _bad(
        capsys, "orca", str(recording), "--goal-horizon", "25"
    )
    assert _bad(capsys, "orca", str(recording), "--bounds", "0,0,1").startswith("error: --bounds: expected")
    assert _bad(capsys, str(tmp_path / "nope.pt"), str(recording)).endswith("policy checkpoint not found")
    assert "unknown policy 'orka'" in _bad(capsys, "orka", str(recording))


def test_help_lists_the_options(cli) -> None:
    result = cli("validate", "--help")
    assert result.returncode == 0
    for option in (
        "--mode",
        "--horizon",
        "--base",
        "--trigger-radius",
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
    assert orca["policy"]["episodes"] == 4
    assert set(orca["policy"]["by_strategy"]) <= {"replay", "orca"}
    assert any(e["extra"]["handed_over"] > 0 for e in orca["episodes"])  # real people met the robot
    learned_json = tmp_path / "learned.json"
    done = cli("validate", str(psd_policy), str(dataset), "--mode", "open-loop", "--json", str(learned_json))
    assert done.returncode == 0, done.stderr
    learned = json.loads(learned_json.read_text())["open_loop"]
    assert learned["frames_with_cmd_vel"] > 500
    # The recorded robot drove 0.4 m/s straight through the crowd: some of its rollouts hit someone.
    assert 0.0 < learned["recorded"]["predicted_collision_rate"] < 1.0
    assert learned["recorded"]["mean_v"] == pytest.approx(0.4, abs=0.01)
