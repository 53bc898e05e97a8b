"""Atomic file output: write to a temporary sibling, fsync, rename — never a half-written file."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from pedsimkit.errors import ConfigError

__all__ = ["atomic_write", "atomic_write_text"]

_UMASK = os.umask(0)
os.umask(_UMASK)  # read once at import: setting it later would race with threads creating files


def atomic_write(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Write a file through a temporary sibling and an atomic rename.

    ``write(tmp_path)`` produces the content; if it raises, the temporary file is removed and
    whatever was at ``path`` before is left untouched — never a half-written output.
    """
    path = Path(path)
    if path.parent and not path.parent.exists():
        raise ConfigError(f"{path}: the directory {path.parent} does not exist")
    if path.is_dir():
        raise ConfigError(f"{path}: is a directory, not a file to write")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the file the usual permissions
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ConfigError(f"{path}: cannot write: {exc.strerror or exc}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Atomically write ``text`` (UTF-8) to ``path``."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))
