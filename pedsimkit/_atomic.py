"""Atomic file output: write to a temporary sibling, fsync, rename — never a half-written file.

A CLI command also runs inside :func:`command_outputs`: every output it declares (``--out``,
``--json``, ``--rrd``, an output directory) is checked before any work (parent exists and is
writable, not a directory, not a device), written to a hidden temporary sibling, and moved to its
final name only when the whole command succeeded. A failure or an interrupt (Ctrl-C, SIGTERM)
removes the temporaries; whatever was at the final names before is left as it was.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from pedsimkit._inputs import load_yaml_file
from pedsimkit.errors import ConfigError, PedsimkitError

__all__ = [
    "BAG_MARKER",
    "CommandOutputs",
    "atomic_write",
    "atomic_write_text",
    "check_output_directory",
    "check_output_file",
    "check_replaceable",
    "command_outputs",
    "current_outputs",
    "is_pedsimkit_bag_directory",
    "staged_path",
]

_UMASK = os.umask(0)
os.umask(_UMASK)  # read once at import: setting it later would race with threads creating files

_ACTIVE: contextvars.ContextVar[CommandOutputs | None] = contextvars.ContextVar("pedsimkit_outputs", default=None)


def check_output_file(path: str | Path, option: str = "") -> Path:
    """Refuse an output path that cannot become a regular file; before any work is done.

    Raises:
        ConfigError: the path is a directory or a device/FIFO, its directory is missing or not writable.
    """
    path = Path(path)
    label = f"{option}: {path}" if option else str(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        info = None
    except OSError as exc:
        raise ConfigError(f"{label}: cannot write: {exc.strerror or exc}") from None
    if info is not None and stat.S_ISDIR(info.st_mode):
        raise ConfigError(f"{label}: is a directory, not a file to write")
    if info is not None and not stat.S_ISREG(info.st_mode):
        raise ConfigError(f"{label}: not a regular file (a device, FIFO or socket); pedsimkit replaces only files")
    parent = path.parent
    if not parent.exists():
        where = f"{option}: the directory {parent} of {path}" if option else f"{path}: the directory {parent}"
        raise ConfigError(f"{where} does not exist")
    if not parent.is_dir():
        raise ConfigError(f"{label}: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{label}: cannot write in {parent} (permission denied)")
    return path


def check_output_directory(path: str | Path, option: str = "") -> Path:
    """Refuse an output directory that is a file or cannot be created; before any work is done."""
    path = Path(path)
    label = f"{option}: {path}" if option else str(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{label}: exists and is not a directory")
    existing = path
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if existing.exists() and not existing.is_dir():
        raise ConfigError(f"{label}: {existing} is not a directory")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"{label}: cannot write in {existing} (permission denied)")
    return path


BAG_MARKER = "pedsimkit"
"""Key of rosbag2 ``custom_data`` that pedsimkit's bag writer sets: the only directories it replaces."""


def is_pedsimkit_bag_directory(path: str | Path) -> bool:
    """True for a rosbag2 directory pedsimkit wrote: ``metadata.yaml`` carries pedsimkit's marker in
    ``custom_data`` and the directory holds nothing but that file and the storage files it lists."""
    path = Path(path)
    try:
        meta = load_yaml_file(path / "metadata.yaml", "bag metadata", 1 << 20)
        info = meta["rosbag2_bagfile_information"]
        custom = info.get("custom_data") or {}
        listed = {str(name) for name in info.get("relative_file_paths") or []}
        present = {entry.name for entry in path.iterdir()}
    except (PedsimkitError, OSError, KeyError, TypeError, AttributeError):
        return False
    return isinstance(custom, dict) and BAG_MARKER in custom and present <= listed | {"metadata.yaml"}


def check_replaceable(path: str | Path, option: str = "") -> Path:
    """Refuse to replace anything pedsimkit did not write: only a regular file, or a rosbag2
    directory carrying pedsimkit's marker (:func:`is_pedsimkit_bag_directory`), may be replaced."""
    path = Path(path)
    label = f"{option}: {path}" if option else str(path)
    if path.is_symlink() or not path.exists():
        return path  # a link is replaced itself, never what it points to
    if path.is_dir():
        if is_pedsimkit_bag_directory(path):
            return path
        raise ConfigError(
            f"{label}: is a directory that is not a bag pedsimkit wrote; refusing to replace it "
            "(remove it yourself or choose another output)"
        )
    if not path.is_file():
        raise ConfigError(f"{label}: not a regular file (a device, FIFO or socket); pedsimkit replaces only files")
    return path


def _temporary_sibling(path: Path) -> Path:
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    return Path(name)


def _publish(tmp: Path, path: Path) -> None:
    """fsync ``tmp``, give it the usual permissions (mkstemp makes 0600), rename it onto ``path``."""
    os.chmod(tmp, 0o666 & ~_UMASK)
    with open(tmp, "rb+") as handle:
        os.fsync(handle.fileno())
    os.replace(tmp, path)


class CommandOutputs:
    """The outputs of one command, moved into place together by :meth:`commit` (see the module doc)."""

    def __init__(self) -> None:
        self._files: dict[Path, tuple[Path, str]] = {}  # absolute final path -> (declared path, option)
        self._roots: list[tuple[Path, Path | None]] = []  # (absolute output directory, its first missing ancestor)
        self._staged: dict[Path, Path] = {}  # absolute final path -> temporary sibling

    def file(self, path: str | Path, option: str = "") -> Path:
        """Declare an output file: checked now, written through :func:`atomic_write` or :func:`staged_path`."""
        path = check_output_file(path, option)
        final = path.absolute()
        if final in self._files:
            other = self._files[final][1]
            raise ConfigError(f"{option}: {path} is also the output of {other}; give each output its own file")
        self._files[final] = (path, option)
        return path

    def directory(self, path: str | Path, option: str = "") -> Path:
        """Declare an output directory: every atomic write inside it waits for :meth:`commit`."""
        path = check_output_directory(path, option)
        root = path.absolute()
        missing = None
        for candidate in (root, *root.parents):
            if candidate.exists():
                break
            missing = candidate
        self._roots.append((root, missing))
        return path

    def claims(self, path: str | Path) -> bool:
        """True when ``path`` is a declared output file or lies in a declared output directory."""
        final = Path(path).absolute()
        return final in self._files or any(final.is_relative_to(root) for root, _ in self._roots)

    def stage(self, path: str | Path) -> Path:
        """A fresh temporary sibling for ``path`` that :meth:`commit` will move onto it."""
        path = Path(path)
        check_output_file(path)
        final = path.absolute()
        previous = self._staged.pop(final, None)
        if previous is not None:
            previous.unlink(missing_ok=True)
        tmp = _temporary_sibling(path)
        self._staged[final] = tmp
        return tmp

    def where(self, path: str | Path) -> Path:
        """Where ``path``'s content is now: its staged temporary until :meth:`commit`, else ``path``."""
        return self._staged.get(Path(path).absolute(), Path(path))

    def commit(self) -> None:
        """Move every staged temporary onto its final name."""
        try:
            for final, tmp in list(self._staged.items()):
                if tmp.exists():
                    _publish(tmp, final)
                del self._staged[final]
        except OSError as exc:
            self.discard()
            raise ConfigError(f"cannot move the outputs into place: {exc.strerror or exc}") from None

    def discard(self) -> None:
        """Remove every temporary, and output directories this command created if they are empty."""
        for tmp in self._staged.values():
            tmp.unlink(missing_ok=True)
        self._staged.clear()
        for root, missing in reversed(self._roots):
            if missing is None:
                continue
            for created in (root, *root.parents):  # from the output directory up to what this command made
                with contextlib.suppress(OSError):
                    created.rmdir()  # only when empty: never anything someone else put there
                if created == missing:
                    break


@contextlib.contextmanager
def command_outputs() -> Iterator[CommandOutputs]:
    """Run a command's work with its outputs staged; commit on success, discard on any exception."""
    outputs = CommandOutputs()
    token = _ACTIVE.set(outputs)
    try:
        yield outputs
    except BaseException:
        outputs.discard()
        raise
    finally:
        _ACTIVE.reset(token)
    outputs.commit()


def current_outputs() -> CommandOutputs | None:
    """The outputs of the command running now, or None outside the CLI."""
    return _ACTIVE.get()


def staged_path(path: str | Path) -> Path:
    """Where a writer that fills a file in place (a rerun recording) should write ``path``.

    Inside :func:`command_outputs` this is a temporary sibling moved onto ``path`` on success;
    outside it, ``path`` itself.
    """
    outputs = _ACTIVE.get()
    return outputs.stage(path) if outputs is not None else Path(path)


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
    """Write a file through a temporary sibling and an atomic rename.

    ``write(tmp_path)`` produces the content; if it raises, the temporary file is removed and
    whatever was at ``path`` before is left untouched — never a half-written output. Inside a
    command whose outputs include ``path``, the rename waits until the command succeeded.

    Returns:
        where the content is now: ``path``, or the staged temporary until the command commits.
    """
    path = Path(path)
    check_output_file(path)
    outputs = _ACTIVE.get()
    if outputs is not None and outputs.claims(path):
        tmp = outputs.stage(path)
        try:
            write(tmp)
        except OSError as exc:
            raise ConfigError(f"{path}: cannot write: {exc.strerror or exc}") from None
        return tmp
    tmp = _temporary_sibling(path)
    try:
        write(tmp)
        _publish(tmp, path)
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
