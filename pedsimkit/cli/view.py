"""``pedsimkit view``: open a recording (``.rrd``) in the rerun viewer, native or in a browser."""

from __future__ import annotations

import errno
import os
import socket
import subprocess
import sys
from pathlib import Path
from typing import Annotated

import typer

from pedsimkit.cli.common import fields_as_flags
from pedsimkit.errors import ConfigError

__all__ = ["register"]


def view(
    file: Annotated[Path, typer.Argument(help="a recording (`simulate --rrd`, pedsimkit.viz.Recorder)")],
    web: Annotated[
        bool, typer.Option("--web", help="serve a web viewer on 127.0.0.1, not a window (no display needed)")
    ] = False,
    port: Annotated[int, typer.Option(help="--web: port of the data stream the web page reads (1-65535)")] = 9876,
    web_port: Annotated[int, typer.Option(help="--web: port of the web viewer page (1-65535)")] = 9090,
) -> None:
    """Open FILE in the rerun viewer; with --web, serve it on 127.0.0.1 (forward the ports over SSH)."""
    # rerun loads only for this command
    from pedsimkit.viz.viewer import check_recording, viewer_command, web_url

    check_recording(file)
    if web:
        if port == web_port:
            raise ConfigError(f"--port and --web-port: both are {port}; the viewer needs two ports")
        for option, number in (("--port", port), ("--web-port", web_port)):
            _check_port_free(number, option)
    with fields_as_flags({"port": "--port", "web_port": "--web-port"}):
        command = viewer_command(file, web=web, port=port, web_port=web_port)
    if web:
        typer.echo(f"serving {file} at {web_url(port, web_port)}")
        typer.echo(f"from another machine: ssh -L {web_port}:127.0.0.1:{web_port} -L {port}:127.0.0.1:{port} HOST")
        typer.echo("stop with Ctrl+C")
    sys.stdout.flush()
    sys.stderr.flush()
    if os.name == "posix":
        # Become the viewer: Ctrl+C and SIGTERM reach it directly and no orphan process is left.
        os.execv(command[0], command)
    raise typer.Exit(code=subprocess.call(command))  # pragma: no cover - non-POSIX


def _check_port_free(port: int, option: str) -> None:
    """Refuse a port that something on 127.0.0.1 listens on already (rerun would fail in many lines)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as a server binds: TIME_WAIT is fine
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as exc:
            reason = "already in use" if exc.errno == errno.EADDRINUSE else (exc.strerror or str(exc)).lower()
            message = f"{option}: cannot serve on 127.0.0.1:{port} ({reason}); choose another with {option}"
            raise ConfigError(message) from None


def register(app: typer.Typer) -> None:
    app.command("view")(view)
