"""``pedsimkit plugins``: every registered plug-in with its kind, origin and description."""

from __future__ import annotations

import typer

from pedsimkit.core.plugins import PluginKind, get_registry
from pedsimkit.errors import ConfigError

__all__ = ["register"]


def plugins(
    kind: str = typer.Option("", help="only this kind: behavior, sensor or policy"),
) -> None:
    """List the registered plug-ins (name, kind, distribution and version, description)."""
    registry = get_registry()
    kinds: list[PluginKind] = ["behavior", "sensor", "policy"]
    if kind:
        if kind not in kinds:
            raise ConfigError(f"--kind: unknown kind {kind!r}; known: {', '.join(kinds)}")
        kinds = [kind]
    rows = [
        (info.name, info.kind, info.origin, info.description)
        for k in kinds
        for info in sorted(registry.plugins[k].values(), key=lambda i: i.name)
    ]
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(("name", "kind", "distribution"))]
    header = f"{'name':<{widths[0]}}  {'kind':<{widths[1]}}  {'distribution':<{widths[2]}}  description"
    typer.echo(header)
    for name, k, origin, desc in rows:
        typer.echo(f"{name:<{widths[0]}}  {k:<{widths[1]}}  {origin:<{widths[2]}}  {desc}")
    for failure in registry.failures:
        typer.echo(f"warning: {failure}", err=True)


def register(app: typer.Typer) -> None:
    app.command("plugins")(plugins)
