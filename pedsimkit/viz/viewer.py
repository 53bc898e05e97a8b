"""Opening recordings in the rerun viewer that ships with the rerun-sdk wheel.

The native viewer needs a display (on a machine without one it cannot create a render context);
the web viewer works anywhere a browser can reach the machine. pedsimkit serves it on the
loopback interface only, so reach it from another machine through SSH port forwarding
(docs/visualisation.md).
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
import urllib.parse
import warnings
from pathlib import Path

from pedsimkit.errors import ConfigError, DataError

__all__ = ["LOOPBACK", "check_recording", "rerun_binary", "viewer_command", "web_url"]

LOOPBACK = "127.0.0.1"
"""The only address the web viewer binds to."""


def check_recording(path: str | Path) -> list[str]:
    """Check that ``path`` is a readable rerun recording; return its recording ids.

    Raises:
        DataError: the file is missing, not an ``.rrd`` file, truncated or holds no recording.
    """
    # rerun.chunk (the file reader) loads only to check a recording
    from rerun.chunk import RrdReader

    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: no such recording file")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a file without footer (writer killed) is still readable
            stores = RrdReader(str(path)).recordings()
    except (RuntimeError, ValueError, OSError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DataError(f"{path}: not a readable rerun recording ({reason})") from None
    if not stores:
        raise DataError(f"{path}: the file holds no recording (only blueprints?)")
    return [s.recording_id for s in stores]


def rerun_binary() -> str:
    """The rerun viewer executable itself (not the Python launcher that wraps it).

    The wheel ships it inside the ``rerun_cli`` package (``RERUN_CLI_PATH`` overrides, as for
    rerun's own launcher); running it directly lets signals reach the viewer, so stopping
    ``pedsimkit view`` stops the server too. Falls back to ``rerun`` on PATH.

    Raises:
        ConfigError: no viewer is installed.
    """
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return override
    suffix = ".exe" if os.name == "nt" else ""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        package = Path(spec.origin).parent
        for candidate in (package / "Rerun.app" / "Contents" / "MacOS" / "Rerun", package / f"rerun{suffix}"):
            if candidate.is_file():
                return str(candidate)
    found = shutil.which("rerun")
    if found is None:
        raise ConfigError("the rerun viewer is not installed: pip install 'rerun-sdk>=0.41,<0.42'")
    return found


def web_url(port: int, web_port: int) -> str:
    """The address to open in a browser for a viewer served with these ports."""
    stream = urllib.parse.quote(f"rerun+http://{LOOPBACK}:{port}/proxy", safe="")
    return f"http://{LOOPBACK}:{web_port}/?url={stream}"


def viewer_command(path: str | Path, *, web: bool = False, port: int = 9876, web_port: int = 9090) -> list[str]:
    """The command line that opens ``path``: the native viewer, or the web viewer on the loopback interface.

    Raises:
        ConfigError: a port outside 1..65535, equal ports, or the native viewer without a display.
    """
    binary = rerun_binary()
    if not web:
        if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ConfigError("no display here for the native viewer: use --web (and forward the ports over SSH)")
        return [binary, str(path)]
    for name, value in (("port", port), ("web_port", web_port)):
        if not 1 <= value <= 65535:
            raise ConfigError(f"{name}: {value} is not a TCP port (1..65535)")
    if port == web_port:
        raise ConfigError(f"web_port: must differ from port (both {port})")
    return [
        binary,
        "--serve-web",
        "--bind",
        LOOPBACK,
        "--port",
        str(port),
        "--web-viewer-port",
        str(web_port),
        str(path),
    ]
