"""Training curves from a run directory's ``metrics.csv`` as a PNG (reward and success rate per iteration,
success rate per wall-clock hour)."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from pedsimkit._atomic import atomic_write
from pedsimkit._inputs import MAX_METRICS_BYTES, read_input_text
from pedsimkit.errors import DataError

__all__ = ["plot_training_curves"]


def _moving_average(values: list[float], window: int) -> list[float]:
    out = []
    for i in range(len(values)):
        chunk = [v for v in values[max(0, i - window + 1) : i + 1] if math.isfinite(v)]
        out.append(sum(chunk) / len(chunk) if chunk else math.nan)
    return out


def _numeric_row(row: dict[str, str | None]) -> bool:
    try:
        int(row["iteration"] or "")
        for key in ("mean_reward", "success_rate", "collect_s", "learn_s"):
            float(row[key] or "")
    except (TypeError, ValueError):
        return False
    return True


def plot_training_curves(run_dir: str | Path, out: str | Path, window: int = 10, title: str = "") -> Path:
    """Plot mean episode return and success rate per iteration, and success rate against wall-clock time
    (raw and a ``window`` moving average)."""
    metrics = Path(run_dir) / "metrics.csv"
    text = read_input_text(metrics, "training metrics file", MAX_METRICS_BYTES)
    rows = list(csv.DictReader(io.StringIO(text, newline="")))
    if not rows:
        raise DataError(f"{metrics}: no iterations recorded yet")
    try:
        iterations = [int(r["iteration"]) for r in rows]
        reward = [float(r["mean_reward"]) for r in rows]
        success = [float(r["success_rate"]) for r in rows]
        steps = [float(r["collect_s"]) + float(r["learn_s"]) for r in rows]
        seconds = sum(steps)
        # wall_s (since the run started, pretraining included); older files: collection + learning only.
        if all(r.get("wall_s") not in (None, "") for r in rows):
            wall = [float(r["wall_s"] or "") for r in rows]
        else:
            wall = [sum(steps[: i + 1]) for i in range(len(steps))]
    except KeyError as exc:
        raise DataError(f"{metrics}: no column {exc.args[0]!r} (not a pedsimkit metrics.csv)") from None
    except (TypeError, ValueError):
        bad = next(i for i, r in enumerate(rows, 2) if not _numeric_row(r))
        raise DataError(f"{metrics}: line {bad} is not a row of numbers") from None
    # matplotlib loads only when curves are drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # after use("Agg"): no display is opened

    fig, axes = plt.subplots(1, 3, figsize=(14, 3.6), dpi=110)
    hours = [w / 3600 for w in wall]
    panels = (
        (axes[0], iterations, reward, "mean episode return", "PPO iteration"),
        (axes[1], iterations, success, "success rate", "PPO iteration"),
        (axes[2], hours, success, "success rate", "wall-clock time, h"),
    )
    for ax, x, values, label, x_label in panels:
        ax.plot(x, values, color="0.75", linewidth=0.8, label="per iteration")
        ax.plot(x, _moving_average(values, window), color="C0", linewidth=1.8, label=f"{window}-iteration mean")
        ax.set_xlabel(x_label)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1:]:
        ax.set_ylim(-0.02, 1.02)
    axes[1].legend(fontsize=8, loc="upper left")
    fig.suptitle(
        title or f"{Path(run_dir).name}: {len(rows)} iterations, {seconds / 3600:.2f} h of collection + learning"
    )
    fig.tight_layout()
    path = atomic_write(out, lambda tmp: fig.savefig(tmp, format="png"))
    plt.close(fig)
    return path
