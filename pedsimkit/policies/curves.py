"""Training curves from a run directory's ``metrics.csv`` as a PNG (reward and success rate)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from pedsimkit._atomic import atomic_write
from pedsimkit.errors import DataError

__all__ = ["plot_training_curves"]


def _moving_average(values: list[float], window: int) -> list[float]:
    out = []
    for i in range(len(values)):
        chunk = [v for v in values[max(0, i - window + 1) : i + 1] if math.isfinite(v)]
        out.append(sum(chunk) / len(chunk) if chunk else math.nan)
    return out


def plot_training_curves(run_dir: str | Path, out: str | Path, window: int = 10, title: str = "") -> Path:
    """Plot mean episode return and success rate per iteration (raw and a ``window`` moving average)."""
    metrics = Path(run_dir) / "metrics.csv"
    try:
        with open(metrics, newline="") as handle:
            rows = list(csv.DictReader(handle))
    except OSError as exc:
        raise DataError(f"{metrics}: cannot read training metrics ({exc.strerror or exc})") from None
    if not rows:
        raise DataError(f"{metrics}: no iterations recorded yet")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    iterations = [int(r["iteration"]) for r in rows]
    reward = [float(r["mean_reward"]) for r in rows]
    success = [float(r["success_rate"]) for r in rows]
    seconds = sum(float(r["collect_s"]) + float(r["learn_s"]) for r in rows)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), dpi=110)
    for ax, values, label in ((axes[0], reward, "mean episode return"), (axes[1], success, "success rate")):
        ax.plot(iterations, values, color="0.75", linewidth=0.8, label="per iteration")
        ax.plot(
            iterations, _moving_average(values, window), color="C0", linewidth=1.8, label=f"{window}-iteration mean"
        )
        ax.set_xlabel("PPO iteration (2048 robot steps each)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[1].set_ylim(-0.02, 1.02)
    axes[1].legend(fontsize=8, loc="upper left")
    fig.suptitle(
        title or f"{Path(run_dir).name}: {len(rows)} iterations, {seconds / 3600:.2f} h of collection + learning"
    )
    fig.tight_layout()
    path = atomic_write(out, lambda tmp: fig.savefig(tmp, format="png"))
    plt.close(fig)
    return path
