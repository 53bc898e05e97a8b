"""The conformance kit: every registered behaviour passes it, and it catches each kind of fault."""

from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from pydantic import BaseModel, ConfigDict
from testsupport.distributions import make_distribution, site_folder

from pedsimkit.behaviors.simple import Static
from pedsimkit.core.behavior import Behavior
from pedsimkit.core.geometry import preferred_velocity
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
SMALL = dict(scenes=("random", "circular"), steps=6, installed=False)
"""Two pure scenes (E = 2, N = 4 each: the random and circular defaults) and few steps; the test
doubles below are not installed, so ``registers`` does not ask for their entry points."""

STANDING = {"static", "keep-velocity"}
"""Built-ins that do not walk to goals: ``goal_arrival`` checks their outputs only."""


@pytest.mark.parametrize("name", sorted(set(EXPECTED) | set(get_registry().names("behavior"))))
def test_registered_behavior_conforms(name: str) -> None:
    registry = get_registry()
    if name not in registry.names("behavior"):
        pytest.skip(f"behavior {name!r} is not registered (yet)")
    report = check_behavior(registry.info("behavior", name).cls, goal_arrival=name not in STANDING)
    assert [r.name for r in report.results] == list(CHECKS)
    # Every check passed, but the opt-in wall-clock budget (a timing assertion on a shared machine).
    assert all(r.passed for r in report.results if r.name != "time_budget"), report.results
    assert report.result("time_budget").passed is None
    assert report.result("registers").message.startswith("entry point ")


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
        "behavior 'global-random' failed 3 of 12 conformance checks (8 passed, 1 skipped):"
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
        "goal_arrival",
        "time_budget",
    ]


def test_only_controlled_entries_matter() -> None:
    # NaN where the strategy does not drive is never read, in pure and in mixed scenes.
    check_behavior(NaNOutsideControl, scenes=("random", SceneRecipe("circular", mixed=True)), steps=6, installed=False)


def test_time_budget_flags_a_slow_behavior() -> None:
    # The median is machine- and load-dependent (at least the 20 ms sleep): only its form is pinned.
    pattern = r"  - time_budget: median \d+(\.\d+)? ms per call over 3 calls exceeds the budget of 10 ms "
    pattern += re.escape("(E=2, N=4)")
    with pytest.raises(ConformanceError, match=pattern):
        check_behavior(Slow, scenes=("random", "circular"), steps=4, time_budget=0.01, installed=False)
    report = run_checks(Slow, scenes=("random", "circular"), steps=2, installed=False, goal_arrival=False)
    # Opt-in: without a budget the check is skipped (never a timing assertion by default).
    assert report.result("time_budget").passed is None
    assert report.result("time_budget").message == "not checked: opt-in (time_budget=SECONDS)"


def test_registration_problems_are_reported() -> None:
    with pytest.raises(ConformanceError, match=re.escape("is not a subclass of pedsimkit Behavior")):
        check_behavior(NotABehavior, installed=False)  # type: ignore[arg-type]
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
    report = run_checks(Static, **SMALL, goal_arrival=False)
    assert report.passed and report.result("finite").passed
    with pytest.raises(KeyError, match=re.escape("no check named 'nope'; checks: registers, strict_params, runs")):
        report.result("nope")


# --- goals, strict parameters, the installed environment -------------------------------------------


class NaNNearGoal(Behavior):
    name = "nan-near-goal"
    description = "walks to its goal, NaN once within 0.1 m of it (a division by distance - 0.1 m gone wrong)"

    def compute_velocities(self, world, controlled, ctx):
        p = world.pedestrians
        to_goal = p.goal - p.position
        dist = np.linalg.norm(to_goal, axis=-1)
        speed = np.minimum(p.max_speed, dist / ctx.dt) * np.where(dist > 0.1, 1.0, np.nan)
        return to_goal * (speed / np.maximum(dist, 1e-12))[..., None]


class Dawdler(Behavior):
    name = "dawdler"
    description = "walks to its goal at a tenth of its max speed"

    def compute_velocities(self, world, controlled, ctx):
        return 0.1 * preferred_velocity(world)


class LaxParams(BaseModel):  # no extra="forbid": unknown keys are dropped without a word
    speed: float = 1.0


class WithLaxParams(Behavior):
    name = "lax-params"
    description = "a Params model that ignores unknown keys"
    Params = LaxParams

    def compute_velocities(self, world, controlled, ctx):
        return preferred_velocity(world)


class ClaimsSfm(Behavior):
    name = "sfm"
    description = "a second class under an installed name"

    def compute_velocities(self, world, controlled, ctx):
        return preferred_velocity(world)


def test_a_strategy_failing_only_at_its_goal_is_caught() -> None:
    # The contract runs never bring a pedestrian near its goal (>= 3 m at 0.5 m/s, 6 steps); the
    # goal run, long enough to reach the goals and stand there, does.
    report = run_checks(NaNNearGoal, **SMALL)
    assert [r.name for r in report.failures] == ["goal_arrival"]
    message = report.result("goal_arrival").message
    assert message.startswith("walking 2.5 m to goals and standing there (on_goal=stop, 170 steps): finite: call "), (
        message
    )
    assert "non-finite velocity for " in message and "[nan, nan]" in message


def test_goal_arrival_is_required_unless_opted_out() -> None:
    report = run_checks(Dawdler, **SMALL)
    assert [r.name for r in report.failures] == ["goal_arrival"]
    assert re.fullmatch(
        r"walking 2\.5 m to goals and standing there \(on_goal=stop, 170 steps\): 4 of 4 pedestrians never came "
        r"within 0\.3 m of their goals; pedestrian \d came no closer than 1\.\d+ m \(goal_arrival=False for a "
        r"strategy that does not walk to goals\)",
        report.result("goal_arrival").message,
    ), report.result("goal_arrival").message
    relaxed = run_checks(Dawdler, **SMALL, goal_arrival=False).result("goal_arrival")
    assert relaxed.passed is True
    assert relaxed.message == (
        "arrival not required (goal_arrival=False); 170 steps, outputs finite and within max_speed"
    )


def test_params_must_forbid_unknown_keys() -> None:
    report = run_checks(WithLaxParams, **SMALL)
    assert [r.name for r in report.failures] == ["strict_params"]
    assert report.result("strict_params").message == (
        "WithLaxParams.Params (LaxParams) accepts the unknown key 'conformance_unknown_key', so a misspelt "
        "parameter would be ignored without a word; derive it from pedsimkit.core.params.PluginParams or set "
        'model_config = ConfigDict(extra="forbid")'
    )
    assert run_checks(WithParams, {"speed": 0.5}, **SMALL).result("strict_params").passed


def test_registers_demands_an_installed_entry_point() -> None:
    report = run_checks(WithParams, {"speed": 0.5}, **{**SMALL, "installed": True})
    assert [r.name for r in report.failures] == ["registers"]
    assert report.result("registers").message.startswith(
        "no installed entry point provides behavior 'with-params': declare it in your pyproject.toml under "
        "[project.entry-points.pedsimkit] and install the distribution (pip install -e .)"
    )
    assert report.result("runs").passed  # the behaviour's own checks still ran
    assert run_checks(WithParams, {"speed": 0.5}, **SMALL).result("registers").message == (
        "no installed entry point checked (installed=False)"
    )


def test_registers_refuses_a_name_an_installed_plugin_holds() -> None:
    report = run_checks(ClaimsSfm, **SMALL)  # even when it is not meant to be installed
    assert [r.name for r in report.failures] == ["registers"]
    assert re.fullmatch(
        r"the name 'sfm' is taken: the installed entry point 'sfm = pedsimkit\.behaviors\.sfm' from pedsimkit "
        r"\S+ registers pedsimkit\.behaviors\.sfm\.\w+, not the tested \S*test_conformance\.ClaimsSfm; "
        r"rename one of them",
        report.result("registers").message,
    ), report.result("registers").message


WALKER_MODULE = """
    from pedsimkit.core.behavior import Behavior
    from pedsimkit.core.geometry import preferred_velocity

    class TmpWalker(Behavior):
        name = "tmp-walker"
        description = "walks to its goal (from a throw-away distribution)"
        def compute_velocities(self, world, controlled, ctx):
            return preferred_velocity(world)

    def pedsimkit_behaviors():
        return [TmpWalker]
"""


@pytest.fixture
def site(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    yield from site_folder(tmp_path, monkeypatch)


def test_registers_checks_the_installed_environment(site: Path) -> None:
    make_distribution(site, "pedsimkit-walker", "1.0", {"walker": "tmp_walker_mod"}, {"tmp_walker_mod": WALKER_MODULE})
    walker = importlib.import_module("tmp_walker_mod").TmpWalker
    fine = run_checks(walker, scenes=("random", "circular"), steps=6)
    assert fine.passed, fine.failures
    assert fine.result("registers").message == "entry point 'walker = tmp_walker_mod' from pedsimkit-walker 1.0"
    # A second installed distribution claiming the name: the plug-in cannot be used, whichever class.
    copy = WALKER_MODULE.replace("TmpWalker", "TmpWalkerCopy")
    make_distribution(site, "pedsimkit-walker-copy", "2.0", {"walker-copy": "tmp_copy_mod"}, {"tmp_copy_mod": copy})
    clash = run_checks(walker, scenes=("random", "circular"), steps=6).result("registers")
    assert clash.passed is False
    assert clash.message == (
        "the installed plug-ins do not load: two plug-ins claim the behavior name 'tmp-walker': "
        "'walker = tmp_walker_mod' from pedsimkit-walker 1.0 and 'walker-copy = tmp_copy_mod' from "
        "pedsimkit-walker-copy 2.0; uninstall one of them"
    )


# --- the base class and the pytest plug-in ------------------------------------------------------


class TestStaticConforms(BehaviorConformance):
    """The base class used as a third party would: one test per check."""

    behavior = Static
    steps = 6
    goal_arrival = False  # it stands still


class _NaNConformance(BehaviorConformance):
    behavior = ReturnsNaN
    scenes = ("random", "circular")
    steps = 6
    installed = False


def test_base_class_reports_one_check_per_test() -> None:
    suite = _NaNConformance()
    suite.test_registers()
    suite.test_runs()
    with pytest.raises(ConformanceError, match=re.escape("failed 1 of 12 conformance checks")) as info:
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
            behavior_conformance(Broken, installed=False)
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
    assert "behavior 'broken' failed 1 of 12 conformance checks" in out
    assert "finite: call 0: non-finite velocity" in out
    assert "Traceback" not in out
