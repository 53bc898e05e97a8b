"""Which policy file `reproduce` takes for a method: a run of its config here, else the shipped one."""

from __future__ import annotations

from pathlib import Path

import pytest

from pedsimkit.eval import reproduce
from pedsimkit.eval.reproduce import SHIPPED_POLICY, VARIANT_CONFIGS, find_policy


def test_the_shipped_psd_policy_is_found_without_runs(tmp_path: Path) -> None:
    assert find_policy("PPO-PSD", tmp_path / "no-runs") == SHIPPED_POLICY


@pytest.mark.parametrize("method", sorted(VARIANT_CONFIGS))
def test_a_run_comes_before_the_shipped_file_and_missing_is_none(
    method: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    shipped, runs = tmp_path / "data", tmp_path / "runs"
    shipped.mkdir()
    monkeypatch.setattr(reproduce, "SHIPPED_DIR", shipped)
    config = VARIANT_CONFIGS[method]
    assert find_policy(method, runs) is None
    (shipped / f"{config}.pt").write_bytes(b"shipped")
    assert find_policy(method, runs) == shipped / f"{config}.pt"
    (runs / config).mkdir(parents=True)
    (runs / config / "policy.pt").write_bytes(b"trained here")
    assert find_policy(method, runs) == runs / config / "policy.pt"


def test_the_report_checks_the_paper_orderings() -> None:
    from pedsimkit.eval.metrics import MetricSummary, wilson_interval

    def success(k: int, n: int) -> MetricSummary:
        return MetricSummary(n, {"success_rate": (k / n, *wilson_interval(k, n))})

    result = reproduce.ReproduceResult()
    result.results = {("random-orca", "PPO-PSD"): success(400, 500), ("random-orca", "PPO-SD"): success(300, 500)}
    result.timings = dict.fromkeys(result.results, 1.0)
    text = reproduce._report_text(result, 500, 0, "table", fig5=True)
    section = text.split("## The paper's orderings")[1].split("\n## ")[0]
    assert "| random-orca | PPO-PSD > PPO-SD | +0.200 [" in section and "| holds |" in section
    assert "| circular-orca | PPO-PSD > PPO-SD | - | missing |" in section


@pytest.mark.parametrize("method", sorted(VARIANT_CONFIGS))
def test_every_method_ships_the_output_of_its_config(method: str) -> None:
    """`reproduce` fills every Table 2 / Fig. 5 row without training: each method's policy ships,
    and it was trained with its config in configs/ (the config saved in the file is that one)."""
    from pedsimkit.policies.config import load_train_config
    from pedsimkit.policies.ppo_policy import load_policy

    name = VARIANT_CONFIGS[method]
    shipped = reproduce.SHIPPED_DIR / f"{name}.pt"
    assert shipped.is_file(), f"{method}: no {shipped}"
    loaded = load_policy(shipped)
    config = load_train_config(Path(__file__).resolve().parents[2] / "configs" / f"{name}.yaml")
    assert config.name == name
    # Every setting of the run that wrote the file is the config's; only the run's name (its
    # directory) and where its logs went may differ, and neither enters the training.
    stored, ours = loaded.config.model_dump(exclude={"name", "logging"}), config.model_dump(exclude={"name", "logging"})
    assert stored == ours, {k: (stored[k], ours[k]) for k in ours if stored[k] != ours[k]}
    assert loaded.iteration == config.runner.iterations - 1  # the finished run, not a checkpoint on the way


def test_the_report_names_how_each_policy_was_trained() -> None:
    from pedsimkit.policies.ppo_policy import load_policy

    result = reproduce.ReproduceResult()
    result.training = {"PPO-PSD": ("ppo_psd_mixed", 600, ["starts by cloning x", "env.reward.distance 'center'"])}
    text = reproduce._report_text(result, 500, 0, "table", fig5=False)
    assert "| PPO-PSD | `ppo_psd_mixed` | 600 | starts by cloning x; env.reward.distance 'center' |" in text
    # From a shipped file: the config it stores, its updates, and its departures.
    base = reproduce.SHIPPED_DIR / "ppo_psd_mixed_base.pt"
    name, updates, departures = reproduce.training_of(base)
    assert name == load_policy(base).config.name and updates == 600  # the run's own name
    assert any(d.startswith("starts by cloning lookahead-unicycle") for d in departures)


def test_a_policy_trained_from_another_policy_file_names_both_stages() -> None:
    """The shipped PPO-PSD is stage 2 of its recipe: the report names stage 1's training too."""
    from pedsimkit.policies.ppo_policy import load_policy

    shipped = load_policy(reproduce.SHIPPED_POLICY)
    base = reproduce.SHIPPED_DIR / "ppo_psd_mixed_base.pt"
    assert shipped.config.runner.init_from == "pedsimkit/data/ppo_psd_mixed_base.pt"
    base_name, base_updates, base_departures = reproduce.training_of(base)
    name, updates, departures = reproduce.training_of(SHIPPED_POLICY)
    assert name == f"{base_name} → {shipped.config.name}"
    assert updates == base_updates + shipped.iteration + 1
    assert departures[: len(base_departures)] == base_departures  # stage 1's first, each once
    assert len(set(departures)) == len(departures)
    assert any(d.startswith("pretrain.vetoed_state_weight 10") for d in departures[len(base_departures) :])


def test_a_first_stage_that_cannot_be_read_leaves_the_stage_alone(tmp_path: Path) -> None:
    """init_from naming a missing or unreadable file, or the policy itself, ends the chain there."""
    import torch

    from pedsimkit.policies.ppo_policy import load_policy
    from pedsimkit.policies.rsl import load_checkpoint_dict

    data = load_checkpoint_dict(SHIPPED_POLICY)
    own = reproduce.training_of(reproduce.SHIPPED_POLICY)
    for start in (tmp_path / "missing.pt", tmp_path / "garbage.pt", tmp_path / "self.pt"):
        (tmp_path / "garbage.pt").write_bytes(b"not a checkpoint")
        config = dict(data["infos"]["pedsimkit_config"])
        config["runner"] = {**config["runner"], "init_from": str(start)}
        torch.save({**data, "infos": {**data["infos"], "pedsimkit_config": config}}, tmp_path / "self.pt")
        name, updates, departures = reproduce.training_of(tmp_path / "self.pt")
        assert name == load_policy(tmp_path / "self.pt").config.name and updates == data["iter"] + 1
        assert f"starts from the networks of {start} (the paper trains from scratch)" in departures
        assert len(departures) < len(own[2])


def test_the_report_adds_the_shipped_psd_policy_with_its_shield() -> None:
    from pedsimkit.eval.runner import resolve_policy

    reference = reproduce.shielded(str(SHIPPED_POLICY))
    policy = resolve_policy(reference)
    assert policy.params.shield_horizon == reproduce.SHIELD_HORIZON and policy.shield is not None
    result = reproduce.ReproduceResult()
    result.policies = {"PPO-PSD": str(SHIPPED_POLICY), "PPO-PSD + shield": reference}
    text = reproduce._report_text(result, 500, 0, "table", fig5=False)
    assert "PPO-PSD + shield is the PPO-PSD policy file with the `ppo` policy's action shield" in text


def test_the_report_adds_the_shipped_psd_policy_with_its_shield_and_goal_capture() -> None:
    from pedsimkit.eval.report import SHIELD_AND_CAPTURE
    from pedsimkit.eval.runner import resolve_policy

    reference = reproduce.shielded(str(SHIPPED_POLICY), capture=True)
    policy = resolve_policy(reference)
    assert policy.params.capture_horizon == reproduce.CAPTURE_HORIZON and policy.capture is not None
    assert policy.shield is not None
    result = reproduce.ReproduceResult()
    result.policies = {"PPO-PSD": str(SHIPPED_POLICY), SHIELD_AND_CAPTURE: reference}
    text = reproduce._report_text(result, 500, 0, "table", fig5=False)
    assert f"{SHIELD_AND_CAPTURE} adds the `ppo` policy's goal capture (`capture_horizon` 1.5 s)" in text


def test_training_a_missing_stage_2_starts_from_the_stage_1_found(monkeypatch: pytest.MonkeyPatch) -> None:
    """`reproduce --train` trains stage 2 on the stage 1 it found or trained, not on the shipped file."""
    from pedsimkit.eval.report import PSD_STAGE_1
    from pedsimkit.policies.config import load_train_config

    repo = Path(__file__).resolve().parents[2]
    monkeypatch.chdir(repo)  # the configs name the shipped files relative to the repository
    config = load_train_config(repo / "configs" / "ppo_psd_mixed.yaml")
    moved = reproduce._with_earlier_stages(config, {"ORCA": "orca", PSD_STAGE_1: "runs/ppo_psd_mixed_base/policy.pt"})
    assert moved.runner.init_from == "runs/ppo_psd_mixed_base/policy.pt"
    assert moved.pretrain.expert_params == {
        **config.pretrain.expert_params,
        "checkpoint": "runs/ppo_psd_mixed_base/policy.pt",
    }
    unchanged = reproduce._with_earlier_stages(
        config, {PSD_STAGE_1: str(reproduce.SHIPPED_DIR / "ppo_psd_mixed_base.pt")}
    )
    assert unchanged.runner.init_from == str(reproduce.SHIPPED_DIR / "ppo_psd_mixed_base.pt")
    sd = load_train_config(repo / "configs" / "ppo_sd_mixed.yaml")
    assert reproduce._with_earlier_stages(sd, {PSD_STAGE_1: "runs/x/policy.pt"}) == sd  # it starts from no file
