"""Strategy choices as users write them: the ``--behavior`` syntax, and the checks of every
``behaviors:`` / ``behavior_params`` section against the real registry (installed entry points,
the example plug-in ``distracted`` among them)."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from pedsimkit.core.behavior_choice import (
    BehaviorOption,
    check_behavior_params,
    parse_behavior_option,
    parse_plugin_call,
)
from pedsimkit.core.plugins import get_registry
from pedsimkit.core.scenario_file import load_scenario_file
from pedsimkit.core.scenarios import make_scene
from pedsimkit.core.world import World
from pedsimkit.envs.config import EnvConfig, EnvGroup
from pedsimkit.errors import ConfigError, ScenarioError
from pedsimkit.eval.runner import evaluate, resolve_policy, resolve_scenario
from pedsimkit.policies.config import load_train_config

PARSED: list[tuple[str, Any, dict[str, dict[str, Any]]]] = [
    ("orca", "orca", {}),
    (" orca:0.5, sfm:0.5 ", {"orca": 0.5, "sfm": 0.5}, {}),
    ("orca:2", {"orca": 2.0}, {}),
    (
        "sfm(social_factor=3.2, integration=pedsim):0.5,orca",
        {"sfm": 0.5, "orca": 1.0},
        {"sfm": {"social_factor": 3.2, "integration": "pedsim"}},
    ),
    ("orca(time_horizon=3, max_neighbors=5)", "orca", {"orca": {"time_horizon": 3, "max_neighbors": 5}}),
    (
        "distracted(base=sfm@eth-ucy,speed_factor=0.6):0.3,sfm@eth-ucy:0.7",
        {"distracted": 0.3, "sfm@eth-ucy": 0.7},
        {"distracted": {"base": "sfm@eth-ucy", "speed_factor": 0.6}},
    ),
    ("static()", "static", {"static": {}}),
]


@pytest.mark.parametrize(("text", "choice", "params"), PARSED, ids=[t for t, _, _ in PARSED])
def test_behavior_option_syntax(text: str, choice: Any, params: dict[str, dict[str, Any]]) -> None:
    option = parse_behavior_option(text)
    assert option == BehaviorOption(choice, params)
    assert type(option.choice) is type(choice)


KNOWN = ", ".join(get_registry().names("behavior"))

ERRORS = [
    ("sfm(gama=1)", "--behavior: sfm.gama: Extra inputs are not permitted (got 1)"),
    ("sfm(social_factor=-1)", "--behavior: sfm.social_factor: Input should be greater than or equal to 0 (got -1)"),
    ("distracted(speed_factor=2):0.5,orca:0.5", "--behavior: distracted.speed_factor: Input should be less than or"),
    ("sfn:0.5,orca:0.5", f"--behavior: unknown behavior 'sfn' (did you mean 'sfm'?); known: {KNOWN}"),
    ("orca:x", "--behavior: 'orca:x': the weight 'x' is not a number"),
    ("orca(time_horizon=2", "--behavior: 'orca(time_horizon=2': expected NAME(key=value, ...), missing ')'"),
    ("orca:-1,sfm", "--behavior: orca: a weight must be finite and >= 0, got -1.0"),
    ("orca:nan,sfm", "--behavior: orca: a weight must be finite and >= 0, got nan"),
    ("orca:0,sfm:0", "--behavior: the weights must not all be 0"),
    ("orca(time_horizon=2),orca:1", "--behavior: 'orca' is given twice; one strategy has one parameter set per run"),
    ("orca(time_horizon)", "--behavior: orca: 'time_horizon' is not key=value"),
    ("orca(time_horizon=1,time_horizon=2)", "--behavior: orca.time_horizon: given twice"),
    ("orca(time_horizon=[1)", "--behavior: orca.time_horizon: cannot read the value '[1' (quote a string: '...')"),
    ("(time_horizon=1):1", "--behavior: '(time_horizon=1):1': a strategy name is missing"),
    ("  ", "--behavior: empty; give a strategy name or NAME(key=value):WEIGHT,..."),
]


@pytest.mark.parametrize(("text", "message"), ERRORS, ids=[t for t, _ in ERRORS])
def test_behavior_option_errors_name_the_flag_and_field(text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(message)) as info:
        parse_behavior_option(text)
    assert "\n" not in str(info.value)


def test_the_flag_is_named_as_the_caller_says() -> None:
    with pytest.raises(ConfigError, match=re.escape("--pedestrians: sfm.gama: Extra inputs")):
        parse_behavior_option("sfm(gama=1)", flag="--pedestrians")
    # Syntax only: a name no plug-in has yet is kept for later.
    assert parse_behavior_option("herding(cohesion=0.9):1", check=False).params == {"herding": {"cohesion": 0.9}}


def test_parameters_reach_the_world() -> None:
    option = parse_behavior_option("orca(time_horizon=3.5):0.5,sfm(social_factor=2.5):0.5")
    scene = make_scene("random", np.random.default_rng(0), option.choice, {"pedestrians": 8})
    scene.behavior_params = option.merged_params({"orca": {"neighbor_dist": 7.0}})
    world = World([scene], seed=0)
    assert world.behaviors["orca"].params.time_horizon == 3.5
    assert world.behaviors["orca"].params.neighbor_dist == 7.0  # merged key by key, not replaced
    assert world.behaviors["sfm"].params.social_factor == 2.5


def test_env_config_with_behavior_overrides_every_group() -> None:
    base = EnvConfig(behavior_params={"orca": {"neighbor_dist": 7.0}})
    option = parse_behavior_option("orca(time_horizon=3):0.5,distracted(speed_factor=0.6):0.5")
    changed = base.with_behavior(option)
    assert [g.behavior for g in changed.groups] == [{"orca": 0.5, "distracted": 0.5}] * len(base.groups)
    assert changed.behavior_params == {
        "orca": {"neighbor_dist": 7.0, "time_horizon": 3},
        "distracted": {"speed_factor": 0.6},
    }
    assert [g.behavior for g in base.groups] == ["orca", "sfm", "orca", "sfm"]  # the original is unchanged


# --- sections in files --------------------------------------------------------------------------


def test_check_behavior_params_names_the_field_path() -> None:
    assert check_behavior_params({"sfm": {"social_factor": 3.0}, "static": {}}) == {
        "sfm": {"social_factor": 3.0},
        "static": {},
    }
    with pytest.raises(ConfigError, match=re.escape("sfm.gama: Extra inputs are not permitted (got 0.3)")):
        check_behavior_params({"sfm": {"gama": 0.3}})
    with pytest.raises(ConfigError, match=re.escape("orca: expected a mapping of parameters, got float")):
        check_behavior_params({"orca": 1.0})


def _scenario(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scene.yaml"
    path.write_text(text)
    return path


ORCA_ONLY = "pedestrians:\n  - {position: [1.0, 1.0], goal: [6.0, 1.0], behavior: orca}\n"


def test_scenario_file_strategy_names_are_checked(tmp_path: Path) -> None:
    path = _scenario(tmp_path, ORCA_ONLY + "  - {position: [1.0, 3.0], goal: [6.0, 3.0], behavior: orcaa}\n")
    expected = f"{path}: pedestrians[1].behavior: unknown behavior 'orcaa' (did you mean 'orca'?); known: {KNOWN}"
    with pytest.raises(ScenarioError, match=re.escape(expected)):
        load_scenario_file(path)
    path = _scenario(tmp_path, ORCA_ONLY + "behaviors:\n  sfn: {social_factor: 3.0}\n")
    with pytest.raises(ScenarioError, match=re.escape(f"{path}: behaviors.sfn: unknown behavior 'sfn' (did you mean")):
        load_scenario_file(path)


def test_scenario_file_parameters_of_unused_strategies_are_validated(tmp_path: Path) -> None:
    # No pedestrian uses sfm: its section is still checked (it was silently ignored before).
    path = _scenario(tmp_path, ORCA_ONLY + "behaviors:\n  sfm: {gama: 0.3}\n")
    with pytest.raises(ScenarioError, match=re.escape(f"{path}: behaviors.sfm.gama: Extra inputs are not permitted")):
        load_scenario_file(path)
    path = _scenario(tmp_path, ORCA_ONLY + "behaviors:\n  distracted: {speed_factor: 0}\n")
    with pytest.raises(ScenarioError, match=re.escape(f"{path}: behaviors.distracted.speed_factor: Input should be")):
        load_scenario_file(path)
    path = _scenario(tmp_path, ORCA_ONLY + "behaviors:\n  sfm: {social_factor: 3.0}\n")
    scene, _ = load_scenario_file(path)
    assert scene.behavior_params == {"sfm": {"social_factor": 3.0}}  # valid and unused: kept


def _config(tmp_path: Path, env: dict[str, Any]) -> Path:
    path = tmp_path / "train.yaml"
    path.write_text(yaml.safe_dump({"env": env}))
    return path


def test_training_config_strategies_are_checked(tmp_path: Path) -> None:
    path = _config(tmp_path, {"groups": [{"scenario": "random", "behavior": {"orca": 0.5, "sfn": 0.5}}]})
    expected = f"{path}: env.groups.0.behavior.sfn: unknown behavior 'sfn' (did you mean 'sfm'?); known: {KNOWN}"
    with pytest.raises(ConfigError, match=re.escape(expected)):
        load_train_config(path)
    path = _config(tmp_path, {"groups": [{"scenario": "random", "behavior": "orcaa"}]})
    with pytest.raises(ConfigError, match=re.escape(f"{path}: env.groups.0.behavior: unknown behavior 'orcaa'")):
        load_train_config(path)
    path = _config(tmp_path, {"behavior_params": {"srm": {}}})
    with pytest.raises(ConfigError, match=re.escape(f"{path}: env.behavior_params.srm: unknown behavior 'srm'")):
        load_train_config(path)


def test_training_config_parameters_of_unused_strategies_are_validated(tmp_path: Path) -> None:
    groups = [{"scenario": "random", "behavior": "orca"}]
    path = _config(tmp_path, {"groups": groups, "behavior_params": {"sfm": {"gama": 1.0}}})
    expected = f"{path}: env.behavior_params.sfm.gama: Extra inputs are not permitted (got 1.0)"
    with pytest.raises(ConfigError, match=re.escape(expected)):
        load_train_config(path)
    path = _config(tmp_path, {"groups": groups, "behavior_params": {"sfm": {"social_factor": 3.0}}})
    assert load_train_config(path).env.behavior_params == {"sfm": {"social_factor": 3.0}}


def test_env_config_check_strategies_accepts_presets() -> None:
    EnvConfig(groups=[EnvGroup(scenario="random", behavior={"sfm@eth-ucy": 1.0})]).check_strategies()


def test_evaluation_scenarios_carry_strategy_parameters() -> None:
    option = parse_behavior_option("orca(time_horizon=3.5):0.5,sfm(social_factor=2.5):0.5")
    chosen = dataclasses.replace(resolve_scenario("random-orca", option.choice), behavior_params=option.params)
    seen: dict[str, float] = {}

    def look(env: Any, observation: Any, commands: Any, info: Any) -> None:
        behaviors = env.world.behaviors
        seen.update(orca=behaviors["orca"].params.time_horizon, sfm=behaviors["sfm"].params.social_factor)

    records = evaluate(resolve_policy("straight"), chosen, episodes=2, batch=2, max_steps=5, on_step=look)
    assert len(records) == 2
    assert seen == {"orca": 3.5, "sfm": 2.5}


def test_one_plugin_with_parameters():
    assert parse_plugin_call("orca", "policy") == ("orca", {})
    assert parse_plugin_call(" lookahead-unicycle(switch_time=1.0, grid_cell=0) ", "policy") == (
        "lookahead-unicycle",
        {"switch_time": 1.0, "grid_cell": 0},
    )
    with pytest.raises(ConfigError, match=r"^policy: lookahead-unicycle.horizon: given twice$"):
        parse_plugin_call("lookahead-unicycle(horizon=2, horizon=3)", "policy")
    with pytest.raises(ConfigError, match=r"^policy: 'orca:2': one plug-in has no weight \(':2'\)$"):
        parse_plugin_call("orca:2", "policy")
