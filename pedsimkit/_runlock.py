"""One writer per run directory: an advisory ``flock`` on ``<run dir>/.pedsimkit.lock``.

A second ``pedsimkit train`` on the same run directory is refused with one line naming the holder
(pid, host, command, start time) instead of interleaving its checkpoints and metrics rows with the
first. The lock dies with its process (the kernel drops a ``flock`` when the file is closed), so a
run killed with SIGKILL can be resumed at once; the file itself stays as a note of the last holder.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import socket
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from pedsimkit.errors import ConfigError

__all__ = ["LOCK_NAME", "run_directory_lock", "run_directory_locked"]

LOCK_NAME = ".pedsimkit.lock"

F = TypeVar("F", bound=Callable[..., Any])

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no locking
    fcntl = None  # type: ignore[assignment]  # not POSIX: the module is absent and locking is skipped


def _holder(handle: int) -> str:
    """What the lock file says about its holder, for the refusal message."""
    try:
        os.lseek(handle, 0, os.SEEK_SET)
        info = json.loads(os.read(handle, 4096).decode("utf-8"))
        return (
            f"pid {int(info['pid'])} on {info['host']} ({info['command']}, since {info['started']})"
            if isinstance(info, dict)
            else "another process"
        )
    except (OSError, ValueError, KeyError, TypeError):
        return "another process"


@contextlib.contextmanager
def run_directory_lock(run_dir: str | Path) -> Iterator[Path]:
    """Hold the run directory for the duration of the ``with`` block (creating the directory).

    Raises:
        ConfigError: another process holds it (the message names it), or it cannot be created.
    """
    run_dir = Path(run_dir)
    created = not run_dir.exists()
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        handle = os.open(run_dir / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise ConfigError(f"{run_dir}: cannot use as a run directory: {exc.strerror or exc}") from None
    try:
        if fcntl is not None:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise ConfigError(
                    f"{run_dir}: in use by {_holder(handle)}; wait for it to finish or pass another --run-dir"
                ) from None
        note = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "command": " ".join(Path(sys.argv[0]).name.split() + sys.argv[1:])[:200] or "python",
            "started": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
        }
        os.ftruncate(handle, 0)
        os.pwrite(handle, (json.dumps(note) + "\n").encode("utf-8"), 0)
        yield run_dir
    finally:
        if created:
            # Nothing else was written (the run failed its checks): leave no empty directory behind.
            with contextlib.suppress(OSError):
                if {p.name for p in run_dir.iterdir()} == {LOCK_NAME}:
                    (run_dir / LOCK_NAME).unlink()
                    run_dir.rmdir()
        os.close(handle)  # releases the lock


def run_directory_locked(is_writer: Callable[[], bool] = lambda: True) -> Callable[[F], F]:
    """Decorate ``f(config, run_dir, ...)`` to hold ``run_dir`` while it runs, in the process
    where ``is_writer()`` is true (under torchrun: rank 0, the only one that writes)."""

    def decorate(function: F) -> F:
        @functools.wraps(function)
        def locked(config: Any, run_dir: str | Path, *args: Any, **kwargs: Any) -> Any:
            if not is_writer():
                return function(config, run_dir, *args, **kwargs)
            with run_directory_lock(run_dir):
                return function(config, run_dir, *args, **kwargs)

        return locked  # type: ignore[return-value]  # functools.wraps keeps the signature; mypy cannot see it is F

    return decorate
