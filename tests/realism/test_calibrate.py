"""``calibrate``: search space from pydantic constraints, a seeded resumable optuna study, shared by two workers."""

from __future__ import annotations

import re
import subprocess
import sys

import optuna
import pytest
from optuna.storages import JournalStorage
from optuna.storages.journal import JournalFileBackend
from realism_synthetic import HEAD_ON, Walker, write_obsmat

from pedsimkit.behaviors.orca import OrcaParams
from pedsimkit.behaviors.sfm import SocialForceParams
from pedsimkit.core.plugins import get_registry
from pedsimkit.errors import ConfigError
from pedsimkit.eval._realism_tracks import load_scene
from pedsimkit.eval.calibrate import calibrate, search_space, write_parameter_file
from pedsimkit.eval.realism import RealismConfig

FAST = RealismConfig(bootstrap=0)
WALKERS = [*HEAD_ON, Walker(3, 2, (2.0, -3.0), (0.2, 1.0), 12)]


@pytest.fixture
def scenes(tmp_path):
    train = load_scene("train", write_obsmat(tmp_path / "train" / "obsmat.txt", WALKERS))
    test = load_scene("test", write_obsmat(tmp_path / "test" / "obsmat.txt", HEAD_ON))
    return {"train": train}, {"test": test}


def test_search_space_follows_the_field_constraints():
    space = {r.name: r for r in search_space(SocialForceParams, ["relaxation_time", "momentum", "social_factor"])}
    assert space["relaxation_time"].low == pytest.approx(0.125) and space["relaxation_time"].high == 2.0  # gt=0
    assert space["momentum"].low == 0.0 and space["momentum"].high < 1.0  # ge=0, lt=1
    assert space["social_factor"].low == 0.0 and space["social_factor"].high == pytest.approx(8.4)
    orca = {r.name: r for r in search_space(OrcaParams, None, {"time_horizon": (0.5, 10.0)})}
    assert orca["max_neighbors"].integer and orca["time_horizon"].log
    assert "robot_mode" not in orca  # not numeric
    with pytest.raises(ConfigError, match="'integration' is not a numeric parameter"):
        search_space(SocialForceParams, ["integration"])
    with pytest.raises(ConfigError, match="leaves the field's range"):
        search_space(SocialForceParams, ["momentum"], {"momentum": (0.0, 1.5)})


def test_a_study_is_seeded_resumable_and_written_as_a_preset(tmp_path, scenes):
    train, test = scenes
    journal = tmp_path / "fit.journal"
    kwargs = dict(study=journal, names=["relaxation_time", "social_factor"], config=FAST, train_tracks=None)
    first = calibrate("sfm", train, test, trials=3, evaluate=False, **kwargs)
    study = optuna.load_study(study_name="sfm-ade", storage=JournalStorage(JournalFileBackend(str(journal))))
    assert len(study.trials) == 3
    assert study.trials[0].params == {"relaxation_time": 0.5, "social_factor": 2.1}  # the defaults come first
    assert first.best_value <= study.trials[0].value
    resumed = calibrate("sfm", train, test, trials=4, evaluate=True, **kwargs)
    study = optuna.load_study(study_name="sfm-ade", storage=JournalStorage(JournalFileBackend(str(journal))))
    assert len(study.trials) == 4 and resumed.trials == 4
    assert set(resumed.evaluation["test"]) == {"fitted", "default", "constant-velocity"}
    assert (
        resumed.evaluation["train"]["fitted"]["ade"]["value"]
        <= resumed.evaluation["train"]["default"]["ade"]["value"] + 1e-9
    )
    path = write_parameter_file(resumed, tmp_path / "fitted_sfm.yaml", train=["train"], test=["test"], config=FAST)
    behavior = get_registry().behavior(f"sfm@{path}")
    assert behavior.params.social_factor == pytest.approx(resumed.params["social_factor"], rel=1e-5)


def test_two_workers_share_one_study(tmp_path, scenes):
    train, _ = scenes
    journal = tmp_path / "shared.journal"
    command = [
        sys.executable, "-m", "pedsimkit.cli.main", "calibrate", "sfm", "--train", train["train"].source, "--test", "",
        "--study", str(journal), "--trials", "4", "--train-tracks", "3", "--param", "relaxation_time",
        "--no-evaluate",
    ]  # fmt: skip
    workers = [subprocess.Popen([*command, "--seed", str(s)], stderr=subprocess.PIPE, text=True) for s in (1, 2)]
    errors = [w.communicate(timeout=600)[1] for w in workers]
    assert [w.returncode for w in workers] == [0, 0], errors
    study = optuna.load_study(study_name="sfm-ade", storage=JournalStorage(JournalFileBackend(str(journal))))
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert 4 <= len(complete) <= 5  # each worker stops once the study holds 4 (one may be finishing its own)


def test_bad_calibration_inputs(scenes):
    train, test = scenes
    with pytest.raises(ConfigError, match=re.escape("study: give exactly one of study (a journal file) or storage")):
        calibrate("sfm", train, test, trials=1, config=FAST)
    with pytest.raises(ConfigError, match="unknown metric"):
        calibrate("sfm", train, test, trials=1, config=FAST, storage="sqlite:///:memory:", metric="nope")
