"""Training end to end at tiny sizes: learning signal, checkpoints, resume, export, config errors."""

import csv
import re
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from testsupport.training import tiny_train_config

from pedsimkit.errors import ConfigError, DataError
from pedsimkit.eval import open_training_monitor
from pedsimkit.policies.config import load_train_config, training_departures
from pedsimkit.policies.trainer import latest_checkpoint, train

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "configs" / "smoke.yaml"


def tiny(tmp_path, iterations=3, **extra):
    return tiny_train_config(**{"runner.iterations": iterations, "algorithm.num_learning_epochs": 1, **extra})


def metrics(run_dir):
    with open(run_dir / "metrics.csv") as handle:
        return list(csv.DictReader(handle))


def test_success_rises_on_an_easy_scene(tmp_path, evaluate_on_training_scene):
    """configs/smoke.yaml for 25 updates: the trained policy reaches the goal far more often than the
    untrained one on the same 64 evaluation episodes (measured: success 0.03 -> 0.41, return -915 -> -413).

    Judged by evaluation, not by the training log: early in training only the episodes that end
    quickly (the lucky arrivals) have finished, so the logged rates start high.
    """
    config = load_train_config(
        SMOKE, {"logging.progress_bar": False, "runner.keep_checkpoints": 100, "runner.iterations": 25}
    )
    run = tmp_path / "run"
    train(config, run)
    success_before, return_before = evaluate_on_training_scene(config, run / "checkpoints" / "model_0.pt")
    success_after, return_after = evaluate_on_training_scene(config, run / "policy.pt")
    assert success_after > success_before + 0.15, (success_before, success_after)
    assert return_after > return_before + 150, (return_before, return_after)


def test_checkpoints_resume_and_round_trip(tmp_path):
    run = tmp_path / "run"
    train(tiny(tmp_path, iterations=3), run)
    names = sorted(p.name for p in (run / "checkpoints").iterdir())
    assert names == ["model_0.pt", "model_2.pt"]
    assert not list((run / "checkpoints").glob("*.tmp"))
    assert (run / "config.yaml").is_file() and (run / "policy.pt").is_file()
    # A resumed run continues after its checkpoint up to the new total.
    with pytest.raises(ConfigError, match="already holds checkpoints"):
        train(tiny(tmp_path, iterations=5), run)
    train(tiny(tmp_path, iterations=5), run, resume=True)
    assert latest_checkpoint(run / "checkpoints").name == "model_4.pt"
    assert [int(r["iteration"]) for r in metrics(run)] == [0, 1, 2, 3, 4]
    saved = torch.load(run / "checkpoints" / "model_4.pt", weights_only=True)
    assert saved["iter"] == 4 and "pedsimkit_config" in saved["infos"]
    # A half-written file left by a crash is never taken by a resume.
    (run / "checkpoints" / ".model_9.pt.tmp").write_bytes(b"partial")
    assert latest_checkpoint(run / "checkpoints").name == "model_4.pt"


def test_a_resumed_runs_progress_bar_counts_to_the_runs_end(tmp_path, capsys):
    """The bar of a run resumed after update 2 of 5 reads 5/5 at the end (its ETA is to the run's end)."""
    run = tmp_path / "run"
    train(tiny(tmp_path, iterations=3), run)
    capsys.readouterr()
    train(tiny(tmp_path, iterations=5, **{"logging.progress_bar": True}), run, resume=True)
    shown = capsys.readouterr().err
    assert "5/5" in shown and "2/2" not in shown, shown[-400:]


def test_resume_refuses_a_changed_config(tmp_path):
    run = tmp_path / "run"
    train(tiny(tmp_path, iterations=1), run)
    with pytest.raises(ConfigError, match="differs from the one this run started with"):
        train(tiny(tmp_path, iterations=2, **{"algorithm.entropy_coef": 0.5}), run, resume=True)


def test_resume_accepts_a_run_saved_before_an_option_existed(tmp_path):
    """A run directory written before ``reward.robots_in_d_min`` was added lacks that key: at its
    default the run resumes; set to a new value it is a changed config; an unknown key is refused."""
    run = tmp_path / "run"
    train(tiny(tmp_path, iterations=1), run)
    saved = yaml.safe_load((run / "config.yaml").read_text())
    del saved["env"]["reward"]["robots_in_d_min"]
    (run / "config.yaml").write_text(yaml.safe_dump(saved, sort_keys=False))
    with pytest.raises(ConfigError, match="differs from the one this run started with"):
        train(tiny(tmp_path, iterations=2, **{"env.reward": {"robots_in_d_min": True}}), run, resume=True)
    train(tiny(tmp_path, iterations=2), run, resume=True)
    assert latest_checkpoint(run / "checkpoints").name == "model_1.pt"
    saved = yaml.safe_load((run / "config.yaml").read_text())
    saved["env"]["reward"]["no_such_option"] = 1
    (run / "config.yaml").write_text(yaml.safe_dump(saved, sort_keys=False))
    with pytest.raises(DataError, match=r"config\.yaml: not a valid config for this pedsimkit"):
        train(tiny(tmp_path, iterations=3), run, resume=True)


def test_policy_file_acts_like_the_trained_actor(tmp_path):
    from pedsimkit.envs import CrowdNavVecEnv
    from pedsimkit.policies.ppo_policy import load_policy

    run = tmp_path / "run"
    train(tiny(tmp_path, iterations=1), run)
    from_checkpoint = load_policy(latest_checkpoint(run / "checkpoints"))
    from_file = load_policy(run / "policy.pt")
    env = CrowdNavVecEnv(from_file.config.env)
    obs = env.observe()
    # The policy file stores half precision: the greedy actions agree on (almost) every input.
    agree = np.mean(from_checkpoint.actions(obs) == from_file.actions(obs))
    assert agree >= 0.9


@pytest.mark.parametrize(
    "variant", ["psd", pytest.param("psc", marks=pytest.mark.slow), pytest.param("sd", marks=pytest.mark.slow)]
)
def test_export_matches_torch(tmp_path, variant, cli):
    action = "continuous" if variant == "psc" else "discrete"
    run = tmp_path / "run"
    train(tiny(tmp_path, iterations=1, **{"policy.variant": variant, "env.action": action}), run)
    result = cli("export", str(run / "policy.pt"), "--out-dir", str(tmp_path / "exp"), "--samples", "64")
    assert result.returncode == 0, result.stderr
    assert "max |diff| 0.00e+00" in result.stdout or "same action 100.0%" in result.stdout
    import onnxruntime

    session = onnxruntime.InferenceSession(str(tmp_path / "exp" / "policy.onnx"))
    inputs = {i.name: np.zeros((2, *i.shape[1:]), np.float32) for i in session.get_inputs()}
    commands = session.run(None, inputs)[0]
    assert commands.shape == (2, 2) and np.all(commands[:, 0] >= 0)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"algorithm.learning_rate": -1}, "algorithm.learning_rate: Input should be greater than 0"),
        ({"policy.variant": "xyz"}, "policy.variant: Input should be 'psd', 'psc' or 'sd'"),
        ({"runner.iteration": 3}, "runner.iteration: Extra inputs are not permitted"),
        ({"env.action": "continuous"}, "policy.variant 'psd' needs env.action 'discrete'"),
        ({"algorithm.schedule": "adaptive"}, "set critic_learning_rate to null"),
        (
            {"env.groups": [{"scenario": "random", "count": 0}]},
            "env.groups.0.count: Input should be greater than or equal to 1",
        ),
    ],
)
def test_config_errors_name_the_field(overrides, message):
    with pytest.raises(ConfigError, match=re.escape(f"{SMOKE}: ") + ".*" + re.escape(message)):
        load_train_config(SMOKE, overrides)


def test_damaged_checkpoints_are_clear_errors(tmp_path):
    from pedsimkit.policies.ppo_policy import load_policy

    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(DataError, match=re.escape(f"{bad}: not a readable checkpoint")):
        load_policy(bad)
    with pytest.raises(DataError, match="checkpoint not found"):
        load_policy(tmp_path / "missing.pt")


def test_cli_train_and_bad_config(tmp_path, cli):
    bad = tmp_path / "bad.yaml"
    bad.write_text("runner: {iterations: zero}\n")
    result = cli("train", str(bad), "--run-dir", str(tmp_path / "r"))
    assert result.returncode == 2
    assert result.stderr.strip().startswith(f"error: {bad}: runner.iterations")
    assert "Traceback" not in result.stderr


def test_training_curves_and_evaluation_episode_in_rerun(tmp_path):
    from rerun.chunk import RrdReader

    rrd = tmp_path / "train.rrd"
    config = tiny(tmp_path, iterations=5, **{"logging.rrd": str(rrd), "logging.rrd_episode_every": 1})
    with pytest.raises(ConfigError, match=re.escape("logging.rrd: recording a run needs a training monitor")):
        train(config, tmp_path / "refused")  # the trainer imports no recorder itself
    assert not (tmp_path / "refused" / "config.yaml").exists() and not rrd.exists()
    train(config, tmp_path / "run", monitor=open_training_monitor)
    entities, timelines = set(), set()
    for chunk in RrdReader(str(rrd)).stream().to_chunks():
        entities.add(chunk.entity_path)
        timelines |= set(chunk.timeline_names)
    assert any(e.startswith("/train/") for e in entities), entities
    assert "iteration" in timelines
    assert any("/world/" in e for e in entities)  # the evaluation episode after iteration 2 and 4


def test_init_from_with_an_expert_distils_it_from_those_networks(tmp_path):
    """runner.init_from with pretrain.expert: the cloning starts from init_from's networks. The
    expert here is the source run's own policy behind its action shield (experiment Y's recipe)."""
    source = tmp_path / "source"
    train(tiny(tmp_path, iterations=1), source)
    teacher = f"{source / 'policy.pt'}"
    settings = {
        "pretrain.expert": "ppo",
        "pretrain.expert_params": {"checkpoint": teacher, "shield_horizon": 0.6},
        "pretrain.transitions": 300,
        "pretrain.epochs": 1,
        "pretrain.learning_rate": 1e-9,  # so small that the clone stays where it started
        "pretrain.critic_only_iterations": 1,
    }
    train(tiny(tmp_path, iterations=1, **settings, **{"runner.init_from": teacher}), tmp_path / "distilled")
    train(tiny(tmp_path, iterations=1, **settings), tmp_path / "from-scratch")
    started = torch.load(source / "policy.pt", weights_only=True)["actor_state_dict"]
    weights = [k for k in started if "normalizer" not in k]

    def cloned(run: str) -> dict[str, torch.Tensor]:
        return torch.load(tmp_path / run / "pretrained.pt", weights_only=True)["actor_state_dict"]

    assert all(torch.allclose(cloned("distilled")[k], started[k].float(), atol=1e-5) for k in weights)
    assert not all(torch.allclose(cloned("from-scratch")[k], started[k].float(), atol=1e-5) for k in weights)
    departures = training_departures(tiny(tmp_path, **settings, **{"runner.init_from": teacher}))
    assert "pretrain.expert 'ppo' is imitated from those networks on" in departures
    # A teacher that cannot be loaded, or cannot score the 28 actions for soft labels, is refused
    # before the run directory is made.
    continuous = str(Path(__file__).resolve().parents[2] / "pedsimkit" / "data" / "ppo_psc_mixed.pt")
    refusals = [
        ({"checkpoint": str(tmp_path / "none.pt")}, {}, "pretrain.expert: .*none.pt: checkpoint not found"),
        ({"checkpoint": continuous}, {"pretrain.soft_label_temperature": 1.0}, "needs an expert that scores the 28"),
    ]
    for params, extra, message in refusals:
        config = tiny(tmp_path, **{**settings, "pretrain.expert_params": params, **extra})
        with pytest.raises(ConfigError, match=message):
            train(config, tmp_path / "refused")
        assert not (tmp_path / "refused").exists()


def test_init_from_starts_ppo_from_another_runs_networks(tmp_path):
    source = tmp_path / "source"
    train(tiny(tmp_path, iterations=1), source)
    checkpoint = source / "checkpoints" / "model_0.pt"
    seen = {}

    def keep_actor(runner, iteration):
        seen[iteration] = {k: v.detach().clone() for k, v in runner.alg.actor.named_parameters()}

    # The first update is critic-only, so the actor's weights after it are the ones it started from
    # (its goal normaliser's statistics do move with the new observations).
    config = tiny(tmp_path, iterations=2, **{"runner.init_from": str(checkpoint), "pretrain.critic_only_iterations": 1})
    train(config, tmp_path / "fine-tuned", on_update=keep_actor)
    started = torch.load(checkpoint, weights_only=True)["actor_state_dict"]
    assert seen[0] and all(torch.equal(v, started[k]) for k, v in seen[0].items())
    assert any(not torch.equal(v, started[k]) for k, v in seen[1].items())  # then PPO moves it
    assert [int(r["iteration"]) for r in metrics(tmp_path / "fine-tuned")] == [0, 1]
    with pytest.raises(DataError, match="checkpoint not found"):
        train(tiny(tmp_path, **{"runner.init_from": str(tmp_path / "none.pt")}), tmp_path / "never")
    assert not (tmp_path / "never").exists()  # refused before the run directory was made


def test_a_missing_relative_checkpoint_names_the_working_directory(tmp_path, monkeypatch):
    """The shipped configs name the shipped files relative to the repository: run elsewhere, the
    error says where the path was looked for."""
    from pedsimkit.errors import DataError
    from pedsimkit.policies.rsl import load_checkpoint_dict

    monkeypatch.chdir(tmp_path)
    with pytest.raises(DataError, match=r"^nope\.pt: checkpoint not found \(relative to the working directory .+\)$"):
        load_checkpoint_dict("nope.pt")
    with pytest.raises(DataError, match=r"nope\.pt: checkpoint not found$"):
        load_checkpoint_dict(tmp_path / "nope.pt")
