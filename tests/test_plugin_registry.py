"""The plug-in registry with real entry points and in-process plug-ins.

Throw-away distributions are written to ``tmp_path`` as ``*.dist-info`` folders (METADATA +
entry_points.txt) next to their modules and put on ``sys.path``: importlib.metadata discovers them
exactly as it discovers an installed wheel. No mocks.
"""

from __future__ import annotations

import importlib
import re
import sys
import textwrap
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from pydantic import BaseModel

from pedsimkit.behaviors.simple import ConstantVelocity
from pedsimkit.core.behavior import Behavior
from pedsimkit.core.hookspecs import hookimpl
from pedsimkit.core.plugins import load_registry
from pedsimkit.errors import ConfigError, PluginError

BUILT_INS = {"constant-velocity", "orca", "sfm", "static"}


def make_distribution(
    site: Path, name: str, version: str, entry_points: dict[str, str], modules: dict[str, str]
) -> None:
    """Write a minimal installed distribution (dist-info + modules) into ``site``."""
    site.mkdir(exist_ok=True)
    info = site / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    lines = "\n".join(f"{k} = {v}" for k, v in entry_points.items())
    (info / "entry_points.txt").write_text(f"[pedsimkit]\n{lines}\n")
    for module, source in modules.items():
        (site / f"{module}.py").write_text(textwrap.dedent(source))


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


@pytest.fixture
def site(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh folder on sys.path; the modules written there are forgotten afterwards."""
    folder = tmp_path / "site"
    folder.mkdir()
    monkeypatch.syspath_prepend(str(folder))
    before = set(sys.modules)
    yield folder
    for name in set(sys.modules) - before:
        if name.startswith("tmp_"):
            del sys.modules[name]
    importlib.invalidate_caches()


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
            "two plug-ins claim the behavior name 'sfm': 'sfm = pedsimkit.behaviors.sfm' from pedsimkit 0.1.0 "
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
        match=re.escape("behavior 'sfm' (pedsimkit 0.1.0): gamma: Input should be greater than 0 (got -1.0)"),
    ):
        registry.behavior("sfm", {"gamma": -1.0})
    with pytest.raises(
        ConfigError,
        match=re.escape("behavior 'sfm' (pedsimkit 0.1.0): integraton: Extra inputs are not permitted (got 'pedsim')"),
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
