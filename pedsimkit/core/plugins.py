"""The plug-in registry, built on pluggy from the ``pedsimkit`` entry-point group.

Discovery works as in pytest: every entry point of the group names a module (or object) that
implements hooks of :mod:`pedsimkit.core.hookspecs`. pedsimkit's built-ins are entry points of its
own distribution, so built-ins and third-party plug-ins take the same path.

Hooks are called through pluggy (``pm.hook``), on a plug-in manager holding one plug-in:
pluggy checks each implementation's signature against its spec, and :meth:`pluggy.PluginManager.check_pending`
rejects a function named like a hook that no spec declares (``pedsimkit_behavior`` for
``pedsimkit_behaviors``). As in pytest, a ``pedsimkit_``-prefixed function of a plug-in is a hook
implementation with or without the ``@hookimpl`` marker, so a misspelt name cannot go unnoticed.

Failures are contained: an entry point that fails to import, a misspelt or mis-typed hook, or a
hook that raises or returns something that is not a valid plug-in class, is recorded in
:attr:`PluginRegistry.failures` with its entry point and distribution, and every other plug-in still
loads. Looking up a name that a failed plug-in may have provided gives that plug-in's failure as the
reason. Two plug-ins claiming the same name of the same kind is an error naming both distributions.
"""

from __future__ import annotations

import importlib.metadata
import inspect
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar

import pluggy
from pydantic import BaseModel, ValidationError

from pedsimkit.core import hookspecs
from pedsimkit.core.behavior import Behavior
from pedsimkit.core.policy import Policy
from pedsimkit.core.presets import preset_class, split_preset
from pedsimkit.core.sensor import Sensor
from pedsimkit.errors import ConfigError, PedsimkitError, PluginError, did_you_mean

__all__ = [
    "LoadFailure",
    "PluginInfo",
    "PluginKind",
    "PluginRegistry",
    "format_validation_error",
    "get_registry",
    "load_registry",
]

PluginKind = Literal["behavior", "sensor", "policy"]
PluginT = TypeVar("PluginT", Behavior, Sensor, Policy)

_KIND_BASE: dict[PluginKind, type[Any]] = {"behavior": Behavior, "sensor": Sensor, "policy": Policy}
_KIND_HOOK: dict[PluginKind, str] = {
    "behavior": "pedsimkit_behaviors",
    "sensor": "pedsimkit_sensors",
    "policy": "pedsimkit_policies",
}


@dataclass(frozen=True)
class PluginInfo:
    """One registered plug-in class.

    Attributes:
        name: registered name.
        kind: ``"behavior"``, ``"sensor"`` or ``"policy"``.
        cls: the class.
        distribution: distribution that supplied it (``"pedsimkit"``, ``"pedsimkit-distracted"``),
            or ``"<local>"`` for an object registered in-process.
        version: that distribution's version.
        entry_point: the entry point (``"orca = pedsimkit.behaviors.orca"``).
    """

    name: str
    kind: PluginKind
    cls: type[Any]
    distribution: str
    version: str
    entry_point: str

    @property
    def description(self) -> str:
        """The class's one-line description."""
        lines = str(getattr(self.cls, "description", "")).strip().splitlines()
        return lines[0] if lines else ""

    @property
    def origin(self) -> str:
        """``"distribution version"`` for messages."""
        return f"{self.distribution} {self.version}".strip()


@dataclass(frozen=True)
class LoadFailure:
    """An entry point or hook that could not be loaded; the others loaded regardless.

    Attributes:
        entry_point: ``"name = module"`` for an entry point, the given name for an in-process plug-in.
        distribution: ``"name version"`` of the distribution, ``"<local>"`` in-process.
        error: why (``"import failed: ModuleNotFoundError: No module named 'x'"``).
    """

    entry_point: str
    distribution: str
    error: str

    def __str__(self) -> str:
        return f"plug-in {self.entry_point!r} from {self.distribution} failed to load: {self.error}"

    def may_provide(self, name: str) -> bool:
        """True when this plug-in probably held ``name``: its entry point or distribution is named after it.

        ``herding`` matches the entry point ``herding = ...`` and the distributions ``herding`` and
        ``pedsimkit-herding`` (case, ``_`` and ``-`` ignored).
        """

        def norm(text: str) -> str:
            return text.strip().lower().replace("_", "-")

        wanted = norm(name.partition("@")[0])
        entry = norm(self.entry_point.partition(" = ")[0])
        dist = norm(self.distribution.split(" ")[0]) if self.distribution else ""
        return bool(wanted) and wanted in (entry, dist, dist.removeprefix("pedsimkit-"))


@dataclass
class PluginRegistry:
    """All plug-ins known to this process, by kind and name."""

    plugins: dict[PluginKind, dict[str, PluginInfo]] = field(
        default_factory=lambda: {"behavior": {}, "sensor": {}, "policy": {}}
    )
    failures: list[LoadFailure] = field(default_factory=list)

    # --- look-up -----------------------------------------------------------------------------

    def names(self, kind: PluginKind) -> list[str]:
        """Sorted registered names of one kind."""
        return sorted(self.plugins[kind])

    def info(self, kind: PluginKind, name: str) -> PluginInfo:
        """The plug-in ``name`` of ``kind``; a :class:`PluginError` listing the known names otherwise.

        A behaviour ``NAME@PRESET`` is plug-in ``NAME`` with a preset's parameters
        (:mod:`pedsimkit.core.presets`).
        """
        try:
            return self.plugins[kind][name]
        except KeyError:
            if kind == "behavior" and "@" in name:
                return self._preset_info(name)
            raise self._unknown(kind, name) from None

    def _unknown(self, kind: PluginKind, name: str) -> PluginError:
        """The error for an unknown name: the failed plug-in that held it, else suggestions and every failure."""
        for failure in self.failures:
            if failure.may_provide(name):
                message = f"unknown {kind} {name!r}: {failure}"
                return PluginError(message, plugin=name, distribution=failure.distribution)
        known = self.names(kind)
        broken = [f"{f.entry_point} ({f.error})" for f in self.failures]
        hint = f"; plug-ins that failed to load: {'; '.join(broken)}" if broken else ""
        return PluginError(
            f"unknown {kind} {name!r}{did_you_mean(name, known)}; known: {', '.join(known) or 'none'}{hint}",
            plugin=name,
        )

    def _preset_info(self, name: str) -> PluginInfo:
        """A :class:`PluginInfo` for ``NAME@PRESET``, built from plug-in ``NAME`` and the preset file."""
        parts = split_preset(name)
        assert parts is not None
        base = self.info("behavior", parts[0])
        cls = preset_class(base.cls, name, parts[1])
        return PluginInfo(name, "behavior", cls, base.distribution, base.version, f"{base.entry_point} @{parts[1]}")

    def create(self, kind: PluginKind, name: str, params: Mapping[str, Any] | None = None) -> Any:
        """Instantiate plug-in ``name`` with validated ``params``.

        Raises:
            PluginError: unknown name, or the constructor raised.
            ConfigError: a parameter is unknown or has the wrong type (the message names it).
        """
        info = self.info(kind, name)
        try:
            return info.cls(params)
        except ValidationError as exc:
            raise ConfigError(f"{kind} {name!r} ({info.origin}): {format_validation_error(exc)}") from None
        except PedsimkitError:
            raise
        except Exception as exc:
            raise PluginError(
                f"{kind} {name!r} ({info.origin}) raised {type(exc).__name__} on creation: {exc}",
                plugin=name,
                distribution=info.origin,
            ) from exc

    def behavior(self, name: str, params: Mapping[str, Any] | None = None) -> Behavior:
        """Create the behaviour ``name``."""
        obj: Behavior = self.create("behavior", name, params)
        return obj

    def sensor(self, name: str, params: Mapping[str, Any] | None = None) -> Sensor:
        """Create the sensor ``name``."""
        obj: Sensor = self.create("sensor", name, params)
        return obj

    def policy(self, name: str, params: Mapping[str, Any] | None = None) -> Policy:
        """Create the policy ``name``."""
        obj: Policy = self.create("policy", name, params)
        return obj

    # --- registration ------------------------------------------------------------------------

    def add(self, info: PluginInfo) -> None:
        """Register one plug-in class after validating it; raises PluginError on a duplicate name."""
        existing = self.plugins[info.kind].get(info.name)
        if existing is not None and existing.cls is not info.cls:
            raise PluginError(
                f"two plug-ins claim the {info.kind} name {info.name!r}: {existing.entry_point!r} from "
                f"{existing.origin} and {info.entry_point!r} from {info.origin}; uninstall one of them",
                plugin=info.name,
                distribution=info.origin,
            )
        self.plugins[info.kind][info.name] = info


def format_validation_error(exc: ValidationError) -> str:
    """One line from a pydantic error: ``field.path: message (got value)`` for each problem."""
    parts = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"]) or "<root>"
        got = err.get("input")
        shown = "" if isinstance(got, dict | list) else f" (got {got!r})"
        parts.append(f"{loc}: {err['msg']}{shown}")
    return "; ".join(parts)


def _check_class(kind: PluginKind, obj: Any) -> str | None:
    """Why ``obj`` is not a valid plug-in class of ``kind``, or None when it is."""
    base = _KIND_BASE[kind]
    if not (inspect.isclass(obj) and issubclass(obj, base)):
        return f"{obj!r} is not a subclass of pedsimkit {base.__name__}"
    name = getattr(obj, "name", None)
    if not isinstance(name, str) or not name:
        return f"{obj.__name__} sets no `name`"
    if inspect.isabstract(obj):
        missing = ", ".join(sorted(getattr(obj, "__abstractmethods__", ())))
        return f"{obj.__name__} does not implement {missing}"
    params = getattr(obj, "Params", None)
    if not (inspect.isclass(params) and issubclass(params, BaseModel)):
        return f"{obj.__name__}.Params is not a pydantic model"
    return None


HOOK_PREFIX = "pedsimkit_"
"""Functions of a plug-in whose name starts with this are hook implementations (as ``pytest_`` in pytest)."""


class _PluginManager(pluggy.PluginManager):
    """pluggy's manager, taking every ``pedsimkit_``-prefixed routine as a hook implementation.

    Unmarked implementations keep working, and a misspelt one (marked or not) reaches
    :meth:`check_pending` instead of being skipped without a word.
    """

    def parse_hookimpl_opts(self, plugin: object, name: str) -> pluggy.HookimplOpts | None:
        opts = super().parse_hookimpl_opts(plugin, name)
        if opts is None and name.startswith(HOOK_PREFIX):
            try:
                found = inspect.getattr_static(plugin, name)
            except AttributeError:
                return None
            if inspect.isroutine(found) or isinstance(found, staticmethod | classmethod):
                # An unmarked implementation: not a wrapper, not optional, no ordering.
                return {
                    "wrapper": False,
                    "hookwrapper": False,
                    "optionalhook": False,
                    "tryfirst": False,
                    "trylast": False,
                    "specname": None,
                }
        return opts


def _plugin_manager() -> pluggy.PluginManager:
    pm = _PluginManager(hookspecs.PROJECT_NAME)
    pm.add_hookspecs(hookspecs)
    return pm


def _unknown_hooks(pm: pluggy.PluginManager) -> str:
    """``""`` when ``check_pending`` accepts the plug-in ``pm`` holds, else which hooks no spec declares."""
    try:
        pm.check_pending()
    except pluggy.PluginValidationError:
        names = [n for n in vars(pm.hook) if not n.startswith("_")]
        specs = sorted(n for n in names if getattr(pm.hook, n).has_spec())
        unknown = sorted(n for n in names if not getattr(pm.hook, n).has_spec())
        named = ", ".join(f"{n!r}{did_you_mean(n, specs)}" for n in unknown)
        return f"unknown hook {named}; pedsimkit's hooks are {', '.join(specs)}"
    return ""


def _register_plugin_object(
    registry: PluginRegistry,
    plugin: object,
    entry_point: str,
    distribution: str,
    version: str,
) -> None:
    """Validate ``plugin``'s hooks and classes, then add them; record a failure instead of raising.

    Each plug-in gets a plug-in manager of its own, so ``pm.hook`` returns exactly its classes
    (attributed to its distribution) and a plug-in that fails leaves no trace in pluggy either.
    """
    origin = f"{distribution} {version}".strip()
    pm = _plugin_manager()
    try:
        pm.register(plugin, name=entry_point)  # checks every implementation's signature against its spec
    except Exception as exc:
        registry.failures.append(LoadFailure(entry_point, origin, f"{type(exc).__name__}: {exc}"))
        return
    unknown = _unknown_hooks(pm)
    if unknown:
        registry.failures.append(LoadFailure(entry_point, origin, unknown))
        return
    staged: list[PluginInfo] = []
    for kind, hook_name in _KIND_HOOK.items():
        try:
            results = getattr(pm.hook, hook_name)()  # [] when the plug-in does not implement the hook
        except Exception as exc:
            registry.failures.append(
                LoadFailure(entry_point, origin, f"{hook_name}() raised {type(exc).__name__}: {exc}")
            )
            return
        returned = next((r for r in results if not isinstance(r, list | tuple)), None)
        if returned is not None:
            wrong = f"{hook_name}() returned {returned!r}, expected a list of classes"
            registry.failures.append(LoadFailure(entry_point, origin, wrong))
            return
        classes = [cls for result in results for cls in result]
        for cls in classes:
            problem = _check_class(kind, cls)
            if problem:
                registry.failures.append(LoadFailure(entry_point, origin, f"{hook_name}(): {problem}"))
                return
            staged.append(PluginInfo(cls.name, kind, cls, distribution, version, entry_point))
    # Validate everything first, then register: a bad plug-in leaves nothing behind.
    for info in staged:
        registry.add(info)


def load_registry(
    *,
    entry_points: bool = True,
    extra_plugins: Iterable[tuple[str, object]] = (),
    blocked: Iterable[str] = (),
) -> PluginRegistry:
    """Build a registry from the installed entry points and/or in-process plug-in objects.

    Args:
        entry_points: scan the ``pedsimkit`` entry-point group of every installed distribution.
        extra_plugins: ``(name, module_or_object)`` pairs registered in-process (tests, notebooks).
        blocked: entry-point names to skip (like ``pytest -p no:NAME``).

    Raises:
        PluginError: two plug-ins claim one name.
    """
    registry = PluginRegistry()
    blocked_names = set(blocked)
    if entry_points:
        eps = sorted(
            importlib.metadata.entry_points(group=hookspecs.ENTRY_POINT_GROUP),
            key=lambda ep: (ep.dist.name if ep.dist else "", ep.name),
        )
        seen: set[tuple[str, str]] = set()
        for ep in eps:
            dist_name = ep.dist.name if ep.dist else "<unknown>"
            version = ep.dist.version if ep.dist else ""
            if ep.name in blocked_names or (dist_name, ep.name) in seen:
                continue
            seen.add((dist_name, ep.name))
            label = f"{ep.name} = {ep.value}"
            try:
                plugin = ep.load()
            except Exception as exc:
                registry.failures.append(
                    LoadFailure(label, f"{dist_name} {version}", f"import failed: {type(exc).__name__}: {exc}")
                )
                continue
            _register_plugin_object(registry, plugin, label, dist_name, version)
    for name, plugin in extra_plugins:
        _register_plugin_object(registry, plugin, name, "<local>", "")
    return registry


_REGISTRY: PluginRegistry | None = None


def get_registry(refresh: bool = False) -> PluginRegistry:
    """The process-wide registry from installed entry points, built on first use."""
    global _REGISTRY
    if _REGISTRY is None or refresh:
        _REGISTRY = load_registry()
    return _REGISTRY
