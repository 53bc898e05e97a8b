"""``NAME@PRESET`` strategies: shipped presets and parameter files, in worlds, scenario files and configs."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from pedsimkit.core.plugins import get_registry
from pedsimkit.core.presets import preset_names, read_parameter_file
from pedsimkit.core.scenario_file import load_scenario_file
from pedsimkit.core.world import World
from pedsimkit.errors import ConfigError


def _parameter_file(tmp_path, behavior="sfm", **params):
    path = tmp_path / f"fitted_{behavior}.yaml"
    path.write_text(yaml.safe_dump({"behavior": behavior, "params": params, "fit": {"metric": "ade"}}))
    return path


def test_a_parameter_file_is_a_strategy(tmp_path):
    path = _parameter_file(tmp_path, social_factor=3.5, relaxation_time=0.7)
    name = f"sfm@{path}"
    behavior = get_registry().behavior(name)
    assert behavior.name == name
    assert behavior.params.social_factor == 3.5 and behavior.params.relaxation_time == 0.7
    # Parameters given for the preset override the file's.
    assert get_registry().behavior(name, {"social_factor": 1.0}).params.social_factor == 1.0
    assert read_parameter_file(path) == ("sfm", {"social_factor": 3.5, "relaxation_time": 0.7})


def test_scenario_file_mixes_a_preset_with_the_defaults(tmp_path):
    path = _parameter_file(tmp_path, social_factor=4.0)
    scenario = tmp_path / "scene.yaml"
    scenario.write_text(
        yaml.safe_dump(
            {
                "pedestrians": [
                    {"position": [-3.0, 0.0], "goal": [3.0, 0.0], "behavior": "sfm"},
                    {"position": [3.0, 1.0], "goal": [-3.0, 1.0], "behavior": f"sfm@{path}"},
                ],
                "behaviors": {f"sfm@{path}": {"relaxation_time": 0.3}},
            }
        )
    )
    scene, _dt = load_scenario_file(scenario)
    world = World([scene])
    fitted = world.behaviors[f"sfm@{path}"]
    assert fitted.params.social_factor == 4.0 and fitted.params.relaxation_time == 0.3
    assert world.behaviors["sfm"].params.social_factor == 2.1
    for _ in range(5):
        world.step()


def test_bad_presets_name_the_problem(tmp_path):
    registry = get_registry()
    with pytest.raises(ConfigError, match="no preset 'nope' for 'sfm'; shipped presets"):
        registry.behavior("sfm@nope")
    with pytest.raises(ConfigError, match="does not exist"):
        registry.behavior(f"sfm@{tmp_path}/missing.yaml")
    wrong = _parameter_file(tmp_path, behavior="orca", time_horizon=3.0)
    with pytest.raises(ConfigError, match="holds parameters of 'orca', not 'sfm'"):
        registry.behavior(f"sfm@{wrong}")
    bad = _parameter_file(tmp_path, social_factor=-1.0)
    with pytest.raises(ConfigError, match="social_factor"):
        registry.behavior(f"sfm@{bad}")
    with pytest.raises(ConfigError, match="NAME@PRESET"):
        registry.behavior("@x")


@pytest.mark.parametrize("name", preset_names())
def test_shipped_presets_load(name):
    behavior = get_registry().behavior(name)
    base = name.split("@")[0]
    assert behavior.name == name
    assert isinstance(behavior, get_registry().info("behavior", base).cls)
    assert behavior.preset_params  # the fitted values, not the defaults


def test_shipped_presets_exist_for_orca_and_sfm():
    names = preset_names()
    assert "orca@eth-ucy" in names and "sfm@eth-ucy" in names


def test_the_shipped_training_config_mixes_presets_and_defaults():
    from pathlib import Path

    from pedsimkit.envs.batched import CrowdNavVecEnv
    from pedsimkit.policies.config import load_train_config

    path = Path(__file__).resolve().parents[2] / "configs" / "ppo_psd_realistic.yaml"
    config = load_train_config(path)
    mixture = config.env.groups[0].behavior
    assert isinstance(mixture, dict) and {"orca@eth-ucy", "sfm@eth-ucy", "orca", "sfm"} <= set(mixture)
    env_config = config.env.model_copy(
        update={"groups": [g.model_copy(update={"count": 1}) for g in config.env.groups]}
    )
    env = CrowdNavVecEnv(env_config)
    env.reset()
    assert {"orca@eth-ucy", "sfm@eth-ucy"} & set(env.world.behaviors)
    env.step(np.zeros(env.num_agents, dtype=np.int64))
