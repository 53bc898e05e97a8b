"""``pedsimkit reproduce`` (Table 2 and Fig. 5) and ``pedsimkit demo`` (the README's main job)."""

from __future__ import annotations

from pathlib import Path

import typer

from pedsimkit._atomic import current_outputs
from pedsimkit.errors import ConfigError

__all__ = ["register"]


def reproduce(
    out: Path = typer.Option(Path("docs/report"), help="output directory"),
    episodes: int = typer.Option(500, min=1, help="episodes per scenario (the paper: 500)"),
    seed: int = typer.Option(0, help="base seed of the scene lists"),
    runs_dir: Path = typer.Option(Path("runs"), help="where trained runs live (runs/<config name>/policy.pt)"),
    train_missing: bool = typer.Option(
        False, "--train", help="train the variants that have no policy yet (hours on a CPU)"
    ),
) -> None:
    """Evaluate ORCA and every PPO variant and write Table 2 (beside the paper's) and Fig. 5."""
    # torch, rsl-rl and the evaluator load only for this command (`pedsimkit --help` stays fast)
    from pedsimkit.eval.reproduce import reproduce as run

    result = run(out, episodes=episodes, seed=seed, runs_dir=runs_dir, train_missing=train_missing, log=typer.echo)
    if result.missing:
        typer.echo(
            f"missing variants (train them with `pedsimkit train configs/<name>.yaml` or pass --train): "
            f"{', '.join(result.missing)}"
        )
    typer.echo(f"wrote {out}/report.md, table2.md, table2.csv, fig5.png, episodes.jsonl")


def demo(
    out: Path = typer.Option(Path("out/demo"), help="output directory"),
    episodes: int = typer.Option(100, min=1, help="episodes per scenario"),
    seed: int = typer.Option(0, help="base seed of the scene lists"),
    policy: Path | None = typer.Option(None, help="policy file (default: the shipped pretrained PPO-PSD)"),
) -> None:
    """The main job on its defaults: the pretrained PPO-PSD policy against ORCA on the four training scenarios."""
    # torch, rsl-rl and the evaluator load only for this command (`pedsimkit --help` stays fast)
    from pedsimkit.eval.reproduce import SHIPPED_POLICY
    from pedsimkit.eval.reproduce import demo as run

    chosen = policy or SHIPPED_POLICY
    if not chosen.is_file():
        raise ConfigError(f"{chosen}: no policy file; train one with `pedsimkit train configs/ppo_psd_mixed.yaml`")
    run(out, episodes=episodes, seed=seed, policy=chosen, log=typer.echo)
    outputs = current_outputs()  # the table is staged until the command ends
    table = outputs.where(out / "table2.md") if outputs is not None else out / "table2.md"
    typer.echo(table.read_text())
    typer.echo(f"wrote {out}/report.md (every metric with 95 % intervals), table2.csv, episodes.jsonl")


def register(app: typer.Typer) -> None:
    app.command("reproduce")(reproduce)
    app.command("demo")(demo)
