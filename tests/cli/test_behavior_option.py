"""``--behavior NAME(k=v):W,...`` on simulate, evaluate and train: through the real command."""

from __future__ import annotations

from pathlib import Path

import pytest

SCENE = """\
bounds: [0.0, 0.0, 10.0, 6.0]
pedestrians:
  - {position: [1.0, 3.0], goal: [9.0, 3.0], behavior: orca}
  - {position: [9.0, 2.0], goal: [1.0, 2.0], behavior: orca}
"""


def _summary(stdout: str) -> dict[str, str]:
    return dict(line.split(None, 1) for line in stdout.splitlines() if line.strip() and " " in line.strip())


def test_simulate_parameters_take_effect(tmp_path: Path, cli) -> None:
    # distracted walks at speed_factor x max speed (0.5 m/s): 0.2 keeps every pedestrian at <= 0.1 m/s.
    slow = cli(
        "simulate", "--scenario", "random", "--steps", "15", "--behavior", "distracted(speed_factor=0.2,base=orca)"
    )
    assert slow.returncode == 0, slow.stderr
    assert 0.0 < float(_summary(slow.stdout)["mean_pedestrian_speed"]) <= 0.1
    scene = tmp_path / "scene.yaml"
    scene.write_text(SCENE)
    on_file = cli("simulate", str(scene), "--steps", "15", "--behavior", "distracted(speed_factor=0.2)")
    assert on_file.returncode == 0, on_file.stderr
    assert 0.0 < float(_summary(on_file.stdout)["mean_pedestrian_speed"]) <= 0.1
    plain = cli("simulate", str(scene), "--steps", "15")
    assert float(_summary(plain.stdout)["mean_pedestrian_speed"]) > 0.2


@pytest.mark.parametrize(
    ("command", "value", "message"),
    [
        (
            ("simulate", "--scenario", "random"),
            "sfm(gama=1)",
            "error: --behavior: sfm.gama: Extra inputs are not permitted (got 1)",
        ),
        (
            ("evaluate", "straight", "--scenario", "random-orca", "--episodes", "2"),
            "orca(time_horizon=-1):0.5,sfm:0.5",
            "error: --behavior: orca.time_horizon: Input should be greater than 0 (got -1)",
        ),
        (
            ("train", "configs/smoke.yaml"),
            "sfn",
            "error: --behavior: unknown behavior 'sfn' (did you mean 'sfm'?); known: ",
        ),
        (("simulate", "--scenario", "random"), "orca:x", "error: --behavior: 'orca:x': the weight 'x' is not a number"),
    ],
    ids=["simulate", "evaluate", "train", "weight"],
)
def test_bad_values_are_one_line_naming_the_flag_and_field(
    command: tuple[str, ...], value: str, message: str, cli
) -> None:
    result = cli(*command, "--behavior", value, cwd=Path(__file__).resolve().parents[2])
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(message), result.stderr
    assert "Traceback" not in result.stderr


def test_evaluate_and_train_accept_parameters(tmp_path: Path, cli) -> None:
    result = cli(
        "evaluate",
        "straight",
        "--scenario",
        "random",
        "--episodes",
        "2",
        "--batch",
        "2",
        "--behavior",
        "distracted(speed_factor=0.5):0.5,orca(time_horizon=3):0.5",
    )
    assert result.returncode == 0, result.stderr
    assert "random-distracted+orca" in result.stdout
    # train validates --behavior with the config; the next check (a run directory that is a file) then stops it.
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("")
    repo = Path(__file__).resolve().parents[2]
    train = cli(
        "train", "configs/smoke.yaml", "--behavior", "orca(time_horizon=3)", "--run-dir", str(blocker), cwd=repo
    )
    assert train.returncode == 2
    assert train.stderr.strip() == f"error: --run-dir: {blocker} exists and is not a directory"
