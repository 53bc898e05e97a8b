"""Plug-in parameters: the type argument names the model, unknown keys are errors, built-ins comply."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from pydantic import BaseModel, Field, ValidationError

from pedsimkit.core.behavior import Behavior, NoParams, StepContext
from pedsimkit.core.params import PluginParams
from pedsimkit.core.plugins import get_registry
from pedsimkit.core.state import WorldState

SHIPPED_POLICY = Path(__file__).resolve().parents[2] / "pedsimkit" / "data" / "ppo_psd_mixed.pt"


class HurryParams(PluginParams):
    speed_factor: float = Field(1.5, gt=0, description="times the max speed")


class Hurry(Behavior[HurryParams]):
    name = "hurry-test"

    def compute_velocities(
        self, world: WorldState, controlled: NDArray[np.bool_], ctx: StepContext
    ) -> NDArray[np.float64]:
        return np.zeros((*controlled.shape, 2)) * self.params.speed_factor


def test_the_type_argument_is_the_params_model() -> None:
    assert Hurry.Params is HurryParams
    hurry = Hurry({"speed_factor": 2.0})
    assert isinstance(hurry.params, HurryParams) and hurry.params.speed_factor == 2.0
    assert Hurry().params.speed_factor == 1.5


def test_a_subclass_inherits_the_model() -> None:
    class Hurrier(Hurry):
        name = "hurrier-test"

    assert Hurrier.Params is HurryParams
    assert Hurrier({"speed_factor": 3.0}).params.speed_factor == 3.0


def test_unknown_keys_are_rejected_by_default() -> None:
    with pytest.raises(ValidationError, match="speed_facter"):
        Hurry({"speed_facter": 2.0})


def test_no_type_argument_means_no_params() -> None:
    class Still(Behavior):
        name = "still-test"

        def compute_velocities(
            self, world: WorldState, controlled: NDArray[np.bool_], ctx: StepContext
        ) -> NDArray[np.float64]:
            return np.zeros((*controlled.shape, 2))

    assert Still.Params is NoParams
    with pytest.raises(ValidationError, match="anything"):
        Still({"anything": 1})


def test_the_explicit_params_line_still_works_and_must_agree() -> None:
    class Legacy(Behavior):
        name = "legacy-test"
        Params = HurryParams

        def compute_velocities(
            self, world: WorldState, controlled: NDArray[np.bool_], ctx: StepContext
        ) -> NDArray[np.float64]:
            return np.zeros((*controlled.shape, 2))

    assert Legacy({"speed_factor": 4.0}).params.speed_factor == 4.0

    class OtherParams(PluginParams):
        other: int = 0

    with pytest.raises(TypeError, match=re.escape("Mixed.Params is") + ".*" + re.escape("declared with parameters")):

        class Mixed(Behavior[HurryParams]):
            Params = OtherParams

            def compute_velocities(
                self, world: WorldState, controlled: NDArray[np.bool_], ctx: StepContext
            ) -> NDArray[np.float64]:
                return np.zeros((*controlled.shape, 2))


def test_a_plain_base_model_is_still_accepted() -> None:
    class Loose(BaseModel):
        x: float = 1.0

    class Lenient(Behavior[Loose]):
        name = "lenient-test"

        def compute_velocities(
            self, world: WorldState, controlled: NDArray[np.bool_], ctx: StepContext
        ) -> NDArray[np.float64]:
            return np.zeros((*controlled.shape, 2))

    assert Lenient.Params is Loose
    assert Lenient({"x": 2.0}).params.x == 2.0


@pytest.mark.parametrize("kind", ["behavior", "sensor", "policy"])
def test_every_registered_plugin_forbids_unknown_keys_and_loads_its_defaults(kind: str) -> None:
    registry = get_registry()
    for name in registry.names(kind):
        cls = registry.info(kind, name).cls
        assert cls.Params.model_config.get("extra") == "forbid", f"{kind} {name!r}: Params allow unknown keys"
        # ppo's one parameter without a default is its checkpoint
        defaults = {"checkpoint": str(SHIPPED_POLICY)} if name == "ppo" else {}
        plugin = registry.create(kind, name, defaults)
        assert isinstance(plugin.params, cls.Params)
        with pytest.raises(Exception, match="not_a_parameter"):
            registry.create(kind, name, {**defaults, "not_a_parameter": 1})
