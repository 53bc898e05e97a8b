"""Strategy choices as users write them, checked against the plug-in registry.

Two jobs, shared by scenario files, training configs and the ``--behavior`` option of ``simulate``,
``evaluate`` and ``train``:

- :func:`check_behavior_params` checks a ``{strategy: {parameter: value}}`` section: every name is a
  registered strategy (did-you-mean, or the failed plug-in's reason) and every parameter set passes
  that strategy's ``Params`` model, *also for strategies no pedestrian uses yet* (a later scene, a
  mixture draw or a reset may bring them in, and a typo there would otherwise wait silently);
- :func:`parse_behavior_option` reads the ``--behavior`` syntax::

      orca                                   one strategy
      orca:0.5,sfm:0.5                       a mixture: each pedestrian draws its strategy by weight
      herding(cohesion=0.9):0.5,orca:0.5     ... with parameters for a strategy
      sfm(social_factor=3.2,integration=pedsim)
      distracted(base=sfm@eth-ucy,speed_factor=0.6):0.3,sfm@eth-ucy:0.7

  ``NAME`` is any strategy name (presets ``NAME@PRESET`` included); a parameter value is read as
  a YAML scalar (``0.9`` a float, ``3`` an int, ``true`` a bool, ``sfm`` a string; quote it,
  ``'3'``, to keep a string) or a YAML flow list/mapping (``[1, 2]``); ``:WEIGHT`` is optional
  (1 when another entry has one). Commas inside ``( )``, ``[ ]``, ``{ }`` or quotes do not split.

Errors are :class:`~pedsimkit.errors.ConfigError` (``--behavior: herding.cohesion: Input should be
less than or equal to 1 (got 1.5)``); callers add the file or flag in front.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import yaml
from pydantic import ValidationError

from pedsimkit.core.plugins import PluginRegistry, get_registry
from pedsimkit.errors import ConfigError, PedsimkitError

__all__ = [
    "BehaviorOption",
    "check_behavior_name",
    "check_behavior_params",
    "parse_behavior_option",
    "parse_plugin_call",
]


def check_behavior_name(name: str, registry: PluginRegistry | None = None) -> None:
    """Raise the registry's error for an unknown strategy ``name`` (suggestion, or the failed plug-in's reason)."""
    (registry or get_registry()).info("behavior", name)


def check_behavior_params(
    sections: Mapping[str, Any], registry: PluginRegistry | None = None, *, sep: str = "."
) -> dict[str, dict[str, Any]]:
    """Check ``{strategy: {parameter: value}}`` against the registry; return it as plain dicts.

    Every strategy named is checked, used by a pedestrian or not: its name must be registered and
    its parameters must pass its ``Params`` model (so an unknown key is an error wherever the
    plug-in's model forbids extra keys, the default of pedsimkit's ``Params`` base).

    Args:
        sections: the parsed section (a scenario file's ``behaviors:``, a config's ``behavior_params``).
        registry: defaults to the process-wide registry.
        sep: how a strategy name joins the field path (``"."``: ``sfm.gamma``).

    Raises:
        ConfigError: ``"sfm.gama: Extra inputs are not permitted (got 0.3)"`` or
            ``"sfn: unknown behavior 'sfn' (did you mean 'sfm'?); known: ..."``; the caller prefixes
            the file and the section's path.
    """
    registry = registry or get_registry()
    checked: dict[str, dict[str, Any]] = {}
    for name, params in sections.items():
        try:
            info = registry.info("behavior", name)
        except PedsimkitError as exc:
            raise ConfigError(f"{name}: {exc}") from None
        if not isinstance(params, Mapping):
            raise ConfigError(f"{name}: expected a mapping of parameters, got {type(params).__name__}")
        try:
            info.cls.Params.model_validate(dict(params))
        except ValidationError as exc:
            raise ConfigError(_prefixed(name, sep, exc)) from None
        checked[name] = dict(params)
    return checked


def _prefixed(name: str, sep: str, exc: ValidationError) -> str:
    """``format_validation_error`` with every field path starting at the strategy's name."""
    parts = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"])
        got = err.get("input")
        shown = "" if isinstance(got, dict | list) else f" (got {got!r})"
        parts.append(f"{name}{sep + loc if loc else ''}: {err['msg']}{shown}")
    return "; ".join(parts)


@dataclass(frozen=True)
class BehaviorOption:
    """A parsed ``--behavior`` value.

    Attributes:
        choice: one strategy name, or a ``{name: weight}`` mixture (weights as given, not normalised).
        params: parameters per strategy named with ``NAME(k=v, ...)``; strategies without are absent.
    """

    choice: str | dict[str, float]
    params: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        """The strategy names, in the order given."""
        return [self.choice] if isinstance(self.choice, str) else list(self.choice)

    def merged_params(self, base: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
        """``base`` (a scene's or config's per-strategy parameters) with this option's on top, key by key."""
        out = {name: dict(values) for name, values in base.items()}
        for name, values in self.params.items():
            out[name] = {**out.get(name, {}), **values}
        return out


def _split_top_level(text: str, sep: str) -> list[str]:
    """``text`` split at ``sep`` outside brackets and quotes."""
    parts, depth, quote, start = [], 0, "", 0
    for k, char in enumerate(text):
        if quote:
            quote = "" if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char in "([{":
            depth += 1
        elif char in ")]}":
            depth -= 1
        elif char == sep and depth == 0:
            parts.append(text[start:k])
            start = k + 1
    parts.append(text[start:])
    return parts


def _scalar(text: str, where: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        raise ConfigError(f"{where}: cannot read the value {text!r} (quote a string: '...')") from None


def _entry(part: str, flag: str) -> tuple[str, dict[str, Any] | None, float | None]:
    """``NAME[(k=v,...)][:WEIGHT]`` -> (name, params or None, weight or None)."""
    text = part.strip()
    weight: float | None = None
    head, sep, tail = text.rpartition(":")
    if sep and ")" not in tail and "@" not in tail:  # a ':' after the parameters (or after a plain name)
        try:
            weight = float(tail)
        except ValueError:
            raise ConfigError(f"{flag}: {text!r}: the weight {tail.strip()!r} is not a number") from None
        text = head.strip()
    params: dict[str, Any] | None = None
    if "(" in text:
        name, _, rest = text.partition("(")
        if not rest.endswith(")"):
            raise ConfigError(f"{flag}: {part.strip()!r}: expected NAME(key=value, ...), missing ')'")
        name = name.strip()
        params = {}
        body = rest[:-1].strip()
        for assignment in _split_top_level(body, ",") if body else []:
            key, eq, value = assignment.partition("=")
            key = key.strip()
            if not eq or not key:
                raise ConfigError(f"{flag}: {name}: {assignment.strip()!r} is not key=value")
            if key in params:
                raise ConfigError(f"{flag}: {name}.{key}: given twice")
            params[key] = _scalar(value.strip(), f"{flag}: {name}.{key}")
    else:
        name = text
    if not name:
        raise ConfigError(f"{flag}: {part.strip()!r}: a strategy name is missing")
    return name, params, weight


def parse_plugin_call(text: str, flag: str) -> tuple[str, dict[str, Any]]:
    """``NAME`` or ``NAME(key=value, ...)`` (values as in ``--behavior``) -> (name, parameters).

    For options that name one plug-in of another kind, e.g. ``pedsimkit evaluate
    'lookahead-unicycle(switch_time=1.0)'``. The parameters are not checked here: the plug-in's
    ``Params`` model does that when it is built.

    Raises:
        ConfigError: one line naming ``flag``: a missing ')', a part that is not key=value, a key
            given twice, or a weight (``:0.5``), which only a mixture of strategies has.
    """
    name, params, weight = _entry(text, flag)
    if weight is not None:
        raise ConfigError(f"{flag}: {text.strip()!r}: one plug-in has no weight (':{weight:g}')")
    return name, params or {}


def parse_behavior_option(
    text: str, *, flag: str = "--behavior", registry: PluginRegistry | None = None, check: bool = True
) -> BehaviorOption:
    """Parse the ``--behavior`` syntax (module docstring) and, with ``check``, validate it.

    Args:
        text: the option's value.
        flag: how errors name the option.
        registry: for the checks; the process-wide registry by default.
        check: validate names and parameters against the registry (False: syntax only).

    Raises:
        ConfigError: one line naming ``flag`` and the field: a bad weight, a strategy given twice,
            an unknown strategy (with a suggestion) or a parameter its ``Params`` rejects.
    """
    if not text.strip():
        raise ConfigError(f"{flag}: empty; give a strategy name or NAME(key=value):WEIGHT,...")
    entries = [_entry(part, flag) for part in _split_top_level(text.strip(), ",")]
    names = [name for name, _, _ in entries]
    twice = next((n for n in names if names.count(n) > 1), None)
    if twice is not None:
        raise ConfigError(
            f"{flag}: {twice!r} is given twice; one strategy has one parameter set per run "
            "(a second set: a preset, NAME@params.yaml)"
        )
    params = {name: p for name, p, _ in entries if p is not None}
    choice: str | dict[str, float]
    if len(entries) == 1 and entries[0][2] is None:
        choice = entries[0][0]
    else:
        weights = {name: 1.0 if w is None else w for name, _, w in entries}
        bad = next((n for n, w in weights.items() if not w >= 0 or w == float("inf")), None)
        if bad is not None:
            raise ConfigError(f"{flag}: {bad}: a weight must be finite and >= 0, got {weights[bad]}")
        if sum(weights.values()) <= 0:
            raise ConfigError(f"{flag}: the weights must not all be 0")
        choice = weights
    option = BehaviorOption(choice, params)
    if check:
        registry = registry or get_registry()
        for name in option.names:
            try:
                check_behavior_name(name, registry)
            except PedsimkitError as exc:
                raise ConfigError(f"{flag}: {exc}") from None
        try:
            check_behavior_params(params, registry)
        except ConfigError as exc:
            raise ConfigError(f"{flag}: {exc}") from None
    return option
