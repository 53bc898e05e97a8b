"""Library errors name fields and ranges; the CLI shows them with its flags (cli.common.fields_as_flags)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pedsimkit.cli.common import fields_as_flags
from pedsimkit.errors import ConfigError
from pedsimkit.io import VirtualRobot, read_trajectories
from pedsimkit.io._bagwriter import bag_format_for
from pedsimkit.io._trajectories import write_trajectory_bag


def test_fields_become_flags_and_other_errors_pass_unchanged() -> None:
    flags = {"rate_hz": "--rate", "bounds": "--bound"}
    with pytest.raises(ConfigError) as info, fields_as_flags(flags):
        raise ConfigError("rate_hz: Input should be greater than or equal to 0 (got -1.0); bounds.tau: 1:0 is empty")
    assert str(info.value) == "--rate: Input should be greater than or equal to 0 (got -1.0); --bound tau: 1:0 is empty"
    original = ConfigError("seed: unrelated field")
    with pytest.raises(ConfigError) as info, fields_as_flags(flags):
        raise original
    assert info.value is original  # nothing to map: the very same error


def test_library_messages_name_fields_not_flags(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=re.escape("format: expected ros1, sqlite3 or mcap, got 'zip'")):
        bag_format_for(tmp_path / "x.bag", "zip")
    obsmat = tmp_path / "obsmat.txt"
    obsmat.write_text("".join(f"{f}.0 1.0 {0.04 * f:.2f} 0.0 0.0 1.0 0.0 0.0\n" for f in range(0, 50, 10)))
    trajectories = read_trajectories(obsmat, None, 2.5)
    with pytest.raises(ConfigError, match=re.escape("speed: must be a positive number of m/s, got 0.0")):
        write_trajectory_bag(trajectories, VirtualRobot((0.0, 0.0), (5.0, 0.0), 0.0, 0.0), tmp_path / "o.bag", None)


def test_the_cli_names_the_flag(cli, tmp_path: Path) -> None:
    obsmat = tmp_path / "obsmat.txt"
    obsmat.write_text("".join(f"{f}.0 1.0 {0.04 * f:.2f} 0.0 0.0 1.0 0.0 0.0\n" for f in range(0, 50, 10)))
    args = ["convert-trajectories", str(obsmat), "--virtual-robot", "0,0,5,0", "--out", str(tmp_path / "o.bag")]
    zipped = cli(*args, "--format", "zip")
    assert zipped.returncode == 2 and zipped.stderr == "error: --format: expected ros1, sqlite3 or mcap, got 'zip'\n"
    assert not (tmp_path / "o.bag").exists()
