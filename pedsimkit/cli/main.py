"""Entry point of the ``pedsimkit`` command.

Every sub-command lives in its own module of this package and registers itself on :data:`app`
through a ``register(app)`` function listed in :data:`COMMAND_MODULES`. User errors
(:class:`~pedsimkit.errors.PedsimkitError`) become one line ``error: ...`` on stderr and exit
status 2, never a traceback.
"""

from __future__ import annotations

import importlib
import sys

import typer

from pedsimkit.errors import PedsimkitError

__all__ = ["COMMAND_MODULES", "app", "main"]

app = typer.Typer(
    name="pedsimkit",
    help="Crowd-aware robot navigation with pedestrian behaviour plug-ins.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

COMMAND_MODULES = [
    "pedsimkit.cli.plugins_cmd",
    "pedsimkit.cli.simulate",
    "pedsimkit.cli.bags",
    "pedsimkit.cli.train",
    "pedsimkit.cli.evaluate",
    "pedsimkit.cli.validate",
    "pedsimkit.cli.reproduce",
    "pedsimkit.cli.view",
]
"""Modules whose ``register(app)`` adds sub-commands, in help order."""

for _module in COMMAND_MODULES:
    importlib.import_module(_module).register(app)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 success, 2 bad input)."""
    try:
        # Outside standalone mode click *returns* the code of a `typer.Exit` instead of raising it.
        returned = app(args=argv, prog_name="pedsimkit", standalone_mode=False)
    except PedsimkitError as exc:
        typer.echo(f"error: {exc}", err=True)
        return 2
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except typer.Abort:
        typer.echo("error: aborted", err=True)
        return 130
    except KeyboardInterrupt:
        typer.echo("error: interrupted", err=True)
        return 130
    except typer.exceptions.TyperException as exc:  # usage errors (bad option, missing argument)
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        typer.echo(f"error: {message}", err=True)
        return 2
    return returned if isinstance(returned, int) else 0


if __name__ == "__main__":
    sys.exit(main())
