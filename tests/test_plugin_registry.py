"""The plug-in registry with real entry points and in-process plug-ins.

Throw-away distributions (``testsupport.distributions``) are ``*.dist-info`` folders beside their
modules on ``sys.path``: importlib.metadata discovers them exactly as it discovers an installed
wheel. No mocks.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Iterator
from importlib.metadata import version
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from pydantic import BaseModel
from testsupport.distributions import make_distribution, site_folder

from pedsimkit.behaviors.simple import ConstantVelocity
from pedsimkit.core import plugins, scenario_file
from pedsimkit.core.behavior import Behavior
from pedsimkit.core.behavior_choice import parse_behavior_option
from pedsimkit.core.hookspecs import hookimpl
from pedsimkit.core.plugins import load_registry
from pedsimkit.core.scenarios import make_scene
from pedsimkit.core.world import World
from pedsimkit.envs.config import EnvConfig, EnvGroup
from pedsimkit.errors import ConfigError, PluginError, ScenarioError

BUILT_INS = {"constant-velocity", "orca", "sfm", "static"}

PEDSIMKIT = f"pedsimkit {version('pedsimkit')}"  # the installed distribution the registry credits


@pytest.fixture
def site(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    yield from site_folder(tmp_path, monkeypatch)


GOOD_MODULE = """
    import numpy as np
    from pedsimkit.core.behavior import Behavior
    from pedsimkit.core.hookspecs import hookimpl

    class TmpGood(Behavior):
        name = "tmp-good"
        description = "stands still (from a throw-away distribution)"
        def compute_velocities(self, world, controlled, ctx):
            return np.zeros_like(world.pedestrians.velocity)

    @hookimpl
    def pedsimkit_behaviors():
        return [TmpGood]
"""


def test_failed_import_is_reported_and_the_others_still_load(site: Path) -> None:
    make_distribution(
        site,
        "pedsimkit-broken",
        "1.0",
        {"broken": "tmp_broken_mod", "good": "tmp_good_mod"},
        {"tmp_broken_mod": "import tmp_missing_dependency\n", "tmp_good_mod": GOOD_MODULE},
    )
    importlib.invalidate_caches()
    registry = load_registry()
    assert BUILT_INS | {"tmp-good"} <= set(registry.names("behavior"))
    assert registry.info("behavior", "tmp-good").origin == "pedsimkit-broken 1.0"
    failure = next(f for f in registry.failures if f.entry_point.startswith("broken"))
    assert str(failure) == (
        "plug-in 'broken = tmp_broken_mod' from pedsimkit-broken 1.0 failed to load: import failed: "
        "ModuleNotFoundError: No module named 'tmp_missing_dependency'"
    )
    # An unknown name mentions what failed to load, since the name may have been in it.
    hint = "; plug-ins that failed to load: broken = tmp_broken_mod"
    with pytest.raises(PluginError, match=re.escape(hint)):
        registry.info("behavior", "tmp-broken")


def test_two_distributions_claiming_one_name(site: Path) -> None:
    clash = GOOD_MODULE.replace('name = "tmp-good"', 'name = "sfm"')
    make_distribution(site, "pedsimkit-clash", "2.0", {"clash": "tmp_clash_mod"}, {"tmp_clash_mod": clash})
    importlib.invalidate_caches()
    with pytest.raises(
        PluginError,
        match=re.escape(
            f"two plug-ins claim the behavior name 'sfm': 'sfm = pedsimkit.behaviors.sfm' from {PEDSIMKIT} "
            "and 'clash = tmp_clash_mod' from pedsimkit-clash 2.0; uninstall one of them"
        ),
    ) as info:
        load_registry()
    assert info.value.plugin == "sfm"
    # Blocking one of the two entry points resolves it.
    assert load_registry(blocked=["clash"]).info("behavior", "sfm").distribution == "pedsimkit"


def test_in_process_plugins_and_duplicates() -> None:
    class Twin(ConstantVelocity):
        name = "twin"

    class OtherTwin(ConstantVelocity):
        name = "twin"

    first = SimpleNamespace(pedsimkit_behaviors=hookimpl(lambda: [Twin]))
    registry = load_registry(entry_points=False, extra_plugins=[("first", first)])
    assert registry.names("behavior") == ["twin"]
    assert registry.info("behavior", "twin").origin == "<local>"
    second = SimpleNamespace(pedsimkit_behaviors=hookimpl(lambda: [OtherTwin]))
    with pytest.raises(
        PluginError,
        match=re.escape("two plug-ins claim the behavior name 'twin': 'first' from <local> and 'second' from <local>"),
    ):
        load_registry(entry_points=False, extra_plugins=[("first", first), ("second", second)])
    # The same class twice (an installed plug-in also registered by hand) is no conflict.
    again = SimpleNamespace(pedsimkit_behaviors=hookimpl(lambda: [Twin]))
    both = load_registry(entry_points=False, extra_plugins=[("a", first), ("b", again)])
    assert both.names("behavior") == ["twin"] and not both.failures


def _plugin(*classes: object) -> SimpleNamespace:
    return SimpleNamespace(pedsimkit_behaviors=hookimpl(lambda: list(classes)))


class NoName(ConstantVelocity):
    name = ""


class Abstract(Behavior):
    name = "abstract"


class BadParams(ConstantVelocity):
    name = "bad-params"
    Params = dict  # type: ignore[assignment]


class Valid(ConstantVelocity):
    name = "valid"


@pytest.mark.parametrize(
    ("plugin", "expected"),
    [
        (
            SimpleNamespace(pedsimkit_behaviors=hookimpl(lambda: 1 / 0)),
            "pedsimkit_behaviors() raised ZeroDivisionError: division by zero",
        ),
        (_plugin(np.ndarray), "pedsimkit_behaviors(): <class 'numpy.ndarray'> is not a subclass of pedsimkit Behavior"),
        (_plugin(NoName), "pedsimkit_behaviors(): NoName sets no `name`"),
        (_plugin(Abstract), "pedsimkit_behaviors(): Abstract does not implement compute_velocities"),
        (_plugin(BadParams), "pedsimkit_behaviors(): BadParams.Params is not a pydantic model"),
        (_plugin(Valid, np.ndarray), "is not a subclass of pedsimkit Behavior"),
    ],
    ids=["hook-raises", "not-a-behavior", "no-name", "abstract", "bad-params", "one-bad-of-two"],
)
def test_invalid_plugins_are_recorded_and_leave_nothing_behind(plugin: object, expected: str) -> None:
    registry = load_registry(extra_plugins=[("tmp-bad", plugin), ("tmp-valid-only", _plugin(Valid))])
    failure = next(f for f in registry.failures if f.entry_point == "tmp-bad")
    assert expected in failure.error
    assert failure.distribution == "<local>"
    names = set(registry.names("behavior"))
    assert BUILT_INS | {"valid"} <= names  # the built-ins and the next plug-in still load


def test_validation_precedes_registration() -> None:
    # A plug-in with one valid and one invalid class registers neither.
    registry = load_registry(entry_points=False, extra_plugins=[("mixed", _plugin(Valid, Abstract))])
    assert registry.names("behavior") == []
    assert len(registry.failures) == 1


def test_hook_with_a_wrong_signature_is_refused() -> None:
    plugin = SimpleNamespace(pedsimkit_behaviors=hookimpl(lambda extra: [Valid]))
    registry = load_registry(entry_points=False, extra_plugins=[("wrong", plugin)])
    assert registry.names("behavior") == []
    assert "PluginValidationError" in registry.failures[0].error
    assert "extra" in registry.failures[0].error


def test_blocked_entry_points_are_skipped() -> None:
    registry = load_registry(blocked=["sfm", "simple-behaviors"])
    names = set(registry.names("behavior"))
    assert "sfm" not in names and "static" not in names and "constant-velocity" not in names
    assert "orca" in names or any(f.entry_point.startswith("orca") for f in registry.failures)


def test_unknown_name_lists_the_known_ones_with_a_suggestion() -> None:
    registry = load_registry()
    known = ", ".join(registry.names("behavior"))
    expected = f"unknown behavior 'sfn' (did you mean 'sfm'?); known: {known}"
    with pytest.raises(PluginError, match=re.escape(expected)):
        registry.behavior("sfn")
    with pytest.raises(PluginError, match=re.escape(f"unknown behavior 'xyzzy'; known: {known}")):
        registry.behavior("xyzzy")
    with pytest.raises(PluginError, match=re.escape("unknown sensor 'sfm'; known: ")):
        registry.sensor("sfm")


def test_creation_errors_name_the_plugin_and_field() -> None:
    registry = load_registry()
    with pytest.raises(
        ConfigError,
        match=re.escape(f"behavior 'sfm' ({PEDSIMKIT}): gamma: Input should be greater than 0 (got -1.0)"),
    ):
        registry.behavior("sfm", {"gamma": -1.0})
    with pytest.raises(
        ConfigError,
        match=re.escape(f"behavior 'sfm' ({PEDSIMKIT}): integraton: Extra inputs are not permitted (got 'pedsim')"),
    ):
        registry.behavior("sfm", {"integraton": "pedsim"})

    class Explodes(ConstantVelocity):
        name = "explodes"

        def __init__(self, params: object = None) -> None:
            raise RuntimeError("no GPU")

    local = load_registry(entry_points=False, extra_plugins=[("x", _plugin(Explodes))])
    expected = "behavior 'explodes' (<local>) raised RuntimeError on creation: no GPU"
    with pytest.raises(PluginError, match=re.escape(expected)):
        local.behavior("explodes")


def test_entry_point_module_is_a_plain_module() -> None:
    # pedsimkit's own built-ins are found through its distribution's entry points.
    registry = load_registry()
    info = registry.info("behavior", "sfm")
    assert (info.distribution, info.entry_point) == ("pedsimkit", "sfm = pedsimkit.behaviors.sfm")
    assert issubclass(registry.info("behavior", "static").cls, BaseModel) is False


# --- hooks through pm.hook, misspelt hooks, the failed plug-in's reason at look-up -------------

TYPO_MODULE = """
    from pedsimkit.core.hookspecs import hookimpl
    from pedsimkit.behaviors.simple import ConstantVelocity

    class TmpTypo(ConstantVelocity):
        name = "tmp-typo"

    @hookimpl
    def pedsimkit_behavior():  # one letter short of pedsimkit_behaviors
        return [TmpTypo]
"""


def test_a_misspelt_hook_rejects_the_plugin_naming_it_and_its_distribution(site: Path) -> None:
    unmarked = TYPO_MODULE.replace("    @hookimpl\n", "").replace("tmp-typo", "tmp-typo-unmarked")
    make_distribution(
        site,
        "pedsimkit-typo",
        "1.0",
        {"typo": "tmp_typo_mod", "typo-unmarked": "tmp_typo_unmarked_mod", "good": "tmp_good_mod"},
        {"tmp_typo_mod": TYPO_MODULE, "tmp_typo_unmarked_mod": unmarked, "tmp_good_mod": GOOD_MODULE},
    )
    registry = load_registry()
    failures = {f.entry_point: str(f) for f in registry.failures}
    hooks = "pedsimkit's hooks are pedsimkit_behaviors, pedsimkit_policies, pedsimkit_sensors"
    for label in ("typo = tmp_typo_mod", "typo-unmarked = tmp_typo_unmarked_mod"):
        # With or without @hookimpl: a pedsimkit_ function that no hookspec declares.
        assert failures[label] == (
            f"plug-in {label!r} from pedsimkit-typo 1.0 failed to load: unknown hook 'pedsimkit_behavior' "
            f"(did you mean 'pedsimkit_behaviors'?); {hooks}"
        )
    names = set(registry.names("behavior"))
    assert "tmp-typo" not in names and "tmp-typo-unmarked" not in names
    assert BUILT_INS | {"tmp-good"} <= names  # the others still load


def test_hooks_are_called_through_pluggy_with_or_without_the_marker() -> None:
    class Marked(ConstantVelocity):
        name = "marked"

    class Unmarked(ConstantVelocity):
        name = "unmarked"

    class Provider:  # a plug-in object with state, as pytest registers its TerminalReporter
        @hookimpl
        def pedsimkit_behaviors(self) -> list[type[Behavior]]:
            return [Marked]

    plain = SimpleNamespace(pedsimkit_behaviors=lambda: [Unmarked])
    registry = load_registry(entry_points=False, extra_plugins=[("provider", Provider()), ("plain", plain)])
    assert registry.names("behavior") == ["marked", "unmarked"]
    assert registry.info("behavior", "unmarked").entry_point == "plain"
    # A helper with the hook prefix is taken for a hook, as in pytest: the plug-in is refused.
    helper = SimpleNamespace(pedsimkit_behaviors=lambda: [Unmarked], pedsimkit_helper=lambda: None)
    refused = load_registry(entry_points=False, extra_plugins=[("helper", helper)])
    assert refused.names("behavior") == []
    assert refused.failures[0].error.startswith("unknown hook 'pedsimkit_helper' ")
    assert refused.failures[0].error.endswith(
        "; pedsimkit's hooks are pedsimkit_behaviors, pedsimkit_policies, pedsimkit_sensors"
    )
    # A hook returning one class instead of a list is named as such.
    single = SimpleNamespace(pedsimkit_behaviors=lambda: Unmarked)
    wrong = load_registry(entry_points=False, extra_plugins=[("single", single)])
    assert "pedsimkit_behaviors() returned <class " in wrong.failures[0].error
    assert wrong.failures[0].error.endswith("expected a list of classes")


HERDING_MODULE = """
    import tmp_no_such_dependency  # the plug-in's own dependency is missing
"""


def test_the_failed_import_reason_is_given_wherever_the_name_is_asked_for(
    site: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    make_distribution(
        site, "pedsimkit-herding", "0.3", {"herding": "tmp_herding_mod"}, {"tmp_herding_mod": HERDING_MODULE}
    )
    # The real process-wide registry, rebuilt from the installed entry points; restored afterwards.
    monkeypatch.setattr(plugins, "_REGISTRY", load_registry())
    reason = (
        "unknown behavior 'herding': plug-in 'herding = tmp_herding_mod' from pedsimkit-herding 0.3 failed to "
        "load: import failed: ModuleNotFoundError: No module named 'tmp_no_such_dependency'"
    )
    with pytest.raises(PluginError, match=re.escape(reason)) as info:
        plugins.get_registry().behavior("herding")
    assert info.value.distribution == "pedsimkit-herding 0.3"
    with pytest.raises(ConfigError, match=re.escape(f"--behavior: {reason}")):
        parse_behavior_option("herding(cohesion=0.9):0.5,orca:0.5")
    path = tmp_path / "herd.yaml"
    path.write_text(
        "pedestrians:\n  - {position: [1, 1], goal: [5, 1]}\n  - {position: [1, 3], goal: [5, 3], behavior: herding}\n"
    )
    with pytest.raises(ScenarioError, match=re.escape(f"{path}: pedestrians[1].behavior: {reason}")):
        scenario_file.load_scenario_file(path)
    path.write_text("pedestrians:\n  - {position: [1, 1], goal: [5, 1]}\nbehaviors:\n  herding: {cohesion: 0.9}\n")
    with pytest.raises(ScenarioError, match=re.escape(f"{path}: behaviors.herding: {reason}")):
        scenario_file.load_scenario_file(path)
    config = EnvConfig(groups=[EnvGroup(scenario="random", behavior={"orca": 0.5, "herding": 0.5})])
    with pytest.raises(ConfigError, match=re.escape(f"cfg.yaml: env.groups.0.behavior.herding: {reason}")):
        config.check_strategies("cfg.yaml: env")
    scene = make_scene("random", np.random.default_rng(0), "herding")
    with pytest.raises(PluginError, match=re.escape(reason)):
        World([scene], seed=0)
    # A name the failed plug-in does not match still lists every failure with its reason.
    hint = "; plug-ins that failed to load: herding = tmp_herding_mod (import failed: ModuleNotFoundError: "
    with pytest.raises(PluginError, match=re.escape(hint)):
        plugins.get_registry().behavior("flocking")
