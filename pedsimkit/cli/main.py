"""Entry point of the ``pedsimkit`` command.

Every sub-command lives in its own module of this package and registers itself on :data:`app`
through a ``register(app)`` function listed in :data:`COMMAND_MODULES`. User errors
(:class:`~pedsimkit.errors.PedsimkitError`) become one line ``error: ...`` on stderr and exit
status 2, never a traceback.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
from types import FrameType

import typer

from pedsimkit.cli._guard import guard_command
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
    "pedsimkit.cli.realism",
]
"""Modules whose ``register(app)`` adds sub-commands, in help order."""

for _module in COMMAND_MODULES:
    importlib.import_module(_module).register(app)
for _command in app.registered_commands:  # values checked and outputs staged in one place (cli/_guard.py)
    assert _command.callback is not None
    _command.callback = guard_command(_command.name or _command.callback.__name__, _command.callback)


class _Interrupted(BaseException):
    """Ctrl-C or SIGTERM arrived: unwinds through every ``with`` so that staged outputs are removed.

    Not a KeyboardInterrupt: typer would turn that into a silent exit 130.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _on_signal(signum: int, frame: FrameType | None) -> None:
    signal.signal(signum, signal.SIG_IGN)  # a second signal must not cut the clean-up short
    raise _Interrupted(signum)


def _install_signal_handlers() -> dict[int, object]:
    """Handle SIGINT (unless the parent ignored it, as for background jobs) and SIGTERM; returns the old handlers."""
    previous: dict[int, object] = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        try:
            current = signal.getsignal(signum)
            if current is signal.SIG_IGN:
                continue
            previous[signum] = signal.signal(signum, _on_signal)
        except ValueError:  # not the main thread: leave signals to whoever owns it
            break
    return previous


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 success, 2 bad input, 130 Ctrl-C, 143 SIGTERM)."""
    previous = _install_signal_handlers()
    try:
        # Outside standalone mode click *returns* the code of a `typer.Exit` instead of raising it.
        returned = app(args=argv, prog_name="pedsimkit", standalone_mode=False)
    except PedsimkitError as exc:
        typer.echo(f"error: {exc}", err=True)
        return 2
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except (_Interrupted, typer.Abort, KeyboardInterrupt) as exc:
        terminated = isinstance(exc, _Interrupted) and exc.signum == signal.SIGTERM
        typer.echo("error: interrupted (SIGTERM)" if terminated else "error: interrupted", err=True)
        return 143 if terminated else 130
    except MemoryError:
        typer.echo("error: out of memory (see PEDSIMKIT_MEMORY_BUDGET in docs/robustness.md)", err=True)
        return 2
    except BrokenPipeError:  # `pedsimkit plugins | head`: the reader left; say nothing more
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except typer.exceptions.TyperException as exc:  # usage errors (bad option, missing argument)
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        typer.echo(f"error: {message}", err=True)
        return 2
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)  # type: ignore[arg-type]  # a handler signal.signal returned, kept as object
    return returned if isinstance(returned, int) else 0


if __name__ == "__main__":
    sys.exit(main())
