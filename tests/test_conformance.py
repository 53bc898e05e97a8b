"""The conformance kit: every registered behaviour passes it, and it catches each kind of fault."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from pydantic import BaseModel, ConfigDict

from pedsimkit.behaviors._common import preferred_velocity
from pedsimkit.behaviors.simple import Static
from pedsimkit.core.behavior import Behavior
from pedsimkit.core.plugins import get_registry
from pedsimkit.errors import PluginError
from pedsimkit.testing import (
    CHECKS,
    BehaviorConformance,
    ConformanceError,
    SceneRecipe,
    check_behavior,
    run_checks,
)

EXPECTED = ["constant-velocity", "distracted", "orca", "sfm", "static"]
SMALL = dict(scenes=("random", "circular"), steps=6)
"""Two pure scenes (E = 2, N = 4 each: the random and circular defaults) and few steps."""


@pytest.mark.parametrize("name", sorted(set(EXPECTED) | set(get_registry().names("behavior"))))
def test_registered_behavior_conforms(name: str) -> None:
    registry = get_registry()
    if name not in registry.names("behavior"):
        pytest.skip(f"behavior {name!r} is not registered (yet)")
    report = check_behavior(registry.info("behavior", name).cls)
    assert [r.name for r in report.results] == list(CHECKS)
    assert all(r.passed for r in report.results), report.results


# --- deliberately faulty behaviours -------------------------------------------------------------


class Raises(Behavior):
    name = "raises"
    description = "raises on the third call"

    def __init__(self, params=None) -> None:
        super().__init__(params)
        self.calls = 0

    def compute_velocities(self, world, controlled, ctx):
        self.calls += 1
        if self.calls == 3:
            raise RuntimeError("boom")
        return preferred_velocity(world)


class RaisesAtOnce(Behavior):
    name = "raises-at-once"
    description = "raises on every call"

    def compute_velocities(self, world, controlled, ctx):
        return 1 / 0


class ReturnsNaN(Behavior):
    name = "nan"
    description = "NaN for the first controlled pedestrian"

    def compute_velocities(self, world, controlled, ctx):
        out = preferred_velocity(world)
        e, i = (int(k[0]) for k in np.nonzero(controlled))
        out[e, i] = np.nan
        return out


class NaNOutsideControl(Behavior):
    name = "nan-elsewhere"
    description = "NaN only where it does not drive: allowed"

    def compute_velocities(self, world, controlled, ctx):
        out = preferred_velocity(world)
        out[~controlled] = np.nan
        return out


class WrongShape(Behavior):
    name = "wrong-shape"
    description = "returns speeds instead of velocities"

    def compute_velocities(self, world, controlled, ctx):
        return np.linalg.norm(preferred_velocity(world), axis=-1)


class Float32(Behavior):
    name = "float32"
    description = "returns float32"

    def compute_velocities(self, world, controlled, ctx):
        return preferred_velocity(world).astype(np.float32)


class ReturnsList(Behavior):
    name = "list"
    description = "returns a list"

    def compute_velocities(self, world, controlled, ctx):
        return preferred_velocity(world).tolist()


class TooFast(Behavior):
    name = "too-fast"
    description = "twice the max speed"

    def compute_velocities(self, world, controlled, ctx):
        return 2.0 * preferred_velocity(world, slow_down=False)


class GlobalRandom(Behavior):
    name = "global-random"
    description = "noise from the global numpy generator"

    def compute_velocities(self, world, controlled, ctx):
        noise = np.random.uniform(0.5, 1.0, size=world.pedestrians.max_speed.shape)  # noqa: NPY002
        return preferred_velocity(world) * noise[..., None]


class BatchDependent(Behavior):
    name = "batch-dependent"
    description = "speed depends on the batch size"

    def compute_velocities(self, world, controlled, ctx):
        return preferred_velocity(world) / world.num_envs


class Mutates(Behavior):
    name = "mutates"
    description = "writes into the state it reads"

    def compute_velocities(self, world, controlled, ctx):
        out = preferred_velocity(world)
        world.pedestrians.velocity[controlled] = 0.0
        return out


class ResetDraws(Behavior):
    name = "reset-draws"
    description = "draws a speed factor per pedestrian in reset(): not idempotent"

    def __init__(self, params=None) -> None:
        super().__init__(params)
        self.factor = np.ones((0, 0))

    def reset(self, world, env_mask, ctx):
        e_count, n_count = world.pedestrians.valid.shape
        if self.factor.shape != (e_count, n_count):
            grown = np.ones((e_count, n_count))
            grown[:, : self.factor.shape[1]] = self.factor if self.factor.size else 1.0
            self.factor = grown
        for e in np.nonzero(env_mask)[0]:
            self.factor[e] = ctx.rngs[e].uniform(0.5, 1.0, size=n_count)

    def compute_velocities(self, world, controlled, ctx):
        return preferred_velocity(world) * self.factor[..., None]


class Slow(Behavior):
    name = "slow"
    description = "sleeps 20 ms per call"

    def compute_velocities(self, world, controlled, ctx):
        time.sleep(0.02)
        return preferred_velocity(world)


class SpeedParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    speed: float = 1.0


class WithParams(Behavior):
    name = "with-params"
    description = "takes a speed"
    Params = SpeedParams

    def compute_velocities(self, world, controlled, ctx):
        return preferred_velocity(world) * min(1.0, self.params.speed)


class NotABehavior:
    name = "impostor"


FAULTS = [
    (RaisesAtOnce, "runs: step 0: compute_velocities raised ZeroDivisionError: division by zero"),
    (Raises, "runs: step 2: compute_velocities raised RuntimeError: boom"),
    (
        ReturnsNaN,
        "finite: call 0: non-finite velocity for 1 controlled pedestrian(s), first env 0 pedestrian 0: [nan, nan]",
    ),
    (WrongShape, "output: call 0: returned shape (2, 4) float64, expected (2, 4, 2) float64"),
    (Float32, "output: call 0: returned shape (2, 4, 2) float32, expected (2, 4, 2) float64"),
    (ReturnsList, "output: call 0: returned list, expected a numpy array (2, 4, 2) float64"),
    (
        TooFast,
        "max_speed: call 0: 8 controlled pedestrian(s) faster than their max_speed, worst env 0 "
        "pedestrian 0: 1 m/s > 0.5 m/s",
    ),
    (GlobalRandom, "deterministic: two fresh worlds from seed 0 differ at call 0: controlled pedestrian "),
    (
        BatchDependent,
        "batch_invariant: environment 0 (random) alone differs from the batch at call 0: controlled pedestrian ",
    ),
    # Velocities start at zero, so the first write changes nothing; the second call is caught.
    (Mutates, "read_only: call 1: compute_velocities changed the world state it reads: pedestrians.velocity"),
    (ResetDraws, "reset_idempotent: resetting environment 0 twice differs from resetting it once at call 3:"),
]


@pytest.mark.parametrize(("cls", "expected"), FAULTS, ids=[c.name for c, _ in FAULTS])
def test_kit_catches_fault(cls: type[Behavior], expected: str) -> None:
    with pytest.raises(ConformanceError, match=re.escape(f"  - {expected}")) as info:
        check_behavior(cls, **SMALL)
    assert isinstance(info.value, PluginError) and not isinstance(info.value, AssertionError)
    assert info.value.plugin == cls.name
    assert str(info.value).startswith(f"behavior {cls.name!r} failed ")
    failed = {r.name for r in info.value.failures}
    assert expected.split(":")[0] in failed


def test_error_lists_every_failure_with_counts() -> None:
    report = run_checks(GlobalRandom, **SMALL)
    failed = [r.name for r in report.failures]
    # Global randomness breaks both the determinism and the batch check.
    assert failed == ["deterministic", "batch_invariant", "reset_idempotent"]
    message = str(ConformanceError(report))
    assert message.splitlines()[0] == (
        "behavior 'global-random' failed 3 of 10 conformance checks (7 passed, 0 skipped):"
    )
    assert len(message.splitlines()) == 4


def test_first_call_raising_skips_the_output_checks() -> None:
    report = run_checks(RaisesAtOnce, **SMALL)
    assert [r.name for r in report.failures] == ["runs"]
    skipped = [r.name for r in report.results if r.passed is None]
    assert skipped == [
        "output",
        "finite",
        "max_speed",
        "read_only",
        "deterministic",
        "batch_invariant",
        "reset_idempotent",
        "time_budget",
    ]


def test_only_controlled_entries_matter() -> None:
    # NaN where the strategy does not drive is never read, in pure and in mixed scenes.
    check_behavior(NaNOutsideControl, scenes=("random", SceneRecipe("circular", mixed=True)), steps=6)


def test_time_budget_flags_a_slow_behavior() -> None:
    # The median is machine- and load-dependent (at least the 20 ms sleep): only its form is pinned.
    pattern = r"  - time_budget: median \d+(\.\d+)? ms per call over 3 calls exceeds the budget of 10 ms "
    pattern += re.escape("(E=2, N=4)")
    with pytest.raises(ConformanceError, match=pattern):
        check_behavior(Slow, scenes=("random", "circular"), steps=4, time_budget=0.01)
    report = run_checks(Slow, scenes=("random", "circular"), steps=2, time_budget=None)
    assert report.result("time_budget").passed is None


def test_registration_problems_are_reported() -> None:
    with pytest.raises(ConformanceError, match=re.escape("is not a subclass of pedsimkit Behavior")):
        check_behavior(NotABehavior)  # type: ignore[arg-type]
    with pytest.raises(
        ConformanceError,
        match=re.escape(
            "  - registers: behavior 'with-params' (<local>): speed: Input should be a valid number, "
            "unable to parse string as a number (got 'fast')"
        ),
    ):
        check_behavior(WithParams, {"speed": "fast"}, **SMALL)
    assert check_behavior(WithParams, {"speed": 0.5}, **SMALL).passed


def test_report_lookup_names_the_checks() -> None:
    report = run_checks(Static, **SMALL)
    assert report.passed and report.result("finite").passed
    with pytest.raises(KeyError, match=re.escape("no check named 'nope'; checks: registers, runs")):
        report.result("nope")


# --- the base class and the pytest plug-in ------------------------------------------------------


class TestStaticConforms(BehaviorConformance):
    """The base class used as a third party would: one test per check."""

    behavior = Static
    steps = 6


class _NaNConformance(BehaviorConformance):
    behavior = ReturnsNaN
    scenes = ("random", "circular")
    steps = 6


def test_base_class_reports_one_check_per_test() -> None:
    suite = _NaNConformance()
    suite.test_registers()
    suite.test_runs()
    with pytest.raises(ConformanceError, match=re.escape("failed 1 of 10 conformance checks")) as info:
        suite.test_finite()
    assert [r.name for r in info.value.failures] == ["finite"]
    with pytest.raises(pytest.skip.Exception, match="did not run cleanly"):
        suite.test_deterministic()
    tests = sorted(n for n in dir(BehaviorConformance) if n.startswith("test_"))
    assert tests == sorted(f"test_{c}" for c in CHECKS)


def test_base_class_without_behavior() -> None:
    class Empty(BehaviorConformance):
        pass

    with pytest.raises(TypeError, match=re.escape("Empty must set `behavior = YourBehaviorClass`")):
        Empty().test_runs()


def test_pytest_plugin_fixture(tmp_path: Path) -> None:
    test_file = tmp_path / "test_third_party.py"
    test_file.write_text(
        textwrap.dedent("""
        import numpy as np
        from pedsimkit.behaviors.simple import ConstantVelocity
        from pedsimkit.core.behavior import Behavior

        class Broken(Behavior):
            name = "broken"
            def compute_velocities(self, world, controlled, ctx):
                return np.full(world.pedestrians.velocity.shape, np.inf)

        def test_good(behavior_conformance):
            report = behavior_conformance(ConstantVelocity)
            assert report.passed

        def test_broken(behavior_conformance):
            behavior_conformance(Broken)
    """)
    )
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-p",
            "pedsimkit.testing.pytest_plugin",
            "-q",
            "--conformance-steps",
            "5",
            "-p",
            "no:cacheprovider",
            str(test_file),
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
        env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )
    out = result.stdout
    assert "1 failed, 1 passed" in out, out + result.stderr
    assert "behavior 'broken' failed 1 of 10 conformance checks" in out
    assert "finite: call 0: non-finite velocity" in out
    assert "Traceback" not in out
