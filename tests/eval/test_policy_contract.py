"""The policy contract: what evaluation reads is declared by ``Policy.spec()`` and checked before a run."""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import cast

import numpy as np
import pytest
from numpy.typing import NDArray

from pedsimkit.core.policy import ObservationSpec, Policy, PolicySpec, check_policy_spec, per_robot
from pedsimkit.core.state import WorldState
from pedsimkit.envs.batched import CrowdNavVecEnv
from pedsimkit.errors import PluginError
from pedsimkit.eval import evaluate, resolve_policy, resolve_scenario
from pedsimkit.eval.runner import EVAL_SCENARIOS, _env_config, check_env_matches

SHIPPED_POLICY = Path(__file__).resolve().parents[2] / "pedsimkit" / "data" / "ppo_psd_mixed.pt"
SCENARIO = EVAL_SCENARIOS["random-orca"]


class Undeclared(Policy):
    """Reads observations (uses_world_state False) but lists none: the contract is incomplete."""

    name = "undeclared"

    def act(self, observation: Mapping[str, NDArray[np.float32]], world: WorldState) -> NDArray[np.float64]:
        return np.zeros((*world.robots.present.shape, 2))


class GoalReader(Policy):
    """Drives forward at 0.2 m/s reading observation ``key`` of ``shape`` (to mismatch the env on purpose)."""

    name = "goal-reader"

    def __init__(self, key: str = "goal", shape: tuple[int, ...] = (3,)) -> None:
        super().__init__()
        self.key, self.shape = key, shape

    def spec(self) -> PolicySpec:
        return PolicySpec("unicycle", observations=(ObservationSpec(self.key, self.shape),))

    def act(self, observation: Mapping[str, NDArray[np.float32]], world: WorldState) -> NDArray[np.float64]:
        return per_robot(self.act_per_agent, {self.key: observation[self.key]})

    def act_per_agent(self, observation: Mapping[str, NDArray[np.float32]]) -> NDArray[np.float64]:
        return np.tile([0.2, 0.0], (len(observation[self.key]), 1))


class NotASpec(Undeclared):
    name = "not-a-spec"

    def spec(self) -> PolicySpec:
        return {"kinematics": "unicycle"}  # type: ignore[return-value]  # the mistake under test


def test_a_policy_without_the_fields_cannot_be_evaluated() -> None:
    expected = (
        "policy 'undeclared' (Undeclared): spec() declares no observations and reads_world=False: list the "
        "observations act() reads (ObservationSpec(key, shape)) or set reads_world=True"
    )
    with pytest.raises(PluginError, match=re.escape(expected)):
        evaluate(Undeclared(), SCENARIO, episodes=1, batch=1)
    not_a_spec = "spec() returned dict, expected a pedsimkit.core.policy.PolicySpec"
    with pytest.raises(PluginError, match=re.escape(not_a_spec)):
        evaluate(NotASpec(), SCENARIO, episodes=1, batch=1)


def test_an_observation_the_environment_does_not_produce_is_refused_before_the_first_step() -> None:
    with pytest.raises(PluginError, match=re.escape("policy 'goal-reader' reads observation 'lidar', which the")):
        evaluate(GoalReader("lidar", (960,)), SCENARIO, episodes=1, batch=1)
    with pytest.raises(
        PluginError, match=re.escape("policy 'goal-reader' reads 'goal' of shape (4,), the environment gives (3,)")
    ):
        evaluate(GoalReader("goal", (4,)), SCENARIO, episodes=1, batch=1)


def test_a_declared_observation_policy_runs() -> None:
    records = evaluate(GoalReader(), SCENARIO, episodes=3, batch=2, max_steps=20)
    assert len(records) == 3 and all(r.path_length > 0 for r in records)


def test_the_default_act_per_agent_names_the_policy() -> None:
    class NoBatch(GoalReader):
        name = "no-batch"

        def act_per_agent(self, observation: Mapping[str, NDArray[np.float32]]) -> NDArray[np.float64]:
            return Policy.act_per_agent(self, observation)

    with pytest.raises(PluginError, match=re.escape("policy 'no-batch' (")):
        NoBatch().act_per_agent({"goal": np.zeros((2, 3), np.float32)})


@pytest.mark.parametrize("name", ["orca", "orca-unicycle", "lookahead-unicycle", "straight", str(SHIPPED_POLICY)])
def test_every_built_in_policys_spec_matches_the_env_it_runs_in(name: str) -> None:
    policy = resolve_policy(name)
    spec = check_policy_spec(policy)
    env = CrowdNavVecEnv(_env_config(spec, SCENARIO, 2, 30, None), auto_reset=False)
    check_env_matches(policy, spec, env)
    assert env.world.config.kinematics == spec.kinematics
    produced = {k: s.shape for k, s in env.observation_specs.items()}
    assert {o.key: o.shape for o in spec.observations}.items() <= produced.items()
    if spec.reads_world:
        assert spec.observations == () and not env.sensors
    else:
        assert spec.source == str(SHIPPED_POLICY) and spec.variant == "psd" and spec.trained_env is not None
        assert spec.actions.discrete and len(spec.actions.choices) == 28
    # Its commands over a few steps lie within the declared bounds (and among the choices when discrete).
    observation = env.reset(seed=0)
    num_envs, robots = env.config.num_envs, env.world.state.robots.count
    low, high = np.asarray(spec.actions.low), np.asarray(spec.actions.high)
    for _ in range(5):
        per_env = {k: v.reshape(num_envs, robots, *v.shape[1:]) for k, v in observation.items()}
        commands = policy.act(per_env, env.world.state)
        assert commands.shape == (num_envs, robots, 2)
        live = commands[env.world.state.robots.present]
        assert np.all(live >= low - 1e-9) and np.all(live <= high + 1e-9), (live, low, high)
        if spec.actions.discrete:
            choices = np.asarray(spec.actions.choices)
            assert np.all(np.isclose(live[:, None, :], choices[None]).all(-1).any(-1))
        observation, *_ = env.step_commands(commands)


def test_the_shipped_policy_acts_the_same_per_agent_and_per_robot() -> None:
    policy = resolve_policy(str(SHIPPED_POLICY))
    spec = policy.spec()
    rng = np.random.default_rng(0)
    flat = {o.key: rng.random((6, *o.shape)).astype(np.float32) for o in spec.observations}
    per_env = {k: v.reshape(2, 3, *v.shape[1:]) for k, v in flat.items()}
    no_world = cast(WorldState, None)  # ppo reads no world state
    np.testing.assert_array_equal(policy.act_per_agent(flat), policy.act(per_env, no_world).reshape(6, 2))
    details = policy.details(flat)
    assert details["probabilities"].shape == (6, 28)
    np.testing.assert_allclose(details["probabilities"].sum(axis=1), 1.0, atol=1e-5)


def test_the_documented_example_policy_evaluates() -> None:
    """docs/policies.md's example, executed: it declares its observation, runs, and reaches goals."""
    text = (Path(__file__).resolve().parents[2] / "docs" / "policies.md").read_text()
    code = re.search(r"## A policy that reads observations\n\n```python\n(.*?)```", text, re.S)
    assert code is not None
    namespace: dict[str, object] = {}
    exec(compile(code.group(1), "docs/policies.md", "exec"), namespace)
    policy = cast(type[Policy], namespace["TowardGoal"])()
    spec = check_policy_spec(policy)
    assert spec.observation_keys == ("goal",)
    records = evaluate(policy, resolve_scenario("empty", None), episodes=4, batch=2, max_steps=300)
    assert [r.outcome for r in records] == ["success"] * 4, records
