"""Bounds on the values a user can type, shared by the CLI and the config loaders.

One place says what a seed, a time step, a count or a device may be, so that ``simulate --seed -1``,
``dt: .inf`` and ``--steps 10000000000000`` fail the same way: one line naming the option or field,
what it must be and what arrived, before anything is allocated or written.

Counts that size arrays (steps, episodes, environments, rollout lengths, map sizes) are checked
against a memory budget with the estimate in the message: by default half the machine's memory
and at most 8 GiB; ``PEDSIMKIT_MEMORY_BUDGET`` (bytes, or with a unit: ``16GiB``, ``500MB``)
sets another.
"""

from __future__ import annotations

import math
import os
import re
from typing import Any

from pedsimkit._inputs import format_bytes
from pedsimkit.errors import ConfigError, PedsimkitError

__all__ = [
    "MAX_SEED",
    "check_device",
    "check_finite",
    "check_memory",
    "check_path_component",
    "check_seed",
    "memory_budget",
]

MAX_SEED = 2**32 - 1
"""Seeds are unsigned 32-bit integers (numpy, torch and the plug-ins all take them as such)."""

_DEFAULT_BUDGET_CAP = 8 << 30
_UNITS = {"": 1, "b": 1, "k": 1e3, "kb": 1e3, "kib": 1024, "m": 1e6, "mb": 1e6, "mib": 1 << 20}
_UNITS |= {"g": 1e9, "gb": 1e9, "gib": 1 << 30, "t": 1e12, "tb": 1e12, "tib": 1 << 40}


def memory_budget() -> int:
    """Bytes one command may plan to allocate (``PEDSIMKIT_MEMORY_BUDGET`` or min(8 GiB, RAM / 2))."""
    text = os.environ.get("PEDSIMKIT_MEMORY_BUDGET", "").strip()
    if text:
        match = re.fullmatch(r"([0-9]*\.?[0-9]+)\s*([a-zA-Z]*)", text)
        unit = _UNITS.get(match.group(2).lower()) if match else None
        if match is None or unit is None:
            raise ConfigError(f"PEDSIMKIT_MEMORY_BUDGET: expected bytes such as 8GiB or 500MB, got {text!r}")
        return int(float(match.group(1)) * unit)
    try:
        physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not POSIX: the cap alone
        physical = 2 * _DEFAULT_BUDGET_CAP
    return int(min(_DEFAULT_BUDGET_CAP, physical // 2))


def check_memory(what: str, estimate_bytes: float, detail: str = "", error: type[PedsimkitError] = ConfigError) -> None:
    """Refuse a plan that needs more than :func:`memory_budget` (before allocating anything).

    ``what`` names the option or field that sizes the allocation, ``detail`` how it was estimated.
    """
    budget = memory_budget()
    if not math.isfinite(estimate_bytes) or estimate_bytes > budget:
        shown = format_bytes(estimate_bytes) if math.isfinite(estimate_bytes) else "unbounded memory"
        how = f" ({detail})" if detail else ""
        raise error(
            f"{what}: needs about {shown}{how}, over the memory budget of {format_bytes(budget)} "
            "(set PEDSIMKIT_MEMORY_BUDGET to allow more)"
        )


def check_seed(value: Any, what: str = "--seed", error: type[PedsimkitError] = ConfigError) -> int:
    """A seed: an integer in [0, 2**32 - 1] (a negative seed is refused, not wrapped)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise error(f"{what}: a seed is an integer in [0, {MAX_SEED}], got {value!r}")
    if not 0 <= value <= MAX_SEED:
        raise error(f"{what}: a seed is an integer in [0, {MAX_SEED}], got {value}")
    return value


def check_finite(
    value: float,
    what: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    error: type[PedsimkitError] = ConfigError,
) -> float:
    """A finite float, optionally within [low, high] (``low_open``: strictly above ``low``)."""
    if not math.isfinite(value):
        raise error(f"{what}: must be a finite number, got {value}")
    if low is not None and (value <= low if low_open else value < low):
        raise error(f"{what}: must be {'>' if low_open else '>='} {low:g}, got {value:g}")
    if high is not None and value > high:
        raise error(f"{what}: must be <= {high:g}, got {value:g}")
    return value


def check_path_component(name: str, what: str, error: type[PedsimkitError] = ConfigError) -> str:
    """A name used as one directory or file name: no separators, not ``.``/``..``, not hidden, printable."""
    bad = (
        not name
        or name in (".", "..")
        or name.startswith(".")
        or "/" in name
        or "\\" in name
        or "\x00" in name
        or not name.isprintable()
        or len(name.encode("utf-8", "surrogatepass")) > 255
    )
    if bad:
        raise error(
            f"{what}: must be a single file name (letters, digits, '-', '_'; no '/', no leading '.'), got {name!r}"
        )
    return name


def check_device(device: str, what: str = "--device") -> str:
    """``cpu``, ``cuda`` or ``cuda:<k>`` that torch can use here; anything else is refused with what exists."""
    match = re.fullmatch(r"(cpu|cuda|mps)(?::(\d+))?", device)
    if match is None or (match.group(1) == "cpu" and match.group(2) is not None):
        raise ConfigError(f"{what}: expected cpu, cuda or cuda:<index>, got {device!r}")
    kind, index = match.group(1), match.group(2)
    if kind == "cpu":
        return device
    # torch is large and only a device check needs it
    import torch

    if kind == "mps":
        backend = getattr(torch.backends, "mps", None)
        if backend is None or not backend.is_available():
            raise ConfigError(f"{what}: {device!r} requested but torch reports no MPS device")
        return device
    if not torch.cuda.is_available():
        raise ConfigError(f"{what}: {device!r} requested but torch reports no CUDA device (use cpu)")
    count = torch.cuda.device_count()
    if index is not None and int(index) >= count:
        raise ConfigError(f"{what}: {device!r} requested but torch reports {count} CUDA device(s): cuda:0..{count - 1}")
    return device
