import csv

import numpy as np
import pytest

SCENE = """\
dt: 0.1
obstacles:
  - [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]]
pedestrians:
  - {position: [-4.0, 0.0], goal: [4.0, 0.0], behavior: orca}
  - {position: [4.0, 0.5], goal: [-4.0, 0.5], behavior: sfm}
robots:
  - {position: [0.0, -4.0], goal: [0.0, 4.0], heading: 1.5708}
behaviors:
  orca: {neighbor_dist: 10.0, max_neighbors: 10, time_horizon: 5.0, time_horizon_obst: 5.0}
"""


def test_csv_contract(tmp_path, cli):
    scene = tmp_path / "scene.yaml"
    scene.write_text(SCENE)
    out = tmp_path / "traj.csv"
    result = cli("simulate", str(scene), "--steps", "30", "--out", str(out))
    assert result.returncode == 0, result.stderr
    rows = list(csv.reader(out.open()))
    assert rows[0] == ["step", "time", "id", "kind", "x", "y", "vx", "vy"]
    assert len(rows) == 1 + 31 * 3
    first = rows[1:4]
    assert [r[0] for r in first] == ["0", "0", "0"]
    assert [(r[2], r[3]) for r in first] == [("0", "pedestrian"), ("1", "pedestrian"), ("2", "robot")]
    assert [float(v) for v in first[0][4:]] == [-4.0, 0.0, 0.0, 0.0]  # starts at rest
    last = rows[-3:]
    assert last[0][0] == "30" and float(last[0][1]) == pytest.approx(3.0)
    assert float(last[0][4]) > -4.0  # the ORCA pedestrian walked toward its goal
    for key in ("robots_arrived", "collisions_robot_pedestrian", "collisions_robot_obstacle", "mean_pedestrian_speed"):
        assert key in result.stdout


def test_generated_scenario_is_reproducible(tmp_path, cli):
    outs = []
    for name in ("a.csv", "b.csv"):
        out = tmp_path / name
        result = cli(
            "simulate",
            "--scenario",
            "random",
            "--behavior",
            "orca:0.5,sfm:0.5",
            "--steps",
            "40",
            "--seed",
            "4",
            "--out",
            str(out),
        )
        assert result.returncode == 0, result.stderr
        outs.append(out.read_text())
    assert outs[0] == outs[1]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("pedestrians: [{position: [0, 0]}]\n", "pedestrians[0].goal: Field required"),
        ("pedestrians: [{position: [0, 0], goal: [1, x]}]\n", "pedestrians[0].goal"),
        ("pedestrians: [{position: [0, 0], goal: [1, 1], behavior: nope}]\n", "unknown behavior 'nope'"),
        (
            "obstacles: [[[0, 0], [2, 0], [1, 0.5], [2, 2], [0, 2]]]\npedestrians: []\n",
            "obstacles[0]: polygon is not convex",
        ),
        (
            "obstacles: [[[0, 0], [1, 0], [1, 1]]]\npedestrians: [{position: [0.7, 0.3], goal: [5, 5]}]\n",
            "pedestrians[0].position: the start (0.7, 0.3) overlaps obstacles[0]",
        ),
        (
            "pedestrians: [{position: [0, 0], goal: [5, 5]}, {position: [0.1, 0], goal: [5, 0]}]\n",
            "overlaps pedestrians[0]",
        ),
        ("dt: -1\npedestrians: []\n", "dt: Input should be greater than 0"),
        ("pedestrians: [\n", "invalid YAML"),
    ],
)
def test_bad_scenario_files(tmp_path, cli, text, message):
    scene = tmp_path / "bad.yaml"
    scene.write_text(text)
    result = cli("simulate", str(scene), "--steps", "2")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert lines[-1].startswith("error: ") and message in lines[-1], result.stderr
    assert "Traceback" not in result.stderr


def test_missing_file_and_unknown_scenario(tmp_path, cli):
    result = cli("simulate", str(tmp_path / "nope.yaml"))
    assert result.returncode == 2 and "cannot read scenario file" in result.stderr
    result = cli("simulate", "--scenario", "circle")
    assert result.returncode == 2 and "did you mean 'circular'" in result.stderr


def test_output_is_not_left_half_written(tmp_path, cli):
    out = tmp_path / "traj.csv"
    out.write_text("previous content\n")
    scene = tmp_path / "bad.yaml"
    scene.write_text("pedestrians: [{position: [0, 0], goal: [1, 1], behavior: nope}]\n")
    cli("simulate", str(scene), "--out", str(out))
    assert out.read_text() == "previous content\n"
    assert list(tmp_path.glob(".traj.csv*")) == []


def test_mean_speed_of_free_walkers(tmp_path, cli):
    scene = tmp_path / "free.yaml"
    scene.write_text(
        "pedestrians:\n  - {position: [0, 0], goal: [30, 0], behavior: constant-velocity, max_speed: 0.5}\n"
    )
    out = tmp_path / "t.csv"
    result = cli("simulate", str(scene), "--steps", "20", "--out", str(out))
    assert result.returncode == 0
    data = np.genfromtxt(out, delimiter=",", skip_header=1, usecols=(4, 5))
    assert data[-1, 0] == pytest.approx(20 * 0.1 * 0.5)
