"""One PNG with every experiment of docs/training.md, "Sample efficiency": success against wall-clock time.

    python docs/experiments/plot_experiments.py

Left: the training success rate (the stochastic policy on the training scenes, a 50-iteration moving
average) of every ``*_metrics.csv`` here, against its ``wall_s`` column (seconds since the run's
pretraining started). Right four: the greedy success of evaluated checkpoints on 100 episodes per
scenario (``success_vs_wall_clock.csv``, written by ``evaluate_checkpoints.py``), with Wilson 95 %
intervals.
"""

from __future__ import annotations

import csv
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCENARIOS = ("random-orca", "circular-orca", "random-sfm", "circular-sfm")
WINDOW = 50


def moving_average(values: list[float]) -> list[float]:
    out = []
    for i in range(len(values)):
        chunk = [v for v in values[max(0, i - WINDOW + 1) : i + 1] if v == v]  # NaN != NaN
        out.append(sum(chunk) / len(chunk) if chunk else float("nan"))
    return out


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 5, figsize=(20, 3.8), dpi=100, sharey=True)
    runs = sorted(HERE.glob("*_metrics.csv"))
    for index, path in enumerate(runs):
        with open(path) as handle:
            rows = list(csv.DictReader(handle))
        hours = [float(r["wall_s"]) / 3600 for r in rows]
        success = moving_average([float(r["success_rate"]) for r in rows])
        axes[0].plot(hours, success, color=f"C{index}", label=path.stem.removesuffix("_metrics"))
    axes[0].set_title(f"training success ({WINDOW}-iteration mean)")
    axes[0].legend(fontsize=7, loc="lower right")
    with open(HERE / "success_vs_wall_clock.csv") as handle:
        greedy = list(csv.DictReader(handle))
    labels = list(dict.fromkeys(r["run"] for r in greedy))
    for ax, scenario in zip(axes[1:], SCENARIOS, strict=True):
        for index, run in enumerate(labels):
            points = sorted(
                (float(r["wall_s"]) / 3600, float(r["success"]), float(r["ci_low"]), float(r["ci_high"]))
                for r in greedy
                if r["run"] == run and r["scenario"] == scenario
            )
            if not points:
                continue
            hours, success, low, high = zip(*points, strict=True)
            ax.errorbar(
                hours,
                success,
                yerr=[
                    [s - lo for s, lo in zip(success, low, strict=True)],
                    [h - s for s, h in zip(success, high, strict=True)],
                ],
                marker="o",
                capsize=3,
                color=plt.cm.tab20(index % 20),  # more runs than the 10 default colours
                label=run,
            )
        ax.set_title(f"greedy success, {scenario}")
    axes[1].legend(fontsize=7, loc="lower right")
    for ax in axes:
        ax.axhline(0.9, color="0.5", linestyle="--", linewidth=0.8)
        ax.set_xlabel("wall-clock time since the run started, h (2-core VM)")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(HERE / "success_vs_wall_clock.png")
    plt.close(fig)


if __name__ == "__main__":
    main()
