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


_signals_received: list[int] = []
"""Signals the handler saw: a library may catch ``_Interrupted`` and raise its own error instead
(numba while compiling, for one), and the command must still end as interrupted."""


def _on_signal(signum: int, frame: FrameType | None) -> None:
    signal.signal(signum, signal.SIG_IGN)  # a second signal must not cut the clean-up short
    _signals_received.append(signum)
    raise _Interrupted(signum)


def _interrupted(signum: int | None) -> int:
    """Say the command was interrupted; the exit status of ``signum`` (SIGINT / Ctrl-C when None)."""
    terminated = signum == signal.SIGTERM
    typer.echo("error: interrupted (SIGTERM)" if terminated else "error: interrupted", err=True)
    return 143 if terminated else 130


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


def _report_failure(exc: Exception) -> int:
    """The exit status of a failed command, after its one-line message; unexpected errors propagate."""
    if isinstance(exc, PedsimkitError):
        typer.echo(f"error: {exc}", err=True)
        return 2
    if isinstance(exc, MemoryError):
        typer.echo("error: out of memory (see PEDSIMKIT_MEMORY_BUDGET in docs/robustness.md)", err=True)
        return 2
    if isinstance(exc, BrokenPipeError):  # `pedsimkit plugins | head`: the reader left; say nothing more
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    if isinstance(exc, typer.exceptions.TyperException):  # usage errors (bad option, missing argument)
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        typer.echo(f"error: {message}", err=True)
        return 2
    raise exc


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 success, 2 bad input, 130 Ctrl-C, 143 SIGTERM)."""
    previous = _install_signal_handlers()
    _signals_received.clear()
    try:
        # Outside standalone mode click *returns* the code of a `typer.Exit` instead of raising it.
        returned = app(args=argv, prog_name="pedsimkit", standalone_mode=False)
    except _Interrupted as exc:
        return _interrupted(exc.signum)
    except (typer.Abort, KeyboardInterrupt):
        return _interrupted(None)
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except Exception as exc:
        if _signals_received:  # the interrupt came back wrapped in a library's own error
            return _interrupted(_signals_received[0])
        return _report_failure(exc)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)  # type: ignore[arg-type]  # a handler signal.signal returned, kept as object
    return returned if isinstance(returned, int) else 0


if __name__ == "__main__":
    sys.exit(main())
