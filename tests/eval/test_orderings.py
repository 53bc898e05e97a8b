"""The paper's orderings checked on evaluation summaries (the report's 'orderings' section)."""

import math

from pedsimkit.eval.metrics import MetricSummary, wilson_interval
from pedsimkit.eval.report import PAPER_ORDERINGS, PSD_STAGE_1, Ordering, check_orderings, orderings_table


def summary(successes: int, episodes: int) -> MetricSummary:
    low, high = wilson_interval(successes, episodes)
    return MetricSummary(episodes, {"success_rate": (successes / episodes, low, high)})


def test_each_verdict_follows_the_interval():
    ordering = Ordering("claim", "A", "B", ("s1", "s2", "s3", "s4"))
    results = {
        ("s1", "A"): summary(450, 500),
        ("s1", "B"): summary(300, 500),  # clearly better
        ("s2", "A"): summary(250, 500),
        ("s2", "B"): summary(260, 500),  # indistinguishable
        ("s3", "A"): summary(100, 500),
        ("s3", "B"): summary(400, 500),  # clearly worse
        ("s4", "A"): summary(100, 500),  # B missing
    }
    checks = check_orderings(results, [ordering])
    assert [c.verdict for c in checks] == ["holds", "not resolved", "reversed", "missing"]
    assert math.isclose(checks[0].difference, 0.3)
    assert checks[0].low > 0 and checks[2].high < 0 and checks[1].low < 0 < checks[1].high
    table = orderings_table(checks)
    assert "| claim | s1 | A > B | +0.300 [" in table
    assert "holds: 1, not resolved: 1, reversed: 1, missing: 1 (of 4)." in table


def test_paper_orderings_cover_table2_and_fig5():
    pairs = {(o.better, o.worse) for o in PAPER_ORDERINGS}
    assert {("PPO-PSD", "PPO-SD"), ("PPO-PSC", "PPO-SD"), ("PPO-PSD", "PPO-ORCA"), ("PPO-PSD", "PPO-SFM")} <= pairs
    # The single-strategy policies are compared on their own strategy's scenes.
    own = {o.better: o.scenarios for o in PAPER_ORDERINGS if {o.better, o.worse} == {"PPO-ORCA", "PPO-SFM"}}
    assert own == {"PPO-ORCA": ("random-orca", "circular-orca"), "PPO-SFM": ("random-sfm", "circular-sfm")}


def test_every_claim_about_ppo_psd_is_also_checked_with_its_first_stage():
    """The shipped PPO-PSD has a training stage the others lack; its first stage has their recipe."""
    about_psd = [o for o in PAPER_ORDERINGS if "PPO-PSD" in (o.better, o.worse)]
    twins = [o for o in PAPER_ORDERINGS if PSD_STAGE_1 in (o.better, o.worse)]
    assert about_psd and len(twins) == len(about_psd)
    for ordering, twin in zip(about_psd, twins, strict=True):
        swap = {"PPO-PSD": PSD_STAGE_1}
        assert (twin.better, twin.worse) == (
            swap.get(ordering.better, ordering.better),
            swap.get(ordering.worse, ordering.worse),
        )
        assert twin.scenarios == ordering.scenarios and twin.variable == ordering.variable
        assert twin.claim == f"{ordering.claim}, like for like"


def test_a_comparison_of_different_recipes_is_flagged_with_what_differs():
    ordering = Ordering("claim", "A", "B", ("s1",))
    results = {("s1", "A"): summary(450, 500), ("s1", "B"): summary(300, 500)}
    checks = check_orderings(results, [ordering])
    shared = ["policy.network.strides (2, 1, 1) (default (1, 1, 1))", "600 PPO updates"]
    same = orderings_table(checks, {"A": shared, "B": list(shared)})
    assert "| holds | yes |" in same and "only A" not in same
    different = orderings_table(checks, {"A": [*shared, "starts by cloning X"], "B": [*shared[:1], "300 PPO updates"]})
    assert "| holds | no (below) |" in different
    assert "- A vs B: only A: 600 PPO updates; starts by cloning X. Only B: 300 PPO updates." in different
    # A method without a stored recipe (a baseline) cannot be judged either way.
    assert "| holds | - |" in orderings_table(checks, {"A": shared})
    assert "same training recipe" not in orderings_table(checks)


def test_a_departure_of_the_compared_variable_is_not_a_recipe_difference():
    """PPO-PSD draws the robots in its pedestrian map; PPO-SD has no pedestrian map at all: that is
    the variable "the pedestrian map helps" compares, so the two still share a recipe."""
    ordering = next(o for o in PAPER_ORDERINGS if (o.better, o.worse) == ("PPO-PSD", "PPO-SD"))
    results = {(s, m): summary(400, 500) for s in ordering.scenarios for m in ("PPO-PSD", "PPO-SD")}
    shared = ["env.scene_max_steps 200 (default 1000; the paper does not say)", "600 PPO updates"]
    psd = [*shared, "env.sensors.ped-map: {'robots': True} (paper: {})"]
    table = orderings_table(check_orderings(results, [ordering]), {"PPO-PSD": psd, "PPO-SD": shared})
    assert table.count("| not resolved | yes |") == 4 and "only PPO-PSD" not in table
