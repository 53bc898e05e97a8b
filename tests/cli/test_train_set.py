"""``pedsimkit train --set KEY=VALUE``: one config field overridden from the command line."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from pedsimkit.cli.train import parse_set_options
from pedsimkit.errors import ConfigError


def test_values_are_read_as_yaml() -> None:
    overrides = parse_set_options(
        ["runner.iterations=3", "pretrain.expert_params.checkpoint=runs/a/policy.pt", "env.sensors={goal: {}}", "x="]
    )
    assert overrides == {
        "runner.iterations": 3,
        "pretrain.expert_params.checkpoint": "runs/a/policy.pt",
        "env.sensors": {"goal": {}},
        "x": None,
    }


@pytest.mark.parametrize("assignment", ["runner.iterations", "=3", "runner..iterations=3", "seed=[1"])
def test_a_malformed_assignment_is_refused(assignment: str) -> None:
    with pytest.raises(ConfigError, match=r"^--set "):
        parse_set_options([assignment])


def test_the_run_is_trained_with_the_overridden_fields(tmp_path: Path, cli) -> None:
    run_dir = tmp_path / "run"
    done = cli(
        "train", "configs/smoke.yaml", "--run-dir", str(run_dir), "--quiet",
        "--set", "runner.iterations=1", "--set", "seed=7", "--set", "runner.save_interval=1",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    saved = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert saved["runner"]["iterations"] == 1 and saved["seed"] == 7
    assert "trained 1 iterations" in done.stdout


@pytest.mark.parametrize(
    ("option", "message"),
    [
        ("runner.iterations", "error: --set 'runner.iterations': expected KEY=VALUE with a dotted key"),
        ("runner.no_such_field=1", "error: configs/smoke.yaml: runner.no_such_field: "),
        ("runner.iterations=-1", "error: configs/smoke.yaml: runner.iterations: "),
    ],
)
def test_a_bad_override_is_one_line_before_any_run(tmp_path: Path, cli, option: str, message: str) -> None:
    run_dir = tmp_path / "run"
    refused = cli("train", "configs/smoke.yaml", "--run-dir", str(run_dir), "--set", option)
    assert refused.returncode == 2 and refused.stderr.strip().startswith(message), refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1 and not run_dir.exists()
