"""Reports: the paper's Table 2 side by side with ours, a Fig. 5-style bar chart, JSON lines.

The paper's numbers (Yao, Chen et al., IROS 2021, Table II) are data here, not results.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from pedsimkit._atomic import atomic_write, atomic_write_text
from pedsimkit.eval.metrics import EpisodeRecord, MetricSummary, success_difference_interval

__all__ = [
    "FIG5_SCENARIOS",
    "PAPER_ORDERINGS",
    "PAPER_TABLE2",
    "PSD_STAGE_1",
    "SHIELD_AND_CAPTURE",
    "TABLE2_ROWS",
    "Ordering",
    "OrderingCheck",
    "check_orderings",
    "fig5_chart",
    "orderings_table",
    "recipe_differences",
    "summary_table",
    "table2",
    "write_jsonl",
]

TABLE2_ROWS = [
    ("Random scenario with ORCA", "random-orca"),
    ("Circular scenario with ORCA", "circular-orca"),
    ("Random scenario with SFM", "random-sfm"),
    ("Circular scenario with SFM", "circular-sfm"),
]
"""Table 2's environments and the evaluation scenario that reproduces each."""

METHODS = ["ORCA", "PPO-SD", "PPO-PSC", "PPO-PSD"]
"""The paper's methods: always a row, "-" where we have no result."""

PSD_STAGE_1 = "PPO-PSD (stage 1)"
"""PPO-PSD before its last training stage: trained with the same recipe as PPO-SD, PPO-PSC,
PPO-ORCA and PPO-SFM, so the paper's orderings can be checked like for like."""

SHIELD_AND_CAPTURE = "PPO-PSD + shield + capture"
"""The shipped PPO-PSD with its action shield and goal capture at inference (not the paper's policy)."""

EXTRA_METHODS = ["ORCA (unicycle)", PSD_STAGE_1, "PPO-PSD + shield", SHIELD_AND_CAPTURE]
"""Methods the paper does not have (its columns read "-"): a row only when there is a result."""

PAPER_TABLE2: dict[tuple[str, str], tuple[float | None, float | None, float | None]] = {
    ("random-orca", "ORCA"): (0.464, 2.97, None),
    ("random-orca", "PPO-SD"): (0.856, 3.60, 0.63),
    ("random-orca", "PPO-PSC"): (0.862, 5.64, 0.74),
    ("random-orca", "PPO-PSD"): (0.936, 4.83, 0.57),
    ("circular-orca", "ORCA"): (0.862, 7.54, None),
    ("circular-orca", "PPO-SD"): (0.916, 4.25, 0.82),
    ("circular-orca", "PPO-PSC"): (0.948, 5.18, 1.02),
    ("circular-orca", "PPO-PSD"): (0.994, 4.87, 0.57),
    ("random-sfm", "ORCA"): (0.318, 1.53, None),
    ("random-sfm", "PPO-SD"): (0.840, 3.45, 0.63),
    ("random-sfm", "PPO-PSC"): (0.873, 4.90, 0.74),
    ("random-sfm", "PPO-PSD"): (0.968, 4.99, 0.56),
    ("circular-sfm", "ORCA"): (0.216, 1.43, None),
    ("circular-sfm", "PPO-SD"): (0.902, 4.49, 0.84),
    ("circular-sfm", "PPO-PSC"): (0.924, 6.22, 0.97),
    ("circular-sfm", "PPO-PSD"): (0.996, 5.90, 0.63),
}
"""(scenario, method) -> (success rate, extra time s, angular-velocity change rad/s) from the paper."""

FIG5_SCENARIOS = [
    ("ORCA-random", "random-orca"),
    ("SFM-random", "random-sfm"),
    ("ORCA-circular", "circular-orca"),
    ("SFM-circular", "circular-sfm"),
    ("PPO-circular", "robots-circular"),
]
"""Fig. 5's five scenarios."""


@dataclass(frozen=True)
class Ordering:
    """A claim of the paper: ``better`` has a higher success rate than ``worse`` on each scenario.

    ``variable``: the config field the claim compares, where a departure can name it (a departure
    phrase starting with it is the compared variable itself, not a difference of recipe).
    """

    claim: str
    better: str
    worse: str
    scenarios: tuple[str, ...]
    variable: str | None = None


_TABLE2_SCENARIOS = tuple(scenario for _, scenario in TABLE2_ROWS)
_FIG5_SCENARIOS = tuple(scenario for _, scenario in FIG5_SCENARIOS)

PAPER_ORDERINGS = [
    Ordering("the pedestrian map helps (Table 2)", "PPO-PSD", "PPO-SD", _TABLE2_SCENARIOS, "env.sensors.ped-map"),
    Ordering("the pedestrian map helps (Table 2)", "PPO-PSC", "PPO-SD", _TABLE2_SCENARIOS, "env.sensors.ped-map"),
    Ordering("discrete actions beat continuous ones (Table 2)", "PPO-PSD", "PPO-PSC", _TABLE2_SCENARIOS),
    Ordering("training on both strategies beats ORCA only (Fig. 5)", "PPO-PSD", "PPO-ORCA", _FIG5_SCENARIOS),
    Ordering("training on both strategies beats SFM only (Fig. 5)", "PPO-PSD", "PPO-SFM", _FIG5_SCENARIOS),
    Ordering(
        "a single-strategy policy is better on its own strategy (Fig. 5)",
        "PPO-ORCA",
        "PPO-SFM",
        ("random-orca", "circular-orca"),
    ),
    Ordering(
        "a single-strategy policy is better on its own strategy (Fig. 5)",
        "PPO-SFM",
        "PPO-ORCA",
        ("random-sfm", "circular-sfm"),
    ),
]
# Each claim about PPO-PSD once more with PSD's first stage in its place: the shipped PPO-PSD has
# one training stage the other policies do not (configs/ppo_psd_mixed.yaml), its first stage has
# their recipe.
PAPER_ORDERINGS += [
    Ordering(
        f"{o.claim}, like for like",
        PSD_STAGE_1 if o.better == "PPO-PSD" else o.better,
        PSD_STAGE_1 if o.worse == "PPO-PSD" else o.worse,
        o.scenarios,
        o.variable,
    )
    for o in PAPER_ORDERINGS
    if "PPO-PSD" in (o.better, o.worse)
]
"""The orderings the paper reports in Table 2 and for Fig. 5 (Sec. IV-C), as checks on our results."""


@dataclass(frozen=True)
class OrderingCheck:
    """One ordering on one scenario: the success difference (better - worse) with its 95 % interval.

    ``verdict`` is "holds" (the interval lies above 0), "reversed" (below 0), "not resolved" (it
    contains 0: the episodes cannot tell the two apart) or "missing" (a result is absent).
    """

    ordering: Ordering
    scenario: str
    difference: float
    low: float
    high: float
    verdict: str


def _successes(summary: MetricSummary) -> tuple[int, int]:
    """(successful episodes, episodes) of a summary."""
    return round(summary.mean("success_rate") * summary.episodes), summary.episodes


def check_orderings(
    results: Mapping[tuple[str, str], MetricSummary], orderings: Sequence[Ordering] = PAPER_ORDERINGS
) -> list[OrderingCheck]:
    """Every ordering on every one of its scenarios against ``results[(scenario, method)]``."""
    checks = []
    for ordering in orderings:
        for scenario in ordering.scenarios:
            better, worse = results.get((scenario, ordering.better)), results.get((scenario, ordering.worse))
            if better is None or worse is None or not better.episodes or not worse.episodes:
                checks.append(OrderingCheck(ordering, scenario, math.nan, math.nan, math.nan, "missing"))
                continue
            diff, low, high = success_difference_interval(*_successes(better), *_successes(worse))
            verdict = "holds" if low > 0 else "reversed" if high < 0 else "not resolved"
            checks.append(OrderingCheck(ordering, scenario, diff, low, high, verdict))
    return checks


def recipe_differences(
    better: Sequence[str], worse: Sequence[str], variable: str | None = None
) -> tuple[list[str], list[str]]:
    """(departures only ``better``'s training has, only ``worse``'s) from two lists of
    :func:`pedsimkit.policies.config.training_departures` phrases: what else differs between two
    policies besides the variable an ordering compares (both empty: a like-for-like comparison).
    Phrases that start with ``variable`` are about the compared variable itself and are left out."""

    def other(phrase: str) -> bool:
        return variable is None or not phrase.startswith(variable)

    return (
        [d for d in better if d not in worse and other(d)],
        [d for d in worse if d not in better and other(d)],
    )


def orderings_table(checks: Sequence[OrderingCheck], recipes: Mapping[str, Sequence[str]] | None = None) -> str:
    """The checks as Markdown: a row per (ordering, scenario) and a count of each verdict.

    ``recipes`` (method -> its training departures, as in the report's methods table) adds a
    column saying whether each comparison is like for like, and lists below the table what else
    differs between the two trainings where it is not: such a verdict cannot be laid on the
    compared variable alone.
    """
    header = "| claim | scenario | ordering | success difference [95 %] | verdict |"
    if recipes is not None:
        header += " same training recipe |"
    lines = [header, "|" + "---|" * header.count(" |")]
    confounded: dict[tuple[str, str], tuple[list[str], list[str]]] = {}
    for check in checks:
        difference = (
            "-"
            if not math.isfinite(check.difference)
            else f"{check.difference:+.3f} [{check.low:+.3f}, {check.high:+.3f}]"
        )
        better, worse = check.ordering.better, check.ordering.worse
        row = f"| {check.ordering.claim} | {check.scenario} | {better} > {worse} | {difference} | {check.verdict} |"
        if recipes is not None:
            if better not in recipes or worse not in recipes:
                row += " - |"
            else:
                only_better, only_worse = recipe_differences(recipes[better], recipes[worse], check.ordering.variable)
                if only_better or only_worse:
                    confounded[(better, worse)] = (only_better, only_worse)
                row += f" {'no (below)' if only_better or only_worse else 'yes'} |"
        lines.append(row)
    counts = {v: sum(1 for c in checks if c.verdict == v) for v in ("holds", "not resolved", "reversed", "missing")}
    lines += ["", ", ".join(f"{v}: {n}" for v, n in counts.items() if n) + f" (of {len(checks)})."]
    if confounded:
        lines += [
            "",
            "Where the two trainings differ in more than the compared variable, a verdict measures the "
            "recipes as well (each list holds the departures from the paper only that policy's training has):",
            "",
        ]
        for (better, worse), (only_better, only_worse) in confounded.items():
            lines.append(
                f"- {better} vs {worse}: only {better}: {'; '.join(only_better) or 'nothing'}. "
                f"Only {worse}: {'; '.join(only_worse) or 'nothing'}."
            )
    return "\n".join(lines) + "\n"


def _fmt(value: float | None, digits: int = 3) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:.{digits}f}"


def _ci(summary: MetricSummary, name: str, digits: int = 3) -> str:
    mean, low, high = summary.values[name]
    if not math.isfinite(mean):
        return "-"
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


TABLE2_HEADER = [
    "Environment",
    "Method",
    "success (ours)",
    "success (paper)",
    "extra time s (ours)",
    "extra time s (paper)",
    "∇ω rad/s (ours)",
    "∇ω rad/s (paper)",
    "episodes",
]
"""Table 2's Markdown columns: each metric ours (mean [95 % interval]) beside the paper's."""

TABLE2_CSV_HEADER = [
    "environment",
    "method",
    "success",
    "success_low",
    "success_high",
    "paper_success",
    "extra_time",
    "extra_time_low",
    "extra_time_high",
    "paper_extra_time",
    "angular_velocity_change",
    "paper_angular_velocity_change",
    "episodes",
]
"""Table 2's CSV columns: our means with interval bounds, the paper's value, the episode count."""

PaperCell = tuple[float | None, float | None, float | None]


def _table2_markdown_row(label: str, method: str, ours: MetricSummary | None, paper: PaperCell) -> str:
    """One Markdown row: ours with intervals ("-" where we have no result) beside the paper's."""
    cells = [
        label,
        method,
        _ci(ours, "success_rate") if ours else "-",
        _fmt(paper[0]),
        _ci(ours, "extra_time", 2) if ours else "-",
        _fmt(paper[1], 2),
        _ci(ours, "angular_velocity_change", 2) if ours else "-",
        _fmt(paper[2], 2),
        str(ours.episodes) if ours else "0",
    ]
    return "| " + " | ".join(cells) + " |"


def _table2_csv_row(label: str, method: str, ours: MetricSummary | None, paper: PaperCell) -> list[object]:
    """One CSV row (:data:`TABLE2_CSV_HEADER`); empty cells where a value is missing."""
    paper_cells = ["" if value is None else value for value in paper]
    if ours is None:
        return [label, method, "", "", "", paper_cells[0], "", "", "", paper_cells[1], "", paper_cells[2], 0]
    success, extra_time = ours.values["success_rate"], ours.values["extra_time"]
    angular_mean = ours.values["angular_velocity_change"][0]
    return [
        label,
        method,
        *(f"{x:.4f}" for x in success),
        paper_cells[0],
        *(f"{x:.4f}" for x in extra_time),
        paper_cells[1],
        f"{angular_mean:.4f}",
        paper_cells[2],
        ours.episodes,
    ]


def table2(results: Mapping[tuple[str, str], MetricSummary]) -> tuple[str, str]:
    """Table 2 as (markdown, csv): ours (with 95 % intervals) beside the paper's for each cell.

    ``results[(scenario, method)]`` holds our summary; the paper's methods always get a row ("-"
    in our columns when missing), :data:`EXTRA_METHODS` only when there is a result.
    """
    md = ["| " + " | ".join(TABLE2_HEADER) + " |", "|" + "---|" * len(TABLE2_HEADER)]
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(TABLE2_CSV_HEADER)
    extra = [m for m in EXTRA_METHODS if any((scenario, m) in results for _, scenario in TABLE2_ROWS)]
    for label, scenario in TABLE2_ROWS:
        for method in METHODS + extra:
            paper = PAPER_TABLE2.get((scenario, method), (None, None, None))
            ours = results.get((scenario, method))
            md.append(_table2_markdown_row(label, method, ours, paper))
            writer.writerow(_table2_csv_row(label, method, ours, paper))
    return "\n".join(md) + "\n", buffer.getvalue()


def summary_table(summary: MetricSummary, title: str = "") -> str:
    """A markdown table of every metric (mean [95 % CI]) with one column per involved strategy."""
    strategies = list(summary.by_strategy)
    header = ["metric", f"all ({summary.episodes})", *(f"{s} ({summary.by_strategy[s].episodes})" for s in strategies)]
    lines = ([f"**{title}**", ""] if title else []) + ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name in summary.values:
        digits = 3 if name.endswith("rate") or "intrusion" in name else 2
        cells = [name, _ci(summary, name, digits)] + [_ci(summary.by_strategy[s], name, digits) for s in strategies]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def fig5_chart(success: Mapping[str, Mapping[str, float]], path: str | Path, title: str = "") -> Path:
    """Bar chart like the paper's Fig. 5: success rate of each policy on the five scenarios.

    Args:
        success: ``{policy label: {scenario name: success rate}}``.
    """
    # matplotlib loads only when Fig. 5 is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # after use("Agg"): no display is opened

    labels = [label for label, _ in FIG5_SCENARIOS]
    policies = list(success)
    width = 0.8 / max(1, len(policies))
    fig, ax = plt.subplots(figsize=(8, 3.6), dpi=110)
    for i, policy in enumerate(policies):
        values = [success[policy].get(scenario, math.nan) for _, scenario in FIG5_SCENARIOS]
        xs = [k + (i - (len(policies) - 1) / 2) * width for k in range(len(labels))]
        bars = ax.bar(xs, [0 if math.isnan(v) else v for v in values], width, label=policy)
        for bar, value in zip(bars, values, strict=True):
            ax.text(
                bar.get_x() + bar.get_width() / 2,
                bar.get_height() + 0.01,
                _fmt(value, 2),
                ha="center",
                va="bottom",
                fontsize=7,
            )
    ax.set_xticks(range(len(labels)), labels)
    ax.set_ylim(0, 1.1)
    ax.set_ylabel("success rate")
    ax.set_title(title or "Success rate on five scenarios (cf. paper Fig. 5)")
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    out = atomic_write(path, lambda tmp: fig.savefig(tmp, format="png"))
    plt.close(fig)
    return out


def write_jsonl(records: Iterable[EpisodeRecord], path: str | Path) -> Path:
    """One JSON object per episode (atomically)."""
    text = "".join(json.dumps(r.to_json(), sort_keys=True) + "\n" for r in records)
    return atomic_write_text(path, text)


def scenario_success(
    results: Mapping[tuple[str, str], MetricSummary], methods: Sequence[str]
) -> dict[str, dict[str, float]]:
    """``{method: {scenario: success}}`` for :func:`fig5_chart`."""
    return {m: {s: v.mean("success_rate") for (s, mm), v in results.items() if mm == m} for m in methods}
