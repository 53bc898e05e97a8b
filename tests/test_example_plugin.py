"""The example third-party plug-in (plugins/pedsimkit-distracted), installed with pip like any other.

These tests use the real installation: importlib.metadata, the real registry, the real CLI.
"""

from __future__ import annotations

import importlib.metadata
import os
import re
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

from pedsimkit.core import World, WorldConfig, load_scenario_file, make_scene
from pedsimkit.core.plugins import load_registry

REPO = Path(__file__).resolve().parents[1]
PLUGIN = REPO / "plugins" / "pedsimkit-distracted"


@pytest.fixture(scope="module")
def distribution() -> importlib.metadata.Distribution:
    try:
        return importlib.metadata.distribution("pedsimkit-distracted")
    except importlib.metadata.PackageNotFoundError:
        pytest.fail(
            "pedsimkit-distracted is not installed: run `make setup` (pip install -e plugins/pedsimkit-distracted)"
        )


def test_entry_point_is_discovered_by_the_registry(distribution: importlib.metadata.Distribution) -> None:
    eps = [ep for ep in distribution.entry_points if ep.group == "pedsimkit"]
    assert [(ep.name, ep.value) for ep in eps] == [("distracted", "pedsimkit_distracted.plugin")]
    registry = load_registry()
    info = registry.info("behavior", "distracted")
    assert (info.distribution, info.version) == ("pedsimkit-distracted", distribution.version)
    assert info.entry_point == "distracted = pedsimkit_distracted.plugin"
    assert info.cls.__module__ == "pedsimkit_distracted.behavior"
    assert not [f for f in registry.failures if "distracted" in f.entry_point]
    # Blocking its entry point removes it, like `pytest -p no:NAME`.
    assert "distracted" not in load_registry(blocked=["distracted"]).names("behavior")


def test_cli_lists_it_with_distribution_and_version(distribution: importlib.metadata.Distribution) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "pedsimkit.cli.main", "plugins", "--kind", "behavior"],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )
    assert result.returncode == 0, result.stderr
    rows = {line.split()[0]: line.split() for line in result.stdout.splitlines()[1:]}
    assert rows["distracted"][1:4] == ["behavior", "pedsimkit-distracted", distribution.version]
    assert "looks at their phone" in " ".join(rows["distracted"])


def test_world_with_distracted_pedestrians_runs() -> None:
    rngs = [np.random.default_rng(i) for i in range(3)]
    scenes = [make_scene("random", rng, {"sfm": 0.5, "distracted": 0.5}, {"pedestrians": 6}) for rng in rngs]
    world = World(scenes, seed=1, behavior_params={"distracted": {"speed_factor": 0.6}})
    assert "distracted" in world.behaviors
    start = world.state.pedestrians.position.copy()
    for _ in range(40):
        world.step()
    moved = np.linalg.norm(world.state.pedestrians.position - start, axis=-1)
    mask = world.state.strategy_mask("distracted")
    assert mask.any() and np.all(moved[mask] > 0.1)
    assert np.all(np.linalg.norm(world.state.pedestrians.velocity, axis=-1)[mask] <= 0.6 * 0.5 + 1e-12)


def test_scenario_file_uses_it(tmp_path: Path) -> None:
    path = tmp_path / "phone.yaml"
    path.write_text(
        textwrap.dedent("""
        bounds: [0.0, 0.0, 10.0, 6.0]
        pedestrians:
          - {position: [1.0, 3.0], goal: [9.0, 3.0], behavior: distracted}
          - {position: [9.0, 3.2], goal: [1.0, 3.0], behavior: sfm}
        robots:
          - {position: [5.0, 1.0], goal: [5.0, 5.0], heading: 1.5708}
        behaviors:
          distracted: {speed_factor: 0.8, base: orca}
    """)
    )
    scene, dt = load_scenario_file(path)
    world = World([scene], config=WorldConfig(dt=dt), seed=0)
    assert world.behaviors["distracted"].params.base == "orca"
    for _ in range(60):
        world.step()
    assert world.state.pedestrians.position[0, 0, 0] > 3.0


def test_the_plugins_own_tests_pass() -> None:
    # The plug-in's suite (conformance kit included) lives outside tests/; run it like its author would.
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(PLUGIN / "tests")],
        capture_output=True,
        text=True,
        cwd=PLUGIN,
        timeout=600,
        env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-2000:]
    assert " passed" in result.stdout and "failed" not in result.stdout


# --- docs/plugins.md is executed: its Python blocks in order, its TOML, YAML and console blocks compared --


def _blocks(language: str) -> list[str]:
    text = (REPO / "docs" / "plugins.md").read_text(encoding="utf-8")
    return re.findall(rf"^```{language}\n(.*?)^```", text, flags=re.S | re.M)


def test_tutorial_python_blocks_run(capsys: pytest.CaptureFixture[str]) -> None:
    namespace: dict[str, object] = {"__name__": "plugins_tutorial"}
    blocks = _blocks("python")
    assert len(blocks) >= 6
    for block in blocks:
        exec(compile(block, "docs/plugins.md", "exec"), namespace)
    printed = capsys.readouterr().out.splitlines()
    assert printed[0] == "True None"  # goal_arrival passed; the opt-in time budget was not asked for
    assert printed[1].startswith("behavior 'jittery' failed 3 of 12 conformance checks")
    assert printed[2] == "pedsimkit-distracted 0.1.0 distracted = pedsimkit_distracted.plugin"
    assert printed[3] == "(4, 6)"


def test_tutorial_toml_matches_the_example_package() -> None:
    (block,) = _blocks("toml")
    shown = tomllib.loads(block)
    real = tomllib.loads((PLUGIN / "pyproject.toml").read_text(encoding="utf-8"))
    for key in ("name", "version", "dependencies"):
        assert shown["project"][key] == real["project"][key]
    assert shown["project"]["entry-points"] == real["project"]["entry-points"]


def test_tutorial_scenario_file_runs(tmp_path: Path) -> None:
    (block,) = _blocks("yaml")
    path = tmp_path / "tutorial.yaml"
    path.write_text(block)
    scene, dt = load_scenario_file(path)
    world = World([scene], config=WorldConfig(dt=dt), seed=0)
    assert world.behaviors["distracted"].params.mean_distracted_time == 5.0
    for _ in range(10):
        world.step()


def test_tutorial_console_output_is_current() -> None:
    (block,) = _blocks("console")
    command, *shown = block.strip().splitlines()
    assert command == "$ pedsimkit plugins --kind behavior"
    result = subprocess.run(
        [sys.executable, "-m", "pedsimkit.cli.main", "plugins", "--kind", "behavior"],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )
    actual = {line.split()[0]: line.split() for line in result.stdout.splitlines()}
    for line in shown:
        assert line.split() == actual[line.split()[0]], line
