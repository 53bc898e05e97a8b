"""Faulty strategy plug-ins from a real (throw-away) distribution, run through the real CLI.

Each fault ends in one line ``error: ...`` naming the plug-in and the distribution it came from,
exit status 2, no traceback; the other plug-ins keep working; the conformance kit catches each
fault before a run does.
"""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

FAULTS = {
    "raises": "raise RuntimeError('model diverged')",
    "nan": "out = np.zeros_like(world.pedestrians.velocity); out[...] = np.nan; return out",
    "shape": "return np.zeros((1, 2))",
    "slow": "import time; time.sleep(0.2); return np.zeros_like(world.pedestrians.velocity)",
}

MODULE = """
import numpy as np
from pedsimkit.core.behavior import Behavior
from pedsimkit.core.hookspecs import hookimpl

def _make(kind, body):
    source = "def compute_velocities(self, world, controlled, ctx):\\n    " + body.replace("; ", "\\n    ")
    namespace = {{}}
    exec(source, {{"np": np}}, namespace)
    attrs = {{"name": "faulty-" + kind, "description": "broken on purpose",
             "compute_velocities": namespace["compute_velocities"]}}
    return type("Faulty_" + kind, (Behavior,), attrs)

CLASSES = [_make(kind, body) for kind, body in {faults!r}.items()]

@hookimpl
def pedsimkit_behaviors():
    return CLASSES
"""


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    site = tmp_path_factory.mktemp("site")
    info = site / "faulty_strategies-0.3.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: faulty-strategies\nVersion: 0.3\n")
    (info / "entry_points.txt").write_text(
        "[pedsimkit]\nfaulty = tmp_faulty_plugin\nbroken-import = tmp_broken_import\n"
    )
    (site / "tmp_faulty_plugin.py").write_text(MODULE.format(faults=FAULTS))
    (site / "tmp_broken_import.py").write_text("import a_module_that_does_not_exist\n")
    return site


def run(site: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": f"{site}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.run(
        [sys.executable, "-m", "pedsimkit.cli.main", *args], capture_output=True, text=True, env=env, timeout=300
    )


def scene(tmp_path: Path, behavior: str) -> Path:
    path = tmp_path / f"{behavior}.yaml"
    path.write_text(
        textwrap.dedent(f"""\
        pedestrians:
          - {{position: [0, 0], goal: [5, 0], behavior: {behavior}}}
          - {{position: [0, 3], goal: [5, 3], behavior: orca}}
        """)
    )
    return path


@pytest.mark.parametrize("fault", ["raises", "nan", "shape"])
def test_fault_is_one_line_naming_plugin_and_distribution(tmp_path, site, fault):
    out = tmp_path / "traj.csv"
    result = run(site, "simulate", str(scene(tmp_path, f"faulty-{fault}")), "--steps", "5", "--out", str(out))
    assert result.returncode == 2
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith(f"error: behavior 'faulty-{fault}' (faulty-strategies 0.3)"), result.stderr
    assert "Traceback" not in result.stderr
    assert not out.exists()  # nothing written as if complete


def test_failed_import_is_named_and_the_rest_still_loads(tmp_path, site):
    result = run(site, "plugins")
    assert result.returncode == 0
    assert "faulty-raises" in result.stdout and "orca" in result.stdout
    assert "broken-import = tmp_broken_import" in result.stderr and "faulty-strategies 0.3" in result.stderr
    ok = run(site, "simulate", str(scene(tmp_path, "orca")), "--steps", "3")
    assert ok.returncode == 0, ok.stderr


def test_conformance_kit_catches_each_fault_first(site, monkeypatch):
    monkeypatch.syspath_prepend(str(site))
    import importlib

    from pedsimkit.testing import ConformanceError, check_behavior

    module = importlib.import_module("tmp_faulty_plugin")
    for cls in module.CLASSES:
        with pytest.raises(ConformanceError, match=cls.name):
            check_behavior(cls, steps=3)
