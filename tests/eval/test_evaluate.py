import json

import numpy as np
import pytest

from pedsimkit.errors import ConfigError
from pedsimkit.eval import EVAL_SCENARIOS, evaluate, resolve_policy, resolve_scenario, summarize
from pedsimkit.eval.report import PAPER_TABLE2, fig5_chart, table2


def test_orca_baseline_is_holonomic_and_deterministic():
    policy = resolve_policy("orca")
    assert policy.kinematics == "holonomic"
    a = evaluate(policy, EVAL_SCENARIOS["random-sfm"], episodes=24, seed=3, batch=5)
    b = evaluate(resolve_policy("orca"), EVAL_SCENARIOS["random-sfm"], episodes=24, seed=3, batch=12)
    assert len(a) == 24
    # Same scene seeds whatever the batch size.
    assert [(r.seed, r.robot, r.outcome, r.steps) for r in a] == [(r.seed, r.robot, r.outcome, r.steps) for r in b]
    assert all(np.isnan(r.angular_velocity_change) for r in a)
    s = summarize(a)
    assert s.mean("success_rate") > 0.3  # ORCA with perfect sensing gets through most random scenes
    assert s.mean("success_rate") + s.mean("collision_rate") + s.mean("timeout_rate") == pytest.approx(1.0)


def test_straight_policy_collides_and_reports_strategies():
    records = evaluate(resolve_policy("straight"), EVAL_SCENARIOS["random-mixed"], episodes=40, seed=0)
    s = summarize(records)
    assert s.mean("collision_rate") > 0.1
    assert set(s.by_strategy) <= {"orca", "sfm"} and s.by_strategy
    successes = [r for r in records if r.success]
    assert successes and all(r.extra_time > -0.01 for r in successes)
    assert all(0 <= r.angular_velocity_change <= 1.8 for r in successes)


def test_unknown_scenario_and_policy():
    with pytest.raises(ConfigError, match="did you mean 'circular-sfm'"):
        resolve_scenario("circular-sfn", None)
    with pytest.raises(ConfigError, match="not found"):
        resolve_policy("missing.pt")


def test_table2_and_fig5(tmp_path):
    records = evaluate(resolve_policy("orca"), EVAL_SCENARIOS["random-orca"], episodes=10, seed=0)
    md, csv_text = table2({("random-orca", "ORCA"): summarize(records)})
    assert "| Random scenario with ORCA | ORCA |" in md
    assert f"| {PAPER_TABLE2[('random-orca', 'ORCA')][0]:.3f} |" in md
    assert csv_text.splitlines()[0].startswith("environment,method,success")
    assert len(csv_text.strip().splitlines()) == 1 + 16
    # A method the paper lacks gets rows only with a result, its paper columns empty.
    unicycle = evaluate(resolve_policy("orca-unicycle"), EVAL_SCENARIOS["random-orca"], episodes=10, seed=0)
    md, csv_text = table2({("random-orca", "ORCA (unicycle)"): summarize(unicycle)})
    rows = [line for line in md.splitlines() if "| ORCA (unicycle) |" in line]
    assert len(rows) == 4 and rows[0].split(" | ")[3] == "-" and rows[1].split(" | ")[2] == "-"
    assert len(csv_text.strip().splitlines()) == 1 + 20
    path = fig5_chart({"ORCA": {"random-orca": 0.5}}, tmp_path / "fig5.png")
    import cv2

    image = cv2.imread(str(path))
    assert image is not None and image.shape[0] > 100


def test_cli_contract(tmp_path, cli):
    out = tmp_path / "out.json"
    result = cli(
        "evaluate", "orca", "--scenario", "circular-orca", "--episodes", "12", "--seed", "1", "--json", str(out)
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    for key in ["success_rate", "collision_rate", "timeout_rate", "extra_time", "angular_velocity_change", "episodes"]:
        assert key in data
    assert data["episodes"] == 12
    assert "success_rate" in result.stdout
    bad = cli("evaluate", "orca", "--episodes", "0")
    assert bad.returncode == 2 and bad.stderr.startswith("error: --episodes") and "Traceback" not in bad.stderr


def test_library_errors_name_the_field_and_the_cli_the_flag(cli):
    import re

    with pytest.raises(ConfigError, match=re.escape("scenario: unknown scenario 'randum' (did you mean 'random'?)")):
        resolve_scenario("randum", None)
    with pytest.raises(ConfigError, match=re.escape("episodes: must be >= 1, got 0")):
        evaluate(resolve_policy("straight"), EVAL_SCENARIOS["random-orca"], episodes=0)
    bad = cli("evaluate", "straight", "--scenario", "randum", "--episodes", "1")
    assert bad.returncode == 2 and bad.stderr.startswith("error: --scenario: unknown scenario 'randum'"), bad.stderr


def test_a_policy_plugin_takes_parameters_on_the_command_line(cli):
    expert = resolve_policy("lookahead-unicycle(switch_time=1.0, horizon=2)")
    assert (expert.params.switch_time, expert.params.horizon) == (1.0, 2)
    assert resolve_policy("lookahead-unicycle").params.switch_time == 0.0
    with pytest.raises(ConfigError, match=r"policy: 'orca:0.5': one plug-in has no weight"):
        resolve_policy("orca:0.5")
    with pytest.raises(ConfigError, match=r"missing '\)'"):
        resolve_policy("lookahead-unicycle(switch_time=1")
    for text, message in [
        ("lookahead-unicycle(switch_time=-1)", "switch_time: Input should be greater than or equal to 0"),
        ("lookahead-unicycle(switchtime=1)", "switchtime: Extra inputs are not permitted"),
    ]:
        bad = cli("evaluate", text, "--episodes", "1")
        assert bad.returncode == 2 and bad.stderr.startswith("error: policy 'lookahead-unicycle'"), bad.stderr
        assert message in bad.stderr and "Traceback" not in bad.stderr
