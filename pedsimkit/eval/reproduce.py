"""Reproduce the paper's Table 2 and Fig. 5, and the short demo report.

Each PPO variant comes from ``runs/<config name>/policy.pt`` (what ``pedsimkit train
configs/<config name>.yaml`` writes), else from the policy shipped as ``pedsimkit/data/<config name>.pt``.
Missing variants are trained first when asked (``--train``), otherwise reported as missing.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from pedsimkit._atomic import atomic_write_text
from pedsimkit.errors import PedsimkitError
from pedsimkit.eval.metrics import EpisodeRecord, MetricSummary, summarize
from pedsimkit.eval.report import (
    FIG5_SCENARIOS,
    PSD_STAGE_1,
    SHIELD_AND_CAPTURE,
    TABLE2_ROWS,
    check_orderings,
    fig5_chart,
    orderings_table,
    scenario_success,
    summary_table,
    table2,
    write_jsonl,
)
from pedsimkit.eval.runner import EVAL_SCENARIOS, evaluate, resolve_policy
from pedsimkit.eval.training_monitor import open_training_monitor
from pedsimkit.policies.config import TrainConfig, load_train_config, training_departures
from pedsimkit.policies.ppo_policy import load_policy
from pedsimkit.policies.trainer import train

__all__ = [
    "CAPTURE_HORIZON",
    "SHIELD_HORIZON",
    "SHIPPED_POLICY",
    "VARIANT_CONFIGS",
    "ReproduceResult",
    "demo",
    "find_policy",
    "reproduce",
    "shielded",
    "training_of",
]

SHIPPED_DIR = Path(__file__).resolve().parents[1] / "data"
"""Where the trained policies shipped with pedsimkit lie, one per config: ``<config name>.pt``."""

SHIPPED_POLICY = SHIPPED_DIR / "ppo_psd_mixed.pt"
"""The pretrained PPO-PSD policy shipped with pedsimkit (trained by configs/ppo_psd_mixed.yaml,
which starts from configs/ppo_psd_mixed_base.yaml's policy)."""

VARIANT_CONFIGS = {
    "PPO-SD": "ppo_sd_mixed",
    "PPO-PSC": "ppo_psc_mixed",
    PSD_STAGE_1: "ppo_psd_mixed_base",
    "PPO-PSD": "ppo_psd_mixed",
    "PPO-ORCA": "ppo_orca_only",
    "PPO-SFM": "ppo_sfm_only",
}
"""Method label -> training config (configs/<name>.yaml, runs/<name>/)."""

SHIELD_HORIZON = 0.6
"""s: the action shield of the report's "PPO-PSD + shield" row (chosen on scene seed 12345, docs/training.md)."""


CAPTURE_HORIZON = 1.5
"""s: the goal capture of the report's "PPO-PSD + shield + capture" row (chosen on scene seed 12345, training.md)."""


def shielded(policy_path: str, capture: bool = False) -> str:
    """The ``ppo`` policy reference of a policy file with the sensor-map action shield on (and,
    with ``capture``, goal capture too)."""
    captured = f", capture_horizon={CAPTURE_HORIZON}" if capture else ""
    return f"ppo(checkpoint='{policy_path}', shield_horizon={SHIELD_HORIZON}{captured})"


def find_policy(method: str, runs_dir: Path) -> Path | None:
    """The policy file of a method: ``runs/<config>/policy.pt`` (a run of its config here) first,
    else the one shipped in ``pedsimkit/data/<config>.pt``, else None."""
    config = VARIANT_CONFIGS[method]
    for candidate in (runs_dir / config / "policy.pt", SHIPPED_DIR / f"{config}.pt"):
        if candidate.is_file():
            return candidate
    return None


@dataclass
class ReproduceResult:
    """Everything the report was built from."""

    results: dict[tuple[str, str], MetricSummary] = field(default_factory=dict)
    records: list[EpisodeRecord] = field(default_factory=list)
    policies: dict[str, str] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)
    timings: dict[tuple[str, str], float] = field(default_factory=dict)
    training: dict[str, tuple[str, int, list[str]]] = field(default_factory=dict)
    """Method -> (config name, PPO updates, departures from the paper's procedure) of each PPO policy."""


def training_of(path: str | Path, _seen: frozenset[Path] = frozenset()) -> tuple[str, int, list[str]]:
    """(config name, PPO updates, :func:`training_departures`) of a policy file, from the config it stores.

    A policy trained from another policy file (``runner.init_from``, relative to the working
    directory) was trained in stages: where that file can be read, its training is part of this
    one, so the name is both stages' (``first → second``), the updates add up and the earlier
    stage's departures come first (each once).

    Raises:
        DataError: the file is not a pedsimkit checkpoint or its config is unreadable.
    """
    loaded = load_policy(path)
    name, updates, departures = loaded.config.name, loaded.iteration + 1, training_departures(loaded.config)
    start = loaded.config.runner.init_from
    seen = _seen | {Path(path).resolve()}
    if start is not None and Path(start).is_file() and Path(start).resolve() not in seen:
        try:
            earlier_name, earlier_updates, earlier = training_of(start, seen)
        except PedsimkitError:  # a plain rsl-rl file, or unreadable: "starts from the networks of" says it
            pass
        else:
            name, updates = f"{earlier_name} → {name}", earlier_updates + updates
            departures = [*earlier, *(d for d in departures if d not in earlier)]
    return name, updates, departures


def _run(
    result: ReproduceResult,
    method: str,
    policy_ref: str,
    scenario: str,
    episodes: int,
    seed: int,
    log: Callable[[str], None],
) -> None:
    if (scenario, method) in result.results:
        return
    policy = resolve_policy(policy_ref)
    started = time.perf_counter()
    records = evaluate(policy, EVAL_SCENARIOS[scenario], episodes=episodes, seed=seed, policy_label=method)
    elapsed = time.perf_counter() - started
    summary = summarize(records)
    result.results[(scenario, method)] = summary
    result.records.extend(records)
    result.timings[(scenario, method)] = elapsed
    log(
        f"{method:>9} on {scenario:<16} success {summary.mean('success_rate'):.3f} "
        f"({episodes} episodes, {elapsed:.1f} s)"
    )


def reproduce(
    out_dir: Path,
    episodes: int = 500,
    seed: int = 0,
    runs_dir: Path = Path("runs"),
    configs_dir: Path = Path("configs"),
    train_missing: bool = False,
    log: Callable[[str], None] = print,
) -> ReproduceResult:
    """Evaluate ORCA and every available PPO variant; write table2.md/.csv, fig5.png, episodes.jsonl, report.md."""
    result = ReproduceResult()
    result.policies["ORCA"] = "orca"
    result.policies["ORCA (unicycle)"] = "orca-unicycle"
    for method, config_name in VARIANT_CONFIGS.items():
        path = find_policy(method, runs_dir)
        if path is None and train_missing:
            log(f"training {method} with {configs_dir / (config_name + '.yaml')}")
            config = _with_earlier_stages(load_train_config(configs_dir / f"{config_name}.yaml"), result.policies)
            trained = train(config, runs_dir / config_name, monitor=open_training_monitor)
            path = trained.policy_path
        if path is None:
            result.missing.append(method)
        else:
            result.policies[method] = str(path)
            result.training[method] = training_of(path)
    if "PPO-PSD" in result.policies:  # the same policy file, with the shield (and goal capture) at inference
        result.policies["PPO-PSD + shield"] = shielded(_shown(result.policies["PPO-PSD"]))
        result.policies[SHIELD_AND_CAPTURE] = shielded(_shown(result.policies["PPO-PSD"]), capture=True)
    table2_methods = ["ORCA", "ORCA (unicycle)", "PPO-SD", "PPO-PSC", PSD_STAGE_1, "PPO-PSD"]
    for method in [*table2_methods, "PPO-PSD + shield", SHIELD_AND_CAPTURE]:
        if method in result.policies:
            for _, scenario in TABLE2_ROWS:
                _run(result, method, result.policies[method], scenario, episodes, seed, log)
    fig5_methods = [m for m in ["PPO-PSD", PSD_STAGE_1, "PPO-ORCA", "PPO-SFM"] if m in result.policies]
    for method in fig5_methods:
        for _, scenario in FIG5_SCENARIOS:
            _run(result, method, result.policies[method], scenario, episodes, seed, log)
    out_dir.mkdir(parents=True, exist_ok=True)
    md, csv_text = table2(result.results)
    atomic_write_text(out_dir / "table2.md", md)
    atomic_write_text(out_dir / "table2.csv", csv_text)
    success = scenario_success(result.results, fig5_methods)
    labels = {
        "PPO-PSD": "PPO-multi (PSD)",
        PSD_STAGE_1: "PPO-multi (PSD, stage 1)",
        "PPO-ORCA": "PPO-ORCA",
        "PPO-SFM": "PPO-SFM",
    }
    fig5_chart({labels[m]: success[m] for m in fig5_methods}, out_dir / "fig5.png")
    write_jsonl(result.records, out_dir / "episodes.jsonl")
    atomic_write_text(out_dir / "report.md", _report_text(result, episodes, seed, md))
    return result


def _with_earlier_stages(config: TrainConfig, found: dict[str, str]) -> TrainConfig:
    """A config that starts from a shipped policy file (``runner.init_from``, a ``ppo`` teacher's
    checkpoint) of a method found earlier in this run starts from the policy found for it instead,
    so that ``--train`` trains a later stage on the earlier stage it just trained."""
    replace = {
        str(SHIPPED_DIR / f"{VARIANT_CONFIGS[method]}.pt"): path
        for method, path in found.items()
        if method in VARIANT_CONFIGS
    }

    def moved(reference: str | None) -> str | None:
        if reference is None:
            return None
        return replace.get(str(Path(reference).resolve()), reference)

    runner = config.runner.model_copy(update={"init_from": moved(config.runner.init_from)})
    params = dict(config.pretrain.expert_params)
    if isinstance(params.get("checkpoint"), str):
        params["checkpoint"] = moved(params["checkpoint"])
    pretrain = config.pretrain.model_copy(update={"expert_params": params})
    return config.model_copy(update={"runner": runner, "pretrain": pretrain})


def _shown(reference: str) -> str:
    """A policy path relative to the working directory when it lies below it (reports move with a repo)."""
    path = Path(reference)
    if path.is_absolute():
        try:
            return str(path.relative_to(Path.cwd()))
        except ValueError:
            return str(path)
    return reference


def _report_text(result: ReproduceResult, episodes: int, seed: int, table: str, fig5: bool = True) -> str:
    lines = [
        "# Reproduction of Table 2 and Fig. 5",
        "",
        f"{episodes} episodes per scenario, scene seeds {seed}/0..; means with 95 % intervals "
        "(Wilson for rates, normal for means). The paper's numbers are in the columns beside ours.",
        "",
        "Policies: " + ", ".join(f"{m} = `{_shown(p)}`" for m, p in result.policies.items()),
        "",
    ]
    if result.missing:
        lines += [f"Not available (no trained policy in runs/): {', '.join(result.missing)}.", ""]
    if result.training:
        lines += [
            "How each PPO policy was trained, read from the config stored in its file: every departure "
            "from the paper's procedure (Table I, reward, sensors, critic, starting point).",
            "",
            "| method | config | PPO updates | departures from the paper's procedure |",
            "|---|---|---|---|",
        ]
        for method, (name, updates, departures) in result.training.items():
            lines.append(f"| {method} | `{name}` | {updates} | {'; '.join(departures) or 'none'} |")
        lines.append("")
    if "PPO-PSD + shield" in result.policies:
        lines += [
            "PPO-PSD + shield is the PPO-PSD policy file with the `ppo` policy's action shield "
            f"(`shield_horizon` {SHIELD_HORIZON} s): of the 28 actions it takes the most probable one whose "
            "next seconds keep the robot's disc off the sensor map's occupied cells and the pedestrian "
            "map's movers, predicted at their velocity. A departure at inference, not in the paper "
            '(docs/training.md, "An action shield over the maps").',
            "",
        ]
    if SHIELD_AND_CAPTURE in result.policies:
        lines += [
            f"{SHIELD_AND_CAPTURE} adds the `ppo` policy's goal capture (`capture_horizon` {CAPTURE_HORIZON} s): "
            "where some of the shield's allowed actions, held that long, bring the robot within its arrival "
            "tolerance of the goal, it takes the most probable of those. Another departure at inference "
            '(docs/training.md, "Goal capture").',
            "",
        ]
    lines += ["## Table 2", "", table]
    if fig5:
        lines += ["## Fig. 5", "", "![success on five scenarios](fig5.png)", ""]
        lines += [
            "## The paper's orderings",
            "",
            "Each claim of Table 2 and Sec. IV-C as a success difference (better - worse) with its 95 % "
            "interval (Newcombe's hybrid score): it holds when the interval lies above 0, is reversed "
            "below 0, and is not resolved when the interval contains 0. The last column says whether "
            "the two policies were trained the same way apart from the compared variable.",
            "",
            orderings_table(
                check_orderings(result.results),
                # the number of updates is part of a recipe too (the paper's is not stated)
                {m: [*departures, f"{updates} PPO updates"] for m, (_, updates, departures) in result.training.items()},
            ),
        ]
    lines += ["## Every metric, by scenario", ""]
    for (scenario, method), summary in result.results.items():
        lines.append(summary_table(summary, f"{method} on {scenario} ({result.timings[(scenario, method)]:.1f} s)"))
    return "\n".join(lines) + "\n"


def demo(
    out_dir: Path, episodes: int = 100, seed: int = 0, policy: Path | None = None, log: Callable[[str], None] = print
) -> ReproduceResult:
    """The README's main job: the shipped PPO-PSD policy and the ORCA baseline on the four training
    scenarios; writes ``report.md``, ``table2.md``/``.csv`` and ``episodes.jsonl`` to ``out_dir``."""
    result = ReproduceResult()
    policy_path = policy or SHIPPED_POLICY
    result.policies = {"PPO-PSD": str(policy_path), "ORCA": "orca", "ORCA (unicycle)": "orca-unicycle"}
    for _, scenario in TABLE2_ROWS:
        for method, ref in result.policies.items():
            _run(result, method, ref, scenario, episodes, seed, log)
    out_dir.mkdir(parents=True, exist_ok=True)
    md, csv_text = table2(result.results)
    atomic_write_text(out_dir / "table2.md", md)
    atomic_write_text(out_dir / "table2.csv", csv_text)
    write_jsonl(result.records, out_dir / "episodes.jsonl")
    atomic_write_text(
        out_dir / "report.md",
        _report_text(result, episodes, seed, md, fig5=False).replace(
            "# Reproduction of Table 2 and Fig. 5", "# pedsimkit demo: pretrained PPO-PSD against the ORCA baseline"
        ),
    )
    return result
