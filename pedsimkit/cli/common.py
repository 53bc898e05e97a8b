"""Helpers shared by the CLI commands."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pedsimkit._atomic import atomic_write, atomic_write_text  # re-exported for the commands
from pedsimkit.errors import ConfigError

if TYPE_CHECKING:
    from pedsimkit.viz.run_outputs import RunRecording

__all__ = ["atomic_write", "atomic_write_text", "fields_as_flags", "run_recording"]


@contextlib.contextmanager
def fields_as_flags(flags: Mapping[str, str]) -> Iterator[None]:
    """Show a library error about a field as one about its flag: ``rate_hz: ...`` -> ``--rate: ...``.

    The library's messages start with the field they are about (``field: what is wrong``); the
    command maps the fields it exposes, ``flags[field]``, to its option names. A keyed field
    (``bounds.tau: ...``, one entry of a mapping option) becomes ``--bound tau: ...``.
    """
    try:
        yield
    except ConfigError as exc:
        parts = str(exc).split("; ")  # one part per problem (format_validation_error)
        mapped = []
        for part in parts:
            field, sep, rest = part.partition(": ")
            head, dot, key = field.partition(".")
            if sep and field in flags:
                mapped.append(f"{flags[field]}: {rest}")
            elif sep and dot and head in flags:
                mapped.append(f"{flags[head]} {key}: {rest}")
            else:
                mapped.append(part)
        if mapped == parts:
            raise
        raise ConfigError("; ".join(mapped)) from None


def run_recording(rrd: Path | None, png: Path | None, **options: Any) -> RunRecording | None:
    """The ``--rrd``/``--png`` outputs of a command (:class:`pedsimkit.viz.RunRecording`), None without either."""
    if rrd is None and png is None:
        return None
    from pedsimkit.viz.run_outputs import RunRecording  # rerun loads only when a recording or picture is asked for

    return RunRecording(rrd, png, **options)
