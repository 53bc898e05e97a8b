"""Greedy success of a run's checkpoints against wall-clock time: the CSV and PNG of docs/experiments/.

    python docs/experiments/evaluate_checkpoints.py RUN_LABEL RUN_DIR CHECKPOINT... \
        [--episodes 100] [--seed 12345] [--offset-seconds S] [--out docs/experiments/success_vs_wall_clock.csv]

Each checkpoint (``model_<it>.pt`` or ``pretrained.pt``) is evaluated greedily on random-orca,
circular-orca, random-sfm and circular-sfm (``pedsimkit.eval.runner.evaluate``, scene seeds from
``--seed``, which training never uses). Its wall-clock time is read from the run's
``metrics.csv`` (``wall_s`` of the checkpoint's iteration; for ``pretrained.pt`` the start of the
first PPO iteration). Rows are appended to the CSV (one per checkpoint and scenario, with Wilson 95 %
intervals) and the PNG is redrawn from every run in the CSV.
"""

from __future__ import annotations

import argparse
import csv
import re
from pathlib import Path

from pedsimkit.eval.metrics import summarize
from pedsimkit.eval.runner import EVAL_SCENARIOS, evaluate, resolve_policy

SCENARIOS = ("random-orca", "circular-orca", "random-sfm", "circular-sfm")
FIELDS = ["run", "checkpoint", "iteration", "wall_s", "scenario", "episodes", "success", "ci_low", "ci_high"]


def wall_clock(run_dir: Path, checkpoint: Path, offset_s: float | None) -> tuple[int, float]:
    """(iteration, wall seconds) of a checkpoint; iteration -1 for pretrained.pt.

    ``offset_s`` + ``wall_s`` of metrics.csv: the offset is the time spent before this run's clock
    started (the pretraining of the run whose clone a ``runner.init_from`` run starts from). Files
    written before the ``wall_s`` column existed give the offset (then: their own pretraining's
    measured wall time) plus the summed collection and update seconds.
    """
    offset = offset_s or 0.0
    with open(run_dir / "metrics.csv") as handle:
        rows = list(csv.DictReader(handle))
    match = re.match(r"model_(\d+)\.pt$", checkpoint.name)
    iteration = -1 if match is None else int(match.group(1))
    if rows and rows[0].get("wall_s"):
        if iteration < 0:  # pretrained.pt: before the first PPO iteration
            first = rows[0]
            return -1, offset + float(first["wall_s"]) - float(first["collect_s"]) - float(first["learn_s"])
        return iteration, offset + float(next(r for r in rows if int(r["iteration"]) == iteration)["wall_s"])
    if offset_s is None:
        raise SystemExit(f"{run_dir}/metrics.csv has no wall_s column: pass --offset-seconds")
    spent = sum(float(r["collect_s"]) + float(r["learn_s"]) for r in rows if int(r["iteration"]) <= iteration)
    return iteration, offset + spent


def plot(csv_path: Path, png_path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(csv_path) as handle:
        rows = list(csv.DictReader(handle))
    fig, axes = plt.subplots(1, 4, figsize=(16, 4.6), dpi=110, sharey=True)
    for ax, scenario in zip(axes, SCENARIOS, strict=True):
        for index, run in enumerate(dict.fromkeys(r["run"] for r in rows)):
            points = sorted(
                (float(r["wall_s"]) / 3600, float(r["success"]), float(r["ci_low"]), float(r["ci_high"]))
                for r in rows
                if r["run"] == run and r["scenario"] == scenario
            )
            hours, success, low, high = zip(*points, strict=True)
            ax.plot(hours, success, marker="o", color=f"C{index}", label=run)
            ax.fill_between(hours, low, high, color=f"C{index}", alpha=0.15)
        ax.axhline(0.9, color="0.5", linestyle="--", linewidth=0.8)
        ax.set_title(scenario)
        ax.set_xlabel("wall-clock time, h (2-core VM)")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("greedy success rate")
    # Below the panels, where it hides no run's points.
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=3, frameon=False)
    fig.tight_layout(rect=(0, 0.16, 1, 1))
    fig.savefig(png_path)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("label")
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("checkpoints", type=Path, nargs="+")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=12345)
    parser.add_argument(
        "--offset-seconds", type=float, default=None, help="wall time before the run's clock started (see wall_clock)"
    )
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("success_vs_wall_clock.csv"))
    args = parser.parse_args()
    new = not args.out.exists()
    with open(args.out, "a", newline="") as handle:
        writer = csv.DictWriter(handle, FIELDS)
        if new:
            writer.writeheader()
        for checkpoint in args.checkpoints:
            iteration, wall = wall_clock(args.run_dir, checkpoint, args.offset_seconds)
            policy = resolve_policy(str(checkpoint))
            for scenario in SCENARIOS:
                records = evaluate(policy, EVAL_SCENARIOS[scenario], episodes=args.episodes, seed=args.seed)
                mean, low, high = summarize(records, by_strategy=False).values["success_rate"]
                writer.writerow(
                    {
                        "run": args.label,
                        "checkpoint": checkpoint.name,
                        "iteration": iteration,
                        "wall_s": f"{wall:.0f}",
                        "scenario": scenario,
                        "episodes": len(records),
                        "success": f"{mean:.3f}",
                        "ci_low": f"{low:.3f}",
                        "ci_high": f"{high:.3f}",
                    }
                )
                print(f"{args.label} {checkpoint.name} {scenario}: {mean:.3f} [{low:.3f}, {high:.3f}]", flush=True)
    plot(args.out, args.out.with_suffix(".png"))


if __name__ == "__main__":
    main()
