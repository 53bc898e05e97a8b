"""The policy (robot controller) plug-in interface.

A policy maps the observations of every robot of every environment to velocity commands. A learned
policy reads only ``observation``; a classical baseline with perfect sensing (ORCA) may read
``world`` as well and says so with ``uses_world_state = True``.

What evaluation, validation and recording need to know about a policy is in one typed record,
:meth:`Policy.spec` (a :class:`PolicySpec`): the observations it reads and their shapes, what its
commands are (kinematics, bounds, a discrete set), its variant, and the environment it was trained
in. They read nothing else, and check it with :func:`check_policy_spec` before they start.

Writing one that reads observations::

    class Forward(Policy[ForwardParams]):
        name = "forward"
        description = "drives forward, turning toward the goal it observes"

        def spec(self) -> PolicySpec:
            return PolicySpec("unicycle", observations=(ObservationSpec("goal", (3,)),))

        def act_per_agent(self, observation):        # {"goal": (B, 3)} -> (B, 2) (v, w)
            ...

        def act(self, observation, world):           # {"goal": (E, R, 3)} -> (E, R, 2)
            return per_robot(self.act_per_agent, observation)

.. versionchanged:: 0.2
   Generic in ``Params``; :meth:`Policy.spec`, :meth:`Policy.act_per_agent` and
   :meth:`Policy.details` added.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, get_args

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.params import Configurable, ParamsT
from pedsimkit.core.state import WorldState
from pedsimkit.errors import PluginError

__all__ = [
    "ActionSpec",
    "Kinematics",
    "ObservationSpec",
    "Policy",
    "PolicySpec",
    "check_policy_spec",
    "per_robot",
]

Kinematics = Literal["unicycle", "holonomic"]


@dataclass(frozen=True)
class ObservationSpec:
    """One observation a policy reads.

    Attributes:
        key: the observation key, as a sensor's :class:`~pedsimkit.core.sensor.SensorSpec` names it
            (``"sensor_map"``).
        shape: shape per robot, e.g. ``(1, 48, 48)``.
    """

    key: str
    shape: tuple[int, ...]


@dataclass(frozen=True)
class ActionSpec:
    """What a policy's commands can be.

    Attributes:
        low: smallest command per component, in the units of the policy's kinematics: (v m/s,
            w rad/s) for a unicycle, world-frame (vx, vy) m/s for a holonomic robot.
        high: largest command per component, same units.
        choices: for a policy that picks one of a fixed set of commands (PPO-PSD/SD: the paper's
            28 (v, w) pairs), the command of each action index; empty for continuous commands.
    """

    low: tuple[float, float] = (-math.inf, -math.inf)
    high: tuple[float, float] = (math.inf, math.inf)
    choices: tuple[tuple[float, float], ...] = ()

    @property
    def discrete(self) -> bool:
        """True when the policy picks among :attr:`choices`."""
        return bool(self.choices)


@dataclass(frozen=True)
class PolicySpec:
    """Everything evaluation, validation and recording read about a policy.

    Attributes:
        kinematics: ``"unicycle"``: commands are (v m/s, w rad/s); ``"holonomic"``: world-frame
            (vx, vy) m/s. The evaluator builds robots of this kind.
        observations: the observations :meth:`Policy.act` reads, in the order the policy reads
            them; empty for a policy that reads only the world state.
        reads_world: True when :meth:`Policy.act` reads ``world`` (perfect sensing); such a policy
            cannot run on recordings (open-loop validation).
        actions: bounds of the commands and, for a discrete policy, the command of each action.
        variant: what kind of policy this is, for reports (``"psd"``, ``"sd"``, ``"psc"`` for the
            trained ones; the plug-in name for the others).
        trained_env: the environment configuration the policy was trained in (an
            :class:`~pedsimkit.envs.config.EnvConfig` as plain values, ``model_dump()``); None for a
            policy that was not trained. Evaluation takes its sensors, world and reward from it.
        source: where the policy came from (its checkpoint file), for messages; ``""`` if nowhere.
    """

    kinematics: Kinematics
    observations: tuple[ObservationSpec, ...] = ()
    reads_world: bool = False
    actions: ActionSpec = ActionSpec()
    variant: str = ""
    trained_env: Mapping[str, Any] | None = None
    source: str = ""

    @property
    def observation_keys(self) -> tuple[str, ...]:
        """The keys of :attr:`observations`, in order."""
        return tuple(o.key for o in self.observations)

    def shape(self, key: str) -> tuple[int, ...]:
        """The per-robot shape of observation ``key`` (KeyError if the policy does not read it)."""
        for o in self.observations:
            if o.key == key:
                return o.shape
        raise KeyError(key)


class Policy(Configurable[ParamsT], ABC):
    """A robot navigation policy, generic in its parameter model (``class OrcaRobot(Policy[OrcaRobotParams])``).

    Class attributes (set in every subclass):
        name: registered name (``"orca"``); ``pedsimkit evaluate NAME`` finds it.
        description: one line for ``pedsimkit plugins``.
        kinematics: ``"unicycle"``: commands are (v m/s, w rad/s); ``"holonomic"``: commands are a
            world-frame velocity (vx, vy) m/s.
        uses_world_state: True when :meth:`act` reads ``world`` (perfect sensing).
        Params: pydantic model of the parameters, taken from the type argument (derive it from
            :class:`~pedsimkit.core.params.PluginParams`: unknown keys rejected).

    Instance attributes:
        params: the validated parameters, typed as the model (``ParamsT``).

    Methods: :meth:`spec` (the contract: override it in a policy that reads observations),
    :meth:`act` (required), :meth:`act_per_agent` (required when the policy reads no world state),
    :meth:`reset` and :meth:`details` (optional).
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    kinematics: ClassVar[Kinematics] = "unicycle"
    uses_world_state: ClassVar[bool] = False

    def spec(self) -> PolicySpec:
        """What this policy reads and returns (see :class:`PolicySpec`).

        The default describes a policy that reads only the world state: ``kinematics``,
        ``uses_world_state`` and ``name`` of the class, no observations, unbounded commands. A
        policy that reads observations must override it and list them.
        """
        return PolicySpec(kinematics=self.kinematics, reads_world=self.uses_world_state, variant=self.name)

    def reset(self, env_mask: NDArray[np.bool_]) -> None:
        """Forget internal state (recurrent memory) of the environments in ``env_mask`` (E,)."""

    @abstractmethod
    def act(self, observation: Mapping[str, NDArray[np.float32]], world: WorldState) -> NDArray[np.float64]:
        """Return one command per robot slot: (E, R, 2) float64, in the units of ``kinematics``.

        ``observation[key]`` has shape ``(E, R, *shape)`` for every key of ``spec().observations``
        (and may hold others). Commands for padding or parked robots are ignored.
        """

    def act_per_agent(self, observation: Mapping[str, NDArray[np.float32]]) -> NDArray[np.float64]:
        """Deterministic commands for a batch of single-robot observations, without a world.

        ``observation[key]`` has shape ``(B, *shape)`` for every key of ``spec().observations``;
        returns (B, 2) float64 in the units of ``kinematics``. Open-loop validation on recordings
        calls it, so a policy that reads no world state (``spec().reads_world`` False) must
        implement it; :func:`per_robot` then gives :meth:`act` in one line.
        """
        raise PluginError(
            f"policy {self.name!r} ({type(self).__qualname__}) reads no world state but does not implement "
            "act_per_agent(observation) -> (B, 2) commands",
            plugin=self.name,
        )

    def details(self, observation: Mapping[str, NDArray[np.float32]]) -> dict[str, NDArray[np.float64]]:
        """What the policy makes of a batch of single-robot observations, for recordings (optional).

        ``observation`` as in :meth:`act_per_agent`. Keys (all (B, ...) float64):
        ``probabilities`` (B, K) over ``spec().actions.choices``, ``mean``/``std`` (B, 2) of a
        continuous action, ``value`` (B,); others (B,) are plotted as ``policy/<name>``.
        """
        return {}


def per_robot(
    act_per_agent: Callable[[Mapping[str, NDArray[np.float32]]], NDArray[np.float64]],
    observation: Mapping[str, NDArray[np.float32]],
    columns: int = 2,
) -> NDArray[np.float64]:
    """:meth:`Policy.act` from :meth:`Policy.act_per_agent`: (E, R, *shape) -> (E*R, *shape) ->
    (E, R, ``columns``); 2 for (v, w) or (vx, vy) commands, 28 for per-action scores."""
    first = next(iter(observation.values()))
    e, r = first.shape[:2]
    flat = {k: np.asarray(v).reshape(e * r, *v.shape[2:]) for k, v in observation.items()}
    return np.asarray(act_per_agent(flat), dtype=np.float64).reshape(e, r, columns)


def check_policy_spec(policy: Policy) -> PolicySpec:
    """The policy's spec, checked; what evaluation, validation and recording call first.

    Raises:
        PluginError: ``spec()`` is not a :class:`PolicySpec`, names an unknown kinematics, reads
            neither observations nor the world state, gives a non-positive shape or a repeated key,
            or a malformed action set; the message names the policy.
    """
    who = f"policy {policy.name!r} ({type(policy).__qualname__})"
    spec = policy.spec()
    if not isinstance(spec, PolicySpec):
        raise PluginError(
            f"{who}: spec() returned {type(spec).__name__}, expected a pedsimkit.core.policy.PolicySpec",
            plugin=policy.name,
        )
    problem = _spec_problem(spec)
    if problem:
        raise PluginError(f"{who}: {problem}", plugin=policy.name)
    return spec


def _spec_problem(spec: PolicySpec) -> str:
    """What is wrong with ``spec`` in one phrase, or ``""``."""
    kinds = get_args(Kinematics)
    if spec.kinematics not in kinds:
        return f"spec().kinematics is {spec.kinematics!r}, expected one of {', '.join(kinds)}"
    if not spec.observations and not spec.reads_world:
        return (
            "spec() declares no observations and reads_world=False: list the observations act() reads "
            "(ObservationSpec(key, shape)) or set reads_world=True"
        )
    keys = spec.observation_keys
    if len(set(keys)) != len(keys):
        return f"spec() lists an observation twice: {list(keys)}"
    for o in spec.observations:
        if not o.shape or not all(isinstance(n, int) and n > 0 for n in o.shape):
            return f"spec() gives observation {o.key!r} the shape {o.shape!r}; expected positive integers"
    a = spec.actions
    if len(a.low) != 2 or len(a.high) != 2 or any(lo > hi for lo, hi in zip(a.low, a.high, strict=True)):
        return f"spec().actions has low {a.low} and high {a.high}; expected two components with low <= high"
    if any(len(c) != 2 for c in a.choices):
        return "spec().actions.choices must be (v, w) pairs"
    return ""
