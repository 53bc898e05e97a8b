"""Plug-in parameters: the pydantic base every ``Params`` model derives from, and the generic base
that types a plug-in's ``params`` by its model.

A plug-in names its parameter model once, as the type argument of its interface::

    class HurryParams(PluginParams):
        speed_factor: float = 1.0

    class Hurry(Behavior[HurryParams]):   # Hurry.Params is HurryParams, self.params a HurryParams
        ...

so ``self.params.speed_factor`` type-checks without a ``type: ignore``. Setting ``Params = ...`` in
the class body (the form of 0.1) still works; it must then be the type argument or a subclass
of it.

.. versionadded:: 0.2
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar, Generic, cast, get_args, get_origin

from pydantic import BaseModel, ConfigDict
from typing_extensions import TypeVar

__all__ = ["Configurable", "NoParams", "ParamsT", "PluginParams"]


class PluginParams(BaseModel):
    """Base of a plug-in's parameter model: unknown keys are rejected (``extra="forbid"``), so a
    misspelt parameter is an error naming it instead of a silently ignored setting.

    Every field needs a default (a plug-in must be creatable from ``{}``), a ``description`` and,
    where it has one, its unit.
    """

    model_config = ConfigDict(extra="forbid")


class NoParams(PluginParams):
    """Parameters of a plug-in that takes none (any key is an error)."""


ParamsT = TypeVar("ParamsT", bound=BaseModel, default=Any)
"""The parameter model of a plug-in class; unparametrised (``Behavior``) it is ``Any``."""


class Configurable(Generic[ParamsT]):
    """What :class:`~pedsimkit.core.behavior.Behavior`, :class:`~pedsimkit.core.sensor.Sensor` and
    :class:`~pedsimkit.core.policy.Policy` share: a parameter model and its validated instance.

    Class attributes:
        Params: the pydantic model of the parameters; taken from the type argument
            (``Behavior[HurryParams]``) unless the class body sets it.

    Instance attributes:
        params: the validated parameters, typed as the model.
    """

    Params: ClassVar[type[BaseModel]] = NoParams
    params: ParamsT

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        # Params is ParamsT or a subclass of it (checked in __init_subclass__); mypy cannot tie a ClassVar to it.
        self.params = cast("ParamsT", self.Params.model_validate(dict(params or {})))

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        declared = _type_argument(cls)
        if declared is None:
            return
        if "Params" not in cls.__dict__:
            cls.Params = declared
        elif not (isinstance(cls.Params, type) and issubclass(cls.Params, declared)):
            raise TypeError(
                f"{cls.__name__}.Params is {cls.Params!r}, but the class is declared with parameters "
                f"{declared.__name__}: drop the Params line or make them agree"
            )


def _type_argument(cls: type) -> type[BaseModel] | None:
    """The model in ``class X(Behavior[Model])``, or None (no type argument, or a type variable)."""
    for base in cls.__dict__.get("__orig_bases__", ()):
        origin = get_origin(base)
        if isinstance(origin, type) and issubclass(origin, Configurable):
            args = get_args(base)
            if args and isinstance(args[0], type) and issubclass(args[0], BaseModel):
                return args[0]
    return None
