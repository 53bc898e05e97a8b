"""Left-right mirroring of demonstrations (``pretrain.mirror``) and of PPO samples (``algorithm.mirror``):
the mirrored observation of a world is the observation of the mirrored world, and the mirrored
action is its (v, -w)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from pedsimkit.core import World
from pedsimkit.core.scene import PedestrianSpec, RobotSpec, Scene
from pedsimkit.envs.actions import DISCRETE_ACTIONS
from pedsimkit.errors import ConfigError
from pedsimkit.policies.config import load_train_config
from pedsimkit.policies.mirror import MIRRORED_ACTION, mirror_demonstrations
from pedsimkit.policies.rsl import RolloutMirror, mirror_rollout_batch
from pedsimkit.policies.trainer import train
from pedsimkit.sensors import PedestrianMap, SensorMap, TargetPose

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "configs" / "smoke.yaml"


def _world(sign: float) -> World:
    """A robot at the origin heading 0.2 * sign rad among obstacles and walking pedestrians; sign -1
    is the same world reflected across the x axis. No coordinate lies on a cell boundary."""
    polygon = np.array([[1.31, 0.47], [2.07, 0.47], [2.07, 1.43], [1.31, 1.43]])
    if sign < 0:  # reflected, and reversed to stay counter-clockwise
        polygon = (polygon * [1.0, -1.0])[::-1].copy()
    scene = Scene(polygons=[polygon], circles=[(-0.83, -1.61 * sign, 0.29)], name="mirror")
    scene.robots.append(RobotSpec((0.0, 0.0), (2.61, 1.17 * sign), heading=0.2 * sign, goal_heading=0.7 * sign))
    others = [((1.07, -0.93), (0.4, 0.3)), ((-1.46, 0.71), (-0.2, -0.5)), ((0.52, 2.2), (0.6, 0.1))]
    for position, _ in others:
        scene.pedestrians.append(PedestrianSpec((position[0], position[1] * sign), (5.0, 0.0), "static"))
    world = World([scene], seed=0)
    world.state.pedestrians.velocity[0, : len(others)] = [(v[0], v[1] * sign) for _, v in others]
    return world


def _observe(world: World) -> TensorDict:
    maps = {
        "sensor_map": SensorMap({"laser": {"pedestrians": "disc"}}),
        "ped_map": PedestrianMap(),
        "goal": TargetPose(),
    }
    return TensorDict(
        {k: torch.from_numpy(s.observe(world.state, world.context)[0].copy()) for k, s in maps.items()},
        batch_size=[1],
    )


def test_the_mirrored_observation_is_that_of_the_mirrored_world():
    seen, mirrored_world = _observe(_world(1.0)), _observe(_world(-1.0))
    assert seen["ped_map"][0, 0].sum() > 20 and seen["sensor_map"].sum() > 25  # something to mirror
    actions = mirror_demonstrations(seen, torch.tensor([7 * 2 + 5]), torch.tensor([True]))
    torch.testing.assert_close(seen["goal"], mirrored_world["goal"])
    torch.testing.assert_close(seen["ped_map"], mirrored_world["ped_map"], atol=1e-6, rtol=0)
    assert torch.equal(seen["sensor_map"], mirrored_world["sensor_map"])  # the 960 beams lie symmetrically
    v, w = DISCRETE_ACTIONS[7 * 2 + 5]
    np.testing.assert_allclose(DISCRETE_ACTIONS[actions.item()], [v, -w])


def test_mirroring_twice_restores_the_batch_and_only_marked_rows_change():
    generator = torch.Generator().manual_seed(0)
    batch = TensorDict(
        {
            "sensor_map": torch.rand(4, 1, 48, 48, generator=generator),
            "ped_map": torch.rand(4, 3, 48, 48, generator=generator),
            "goal": torch.rand(4, 3, generator=generator),
        },
        batch_size=[4],
    )
    original = batch.clone()
    rows = torch.tensor([True, False, True, False])
    indices = torch.arange(4) * 7 + torch.tensor([0, 1, 6, 3])
    once = mirror_demonstrations(batch, indices, rows)
    assert torch.equal(once, torch.tensor([6, 8, 14, 24]))
    for key, value in batch.items():
        assert torch.equal(value[~rows], original[key][~rows]) and not torch.equal(value[rows], original[key][rows])
    twice = mirror_demonstrations(batch, once, rows)
    assert torch.equal(twice, indices)
    for key, value in batch.items():
        assert torch.equal(value, original[key])
    commands = torch.tensor([[0.3, 0.5], [0.1, -0.2]])
    torch.testing.assert_close(
        mirror_demonstrations(batch[:2], commands, torch.tensor([False, True])), torch.tensor([[0.3, 0.5], [0.1, 0.2]])
    )


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            {"env.sensors": {"sensor-map": {}, "ped-map": {"map": {"center": [0.5, 0.4]}}, "goal": {}}},
            "ped-map.map must be centred",
        ),
        (
            {"env.sensors": {"sensor-map": {"laser": {"mount": [0.1, 0.0, 5.0]}}, "ped-map": {}, "goal": {}}},
            "laser.mount",
        ),
        ({"policy.critic": "privileged"}, "mirroring knows sensor_map, ped_map and goal"),
    ],
)
def test_a_world_that_mirroring_would_misread_is_refused(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_train_config(SMOKE, {"pretrain.mirror": True, "pretrain.expert": "straight", **overrides})


def test_cloning_with_mirrored_demonstrations_runs_and_fits(clone_rows):
    rows = clone_rows(
        {
            "pretrain.expert": "straight",
            "pretrain.transitions": 2000,
            "pretrain.epochs": 6,
            "pretrain.batch_size": 128,
            "pretrain.learning_rate": 3e-3,
            "pretrain.mirror": True,
            "pretrain.validation_transitions": 600,
            "pretrain.weight_decay": 1e-4,  # AdamW
        }
    )
    accuracy = [float(r["accuracy"]) for r in rows]
    assert len(rows) == 6 and accuracy[-1] > accuracy[0] + 0.1
    # The held-out demonstrations (other scenes, never learned from) are scored after every epoch.
    held_out = [float(r["val_accuracy"]) for r in rows]
    losses = [float(r["val_actor_loss"]) for r in rows]
    assert all(0.0 <= a <= 1.0 for a in held_out) and held_out[-1] > held_out[0]
    assert all(np.isfinite(losses)) and losses[-1] < losses[0]


def test_a_rollout_batch_is_followed_by_its_mirror():
    """algorithm.mirror's augmentation: the second half of the batch is the mirrored world's observation."""
    seen, mirrored_world = _observe(_world(1.0)), _observe(_world(-1.0))
    original = seen.clone()
    both, actions = mirror_rollout_batch(obs=seen, actions=torch.tensor([[19.0]]))
    assert both is not None and actions is not None and both.batch_size[0] == 2
    for key, value in original.items():
        assert torch.equal(both[key][:1], value) and torch.equal(seen[key], value)  # the input is left alone
    torch.testing.assert_close(both["ped_map"][1:], mirrored_world["ped_map"], atol=1e-6, rtol=0)
    assert torch.equal(both["sensor_map"][1:], mirrored_world["sensor_map"])
    torch.testing.assert_close(both["goal"][1:], mirrored_world["goal"])
    assert actions.tolist() == [[19.0], [7 * 2 + 1.0]]  # (0.4, 0.6) -> (0.4, -0.6), as rsl-rl stores indices
    none, commands = mirror_rollout_batch(actions=torch.tensor([[0.3, 0.5]]))
    assert none is None and commands is not None
    torch.testing.assert_close(commands, torch.tensor([[0.3, 0.5], [0.3, -0.5]]))


def _asymmetry(runner) -> float:
    """Mean total-variation distance between pi(.|s) and the mirror of pi(.|mirror(s)) over the
    runner's current observations, and the same figure as RolloutMirror logs it."""
    observations = runner.env.get_observations()
    both, _ = mirror_rollout_batch(obs=observations)
    actor = runner.alg.actor
    with torch.no_grad():
        actor(both, stochastic_output=True)
    probs = actor.distribution.probabilities
    half = observations.batch_size[0]
    measured = float(0.5 * (probs[:half] - probs[half:][:, MIRRORED_ACTION]).abs().sum(-1).mean())
    logged = float(RolloutMirror(runner.env).compute_loss(actor, None, half))
    assert logged == pytest.approx(measured)
    return measured


def test_ppo_with_mirrored_samples_learns_a_symmetric_policy(tmp_path):
    """The empty-room smoke task is symmetric. 8 updates without algorithm.mirror leave the policy
    lopsided (measured: total-variation asymmetry 0.24); with it, nearly symmetric (0.02)."""
    asymmetry = {}
    for mirror in (False, True):
        config = load_train_config(
            SMOKE,
            {"logging.progress_bar": False, "runner.iterations": 8, "algorithm.mirror": mirror},
        )
        runners: list = []
        train(config, tmp_path / f"mirror-{mirror}", on_update=lambda runner, _, kept=runners: kept.append(runner))
        assert isinstance(runners[-1].alg.symmetry, RolloutMirror) == mirror
        asymmetry[mirror] = _asymmetry(runners[-1])
    assert asymmetry[True] < 0.5 * asymmetry[False], asymmetry


def test_continuous_ppo_with_mirrored_samples_runs(tmp_path):
    config = load_train_config(
        SMOKE,
        {
            "logging.progress_bar": False,
            "runner.iterations": 2,
            "runner.transitions_per_update": 128,
            "algorithm.mirror": True,
            "policy.variant": "psc",
            "env.action": "continuous",
        },
    )
    result = train(config, tmp_path / "run")
    assert (tmp_path / "run" / "policy.pt").is_file() and result is not None


def test_mirrored_ppo_is_refused_where_mirroring_would_misread():
    with pytest.raises(ConfigError, match=re.escape("algorithm.mirror: the networks read")):
        load_train_config(SMOKE, {"algorithm.mirror": True, "policy.critic": "privileged"})
