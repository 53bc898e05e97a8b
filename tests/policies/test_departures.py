"""``training_departures``: how a training config departs from the paper's procedure."""

from __future__ import annotations

from pathlib import Path

from pedsimkit.policies.config import load_train_config, training_departures

REPO = Path(__file__).resolve().parents[2]
PAPER = {
    "algorithm.learning_rate": 5e-5,
    "runner.transitions_per_update": 2048,
    "env.max_episode_steps": 200,
    "env.sensors": {"sensor-map": {}, "ped-map": {}, "goal": {}},
    "policy.network": {},
}


def test_the_paper_procedure_departs_from_nothing():
    assert training_departures(load_train_config(REPO / "configs" / "smoke.yaml", PAPER)) == []
    # PPO-SD reads no pedestrian map: leaving it out is the paper's SD, not a departure.
    sd = {**PAPER, "policy.variant": "sd", "env.sensors": {"sensor-map": {}, "goal": {}}}
    assert training_departures(load_train_config(REPO / "configs" / "smoke.yaml", sd)) == []


def test_every_kind_of_departure_is_named():
    overrides = {
        **PAPER,
        "algorithm.gamma": 0.95,
        "env.reward.distance": "center",
        "policy.network": {"strides": [2, 1, 1]},
        "env.sensors": {"sensor-map": {}, "ped-map": {"robots": True}, "goal": {}},
        "policy.critic": "privileged",
        "pretrain.expert": "lookahead-unicycle",
        "pretrain.dagger_rounds": 2,
        "env.scene_max_steps": 200,
    }
    departures = training_departures(load_train_config(REPO / "configs" / "smoke.yaml", overrides))
    assert departures == [
        "algorithm.gamma 0.95 (paper 0.99)",
        "env.reward.distance 'center' (default 'surface')",
        "policy.network.strides (2, 1, 1) (default (1, 1, 1))",
        "env.scene_max_steps 200 (default 1000; the paper does not say)",
        "env.sensors.ped-map: {'robots': True} (paper: {})",
        "policy.critic privileged (paper: the actor's network)",
        "starts by cloning lookahead-unicycle (60,000 demonstrations, 2 DAgger rounds of 50,000; "
        "the paper trains from scratch)",
    ]
    tuned = {**PAPER, "pretrain.expert": "lookahead-unicycle", "pretrain.expert_params": {"horizon": 4.0}}
    assert training_departures(load_train_config(REPO / "configs" / "smoke.yaml", tuned)) == [
        "starts by cloning lookahead-unicycle (60,000 demonstrations, expert with horizon 4.0; "
        "the paper trains from scratch)"
    ]
    mirrored_ppo = load_train_config(REPO / "configs" / "smoke.yaml", {**PAPER, "algorithm.mirror": True})
    mirrored = training_departures(mirrored_ppo)
    assert mirrored == ["algorithm.mirror: PPO also learns every rollout sample mirrored left-right"]


def test_the_experiment_configs_name_their_marked_departures():
    """Each experiment config marks its departures in comments; the function finds them from the values."""
    h = training_departures(load_train_config(REPO / "docs" / "experiments" / "configs" / "h_mirror_soft.yaml"))
    assert "pretrain.mirror: every demonstration is also learned mirrored left-right" in h
    assert any(d.startswith("pretrain.soft_label_temperature 0.5: ") for d in h)
    assert any("ped-map" in d for d in h) and any("distance 'center'" in d for d in h)


def test_shipped_psd_and_psc_recipes_differ_in_the_soft_labels_alone():
    """Each cloning option is its own phrase, so the report's list of what else differs between
    PPO-PSD's first stage and PPO-PSC (the same recipe but for the action space) names the one
    option a continuous head cannot use, not the whole pretraining."""
    psd = training_departures(load_train_config(REPO / "configs" / "ppo_psd_mixed_base.yaml"))
    psc = training_departures(load_train_config(REPO / "configs" / "ppo_psc_mixed.yaml"))
    only_psd = [d for d in psd if d not in psc]
    assert [d for d in psc if d not in psd] == []
    assert len(only_psd) == 1 and only_psd[0].startswith("pretrain.soft_label_temperature 0.5: ")
