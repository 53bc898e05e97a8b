"""Pedestrian tables (CSV, NPZ) referenced from a scenario file: the same scene as the YAML list,
and errors that name the file, the row and the field."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from pedsimkit.core.pedestrian_table import write_pedestrian_table
from pedsimkit.core.scenario_file import load_scenario_file
from pedsimkit.core.state import GoalMode
from pedsimkit.errors import ScenarioError

ENTRIES = [
    {"position": [0.0, 0.0], "goal": [5.0, 1.0]},
    {"position": [1.0, 0.0], "goal": [-5.0, 1.5], "behavior": "sfm", "radius": 0.25, "max_speed": 1.2},
    {"position": [2.0, 0.1], "goal": [3.0, 3.0], "velocity": [0.1, -0.2], "on_goal": "return"},
    {"position": [3.0, 0.0], "goal": [1.0, 1.0], "on_goal": "new_goal", "appear_time": 2.5, "leave_time": 9.0},
]


def _scenario(tmp_path: Path, pedestrians: object, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(
        yaml.safe_dump({"dt": 0.05, "robots": [{"position": [0, -3], "goal": [0, 3]}], "pedestrians": pedestrians})
    )
    return path


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_a_table_gives_the_scene_of_the_yaml_list(tmp_path: Path, suffix: str) -> None:
    listed, dt = load_scenario_file(_scenario(tmp_path, ENTRIES, "listed.yaml"))
    write_pedestrian_table(tmp_path / f"crowd{suffix}", listed.pedestrians)
    tabled, table_dt = load_scenario_file(_scenario(tmp_path, f"crowd{suffix}"))
    assert (tabled.pedestrians, tabled.robots, table_dt) == (listed.pedestrians, listed.robots, dt)
    assert tabled.pedestrians[3].on_goal is GoalMode.NEW_GOAL and tabled.pedestrians[1].behavior == "sfm"


def test_a_csv_with_only_the_required_columns_takes_the_defaults(tmp_path: Path) -> None:
    (tmp_path / "crowd.csv").write_text("position_x,position_y,goal_x,goal_y,radius\n0,0,4,4,\n1,0,4,5,0.2\n")
    scene, _ = load_scenario_file(_scenario(tmp_path, "crowd.csv"))
    first, second = scene.pedestrians
    assert (first.radius, first.behavior, first.leave_time, second.radius) == (0.3, "orca", np.inf, 0.2)


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("position_x,position_y,goal_x\n0,0,1\n", r"crowd\.csv: column 'goal_y': Field required"),
        ("position_x,position_y,goal_x,goal_y,speed\n0,0,1,1,2\n", r"column 'speed': Extra inputs are not permitted"),
        (
            "position_x,position_y,goal_x,goal_y,radius\n0,0,1,1,0.3\n1,0,1,1,-0.2\n",
            r"crowd\.csv \(line 3\): pedestrians\[1\]\.radius: Input should be greater than 0 \(got -0\.2\)",
        ),
        (
            "position_x,position_y,goal_x,goal_y\n0,0,1,x1\n",
            r"pedestrians\[0\]\.goal_y: Input should be a valid number.*\(got 'x1'\)",
        ),
        (
            "position_x,position_y,goal_x,goal_y,on_goal\n0,0,1,1,wander\n",
            r"pedestrians\[0\]\.on_goal: Input should be 'stop', 'return' or 'new_goal' \(got 'wander'\)",
        ),
        ("position_x,position_y,goal_x,goal_y\n0,0,1\n", r"pedestrians\[0\]: 3 values for 4 columns"),
        # Geometry is checked by the scene, naming the scenario file and the row.
        (
            "position_x,position_y,goal_x,goal_y\n0,0,1,1\n0.2,0,1,1\n",
            r"s\.yaml: pedestrians\[1\]\.position: the start overlaps pedestrians\[0\]",
        ),
    ],
)
def test_bad_tables_are_named(tmp_path: Path, body: str, message: str) -> None:
    (tmp_path / "crowd.csv").write_text(body)
    with pytest.raises(ScenarioError, match=message):
        load_scenario_file(_scenario(tmp_path, "crowd.csv"))


def test_missing_or_unknown_table_files(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"crowd\.csv: cannot read pedestrian table"):
        load_scenario_file(_scenario(tmp_path, "crowd.csv"))
    with pytest.raises(ScenarioError, match=r"a pedestrian table is a \.csv or \.npz file"):
        load_scenario_file(_scenario(tmp_path, "crowd.txt"))
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ScenarioError, match=r"bad\.npz: not a readable \.npz"):
        load_scenario_file(_scenario(tmp_path, "bad.npz"))
