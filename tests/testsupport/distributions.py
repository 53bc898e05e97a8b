"""Throw-away installed distributions with ``pedsimkit`` entry points, for registry and kit tests.

A distribution is a ``*.dist-info`` folder (METADATA + entry_points.txt) beside its modules in a
folder on ``sys.path``: importlib.metadata discovers it exactly as it discovers an installed wheel.
No mocks. A test module wraps :func:`site_folder` in a fixture for the folder::

    @pytest.fixture
    def site(tmp_path, monkeypatch):
        yield from site_folder(tmp_path, monkeypatch)
"""

from __future__ import annotations

import importlib
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest

__all__ = ["make_distribution", "site_folder"]


def make_distribution(
    site: Path, name: str, version: str, entry_points: dict[str, str], modules: dict[str, str]
) -> None:
    """Write a minimal installed distribution (dist-info + modules, names starting ``tmp_``) into ``site``."""
    site.mkdir(exist_ok=True)
    info = site / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    lines = "\n".join(f"{k} = {v}" for k, v in entry_points.items())
    (info / "entry_points.txt").write_text(f"[pedsimkit]\n{lines}\n")
    for module, source in modules.items():
        (site / f"{module}.py").write_text(textwrap.dedent(source))
    importlib.invalidate_caches()


def site_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """A fresh folder on sys.path; the ``tmp_*`` modules imported from it are forgotten afterwards."""
    folder = tmp_path / "site"
    folder.mkdir()
    monkeypatch.syspath_prepend(str(folder))
    before = set(sys.modules)
    yield folder
    for name in set(sys.modules) - before:
        if name.startswith("tmp_"):
            del sys.modules[name]
    importlib.invalidate_caches()
