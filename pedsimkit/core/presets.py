"""Named parameter sets of behaviour plug-ins: ``NAME@PRESET`` is plug-in ``NAME`` with preset parameters.

A preset is a parameter file (YAML)::

    behavior: sfm               # the plug-in it is for
    params: {social_factor: 3.2, relaxation_time: 0.41}
    fit: {...}                  # optional provenance (what ``pedsimkit calibrate`` measured); not read

``PRESET`` is either a preset shipped with pedsimkit (``pedsimkit/data/presets/NAME@PRESET.yaml``,
e.g. ``sfm@eth-ucy``) or the path of a parameter file (``sfm@runs/fitted_sfm.yaml``: a name with a
``/`` or ending in ``.yaml``/``.yml``; relative paths are relative to the working directory).
Wherever a strategy name is accepted (scenario files, training configs and their mixtures,
``--behavior``), ``NAME@PRESET`` is too; parameters given for ``NAME@PRESET`` (a scenario's
``behaviors:`` section, ``behavior_params``) override the preset's, and a mixture may hold the
plug-in with its defaults and with a preset side by side (``{orca: 0.5, orca@eth-ucy: 0.5}``).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from pedsimkit.core.behavior import Behavior
from pedsimkit.errors import ConfigError

__all__ = ["PRESET_DIR", "preset_class", "preset_names", "preset_path", "read_parameter_file", "split_preset"]

PRESET_DIR = Path(__file__).resolve().parent.parent / "data" / "presets"
"""Where the shipped presets live (``NAME@PRESET.yaml``)."""


def split_preset(name: str) -> tuple[str, str] | None:
    """``"sfm@eth-ucy"`` -> ``("sfm", "eth-ucy")``; None for a plain name."""
    base, sep, preset = name.partition("@")
    if not sep:
        return None
    if not base or not preset:
        raise ConfigError(f"behavior {name!r}: expected NAME@PRESET (e.g. sfm@eth-ucy)")
    return base, preset


def _is_path(preset: str) -> bool:
    return "/" in preset or preset.endswith((".yaml", ".yml"))


def preset_names() -> list[str]:
    """Sorted names (``NAME@PRESET``) of the shipped presets."""
    return sorted(p.stem for p in PRESET_DIR.glob("*@*.yaml")) if PRESET_DIR.is_dir() else []


def preset_path(base: str, preset: str) -> Path:
    """The parameter file of ``base@preset``.

    Raises:
        ConfigError: no such shipped preset or file (the message lists the shipped ones).
    """
    if _is_path(preset):
        path = Path(preset)
        if not path.is_file():
            raise ConfigError(f"behavior {base}@{preset}: the parameter file {path} does not exist")
        return path
    path = PRESET_DIR / f"{base}@{preset}.yaml"
    if not path.is_file():
        shipped = ", ".join(preset_names()) or "none"
        raise ConfigError(f"behavior {base}@{preset}: no preset {preset!r} for {base!r}; shipped presets: {shipped}")
    return path


def read_parameter_file(path: str | Path) -> tuple[str | None, dict[str, Any]]:
    """``(behavior, params)`` of a parameter file; ``behavior`` is None for a bare mapping.

    A bare mapping (no ``behavior``/``params`` keys) is returned whole as the parameters.

    Raises:
        ConfigError: unreadable file, invalid YAML, or not a mapping.
    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read parameter file: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text (UTF-8) file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{path}: invalid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a parameter file is a mapping, got {type(data).__name__}")
    if "behavior" in data or "params" in data:
        behavior = data.get("behavior")
        params = data.get("params", {})
        if not isinstance(behavior, str) or not behavior:
            raise ConfigError(f"{path}: behavior: expected a strategy name, got {behavior!r}")
        if not isinstance(params, dict):
            raise ConfigError(f"{path}: params: expected a mapping, got {type(params).__name__}")
        return behavior, dict(params)
    return None, dict(data)


def preset_class(base_cls: type[Behavior], name: str, preset: str) -> type[Behavior]:
    """A subclass of ``base_cls`` registered as ``name`` (``base@preset``) whose defaults are the preset's.

    Raises:
        ConfigError: a missing preset, a file for another plug-in, or parameters its ``Params`` rejects.
    """
    base = base_cls.name
    path = preset_path(base, preset)
    behavior, params = read_parameter_file(path)
    if behavior is not None and behavior != base:
        raise ConfigError(f"behavior {name!r}: {path} holds parameters of {behavior!r}, not {base!r}")
    try:
        base_cls.Params.model_validate(params)
    except ValidationError as exc:
        # core.plugins imports this module: imported here to avoid the cycle
        from pedsimkit.core.plugins import format_validation_error

        raise ConfigError(f"behavior {name!r} ({path}): {format_validation_error(exc)}") from None
    preset_params = dict(params)

    def __init__(self: Behavior, params: Mapping[str, Any] | None = None) -> None:
        base_cls.__init__(self, {**preset_params, **dict(params or {})})

    summary = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in preset_params.items())
    namespace: dict[str, Any] = {
        "name": name,
        "description": f"{base_cls.description} [preset {preset}: {summary or 'defaults'}]",
        "preset_params": preset_params,
        "preset_file": str(path),
        "__init__": __init__,
        "__module__": base_cls.__module__,
        "__doc__": f"{base_cls.__name__} with the parameters of {path}.",
    }
    cls: type[Behavior] = type(f"{base_cls.__name__}Preset", (base_cls,), namespace)
    return cls
