"""Shared fixtures. Real parts only: the installed entry points, real files in tmp_path."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from testsupport.cli import run_cli

# The suite runs as two xdist workers on two cores: one torch thread each. Two each oversubscribe
# the machine, and the small conv nets then train several times slower (docs/training.md).
torch.set_num_threads(1)

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture
def shared_data() -> Path:
    """``../shared/data`` beside the checkout; tests using it skip when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip("../shared/data is not present")
    return SHARED_DATA
