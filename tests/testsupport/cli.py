"""The real ``pedsimkit`` command in a subprocess, for every test that drives the CLI."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path


def run_cli(*args: str, cwd: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    """Run ``python -m pedsimkit.cli.main ARGS`` and return its exit status and captured text output."""
    return subprocess.run(
        [sys.executable, "-m", "pedsimkit.cli.main", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
        env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )
