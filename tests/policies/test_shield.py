"""The sensor-map shield: which actions it vetoes, and what it does to the shipped policy."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pedsimkit.envs.actions import DISCRETE_ACTIONS
from pedsimkit.errors import ConfigError
from pedsimkit.policies.lookahead import unicycle_arcs
from pedsimkit.policies.shield import SensorMapShield
from pedsimkit.sensors.maps import MapGeometry, rasterize_pedestrian_map, rasterize_sensor_map

DATA = Path(__file__).resolve().parents[2] / "pedsimkit" / "data"
RADIUS = 0.17


def _map_with(points: list[tuple[float, float]]) -> np.ndarray:
    """(1, 1, 48, 48) sensor map with the robot's footprint and these robot-frame points marked."""
    pts = np.array([points if points else [(0.0, 0.0)]], dtype=np.float64)
    return rasterize_sensor_map(pts, np.array([[bool(points)] * len(pts[0])]), MapGeometry(), RADIUS)


def test_a_wall_ahead_vetoes_driving_into_it_and_nothing_else():
    shield = SensorMapShield(MapGeometry(), horizon=0.5, radius=RADIUS, margin=0.05)
    wall = [(0.5, y) for y in np.linspace(-1.0, 1.0, 41)]  # 0.5 m ahead, across the robot's path
    vetoed = shield.vetoed(_map_with(wall))[0]
    speed, turn = DISCRETE_ACTIONS[:, 0], DISCRETE_ACTIONS[:, 1]
    # In 0.5 s at v the disc's front (radius + margin) reaches 0.5 v + 0.22 m ahead; the wall's cells
    # nearest the robot have their centres at 0.4375 m (0.125 m cells).
    assert vetoed[(turn == 0) & (speed == 0.6)].all()  # front at 0.52 m
    assert not vetoed[speed <= 0.2].any()  # front at 0.32 m at most; turning in place never comes nearer
    assert vetoed.sum() == np.count_nonzero(vetoed[speed >= 0.4])
    assert not shield.vetoed(_map_with([]))[0].any()  # the footprint alone is not an obstacle
    # Something already inside the margin, behind the robot: moving forward goes away from it.
    assert not shield.vetoed(_map_with([(-0.3, 0.0)]))[0].any()


def test_it_keeps_the_most_probable_clear_action():
    shield = SensorMapShield(MapGeometry(), horizon=0.5, radius=RADIUS, margin=0.05)
    maps = np.concatenate([_map_with([(0.5, y) for y in np.linspace(-1.0, 1.0, 41)]), _map_with([])])
    probabilities = np.full((2, 28), 0.01)
    fastest_straight = int(np.flatnonzero(DISCRETE_ACTIONS[:, 1] == 0)[-1])
    probabilities[:, fastest_straight] = 0.5
    probabilities[:, 3] = 0.2  # action 3: v = 0, w = 0 (stop)
    assert DISCRETE_ACTIONS[3].tolist() == [0.0, 0.0]
    assert shield.choose(probabilities, maps).tolist() == [3, fastest_straight]
    # Where every action is vetoed the policy's own choice stands (here: a ring of obstacles inside the margin).
    everywhere = SensorMapShield(MapGeometry(), horizon=0.5, radius=RADIUS, margin=2.0, actions=DISCRETE_ACTIONS[4:5])
    assert everywhere.choose(np.array([[1.0]]), _map_with([(0.5, 0.0)])).tolist() == [0]
    with pytest.raises(ValueError, match="shield: sensor maps of 100 cells"):
        shield.vetoed(np.zeros((1, 1, 10, 10), dtype=np.float32))


def _ped_map_with(position: tuple[float, float], velocity: tuple[float, float]) -> np.ndarray:
    """(1, 3, 48, 48) pedestrian map of one pedestrian (robot frame, m and m/s; scale 0.5 m/s)."""
    return rasterize_pedestrian_map(np.array([[position]]), np.array([[velocity]]), np.array([[True]]), MapGeometry())


def test_movers_are_checked_where_they_will_be():
    shield = SensorMapShield(MapGeometry(), horizon=1.0, radius=RADIUS, margin=0.05, velocity_scale=0.5)
    straight_fast = (DISCRETE_ACTIONS[:, 1] == 0) & (DISCRETE_ACTIONS[:, 0] == 0.6)
    empty = _map_with([])
    # A pedestrian 0.5 m to the left and 0.6 m ahead, crossing to the right at 0.5 m/s: in 1 s it
    # is on the robot's line, where the robot driving straight at 0.6 m/s is too.
    crossing = _ped_map_with((0.6, 0.5), (0.0, -0.5))
    assert shield.vetoed(empty, crossing)[0, straight_fast].all()
    # The same pedestrian walking away to the left vetoes nothing.
    assert not shield.vetoed(empty, _ped_map_with((0.6, 0.5), (0.0, 0.5))).any()
    # Walking straight at the robot, it vetoes every action (nothing gets away in 1 s): the
    # movers' vetoes are dropped and the policy's own choice stands.
    head_on = _ped_map_with((0.9, 0.0), (-0.5, 0.0))
    assert shield.vetoed(empty, head_on).all()
    probabilities = np.linspace(0.0, 1.0, 28)[None, :]
    assert shield.choose(probabilities, empty, head_on).tolist() == [27]


def test_the_movers_check_matches_every_cell_checked_at_every_sample():
    """The check skips movers too far to close in the horizon; the vetoes are those of checking
    every mover cell against every arc sample."""
    geometry = MapGeometry()
    shield = SensorMapShield(geometry, horizon=1.0, radius=RADIUS, margin=0.05, velocity_scale=0.5)
    rng = np.random.default_rng(3)
    positions = rng.uniform(-1.5, 1.5, size=(40, 6, 2))
    velocities = rng.uniform(-0.5, 0.5, size=(40, 6, 2))
    peds = rasterize_pedestrian_map(positions, velocities, np.ones((40, 6), dtype=bool), geometry)
    empty = np.repeat(_map_with([]), 40, axis=0)
    times = np.linspace(0.0, 1.0, 21)
    arcs, _ = unicycle_arcs(np.zeros((1, 1, 2)), np.zeros((1, 1)), DISCRETE_ACTIONS, times)  # (1, 1, 28, 21, 2)
    centres = geometry.cell_centers().reshape(-1, 2)
    expected = np.zeros((40, 28), dtype=bool)
    for b in range(40):
        for cell in np.flatnonzero(peds[b, 0].reshape(-1) > 0.5):
            now = np.linalg.norm(centres[cell])
            if now <= RADIUS:  # the robot's own footprint
                continue
            future = centres[cell] + peds[b, 1:3].reshape(2, -1)[:, cell] * 0.5 * times[:, None]  # (21, 2)
            gap = np.linalg.norm(arcs[0, 0] - future[None], axis=-1).min(axis=1)  # (28,)
            expected[b] |= (gap <= RADIUS + 0.05) & (gap < now - 1e-6)
    assert expected.any(axis=1).sum() >= 10  # enough states with a veto to compare
    np.testing.assert_array_equal(shield.vetoed(empty, peds), expected)


def test_the_shipped_policy_with_the_shield_hits_no_obstacle():
    """PPO-PSD's first stage (L, trained without any shield) hits obstacles; with the shield it does not."""
    from pedsimkit.core.plugins import get_registry
    from pedsimkit.eval import EVAL_SCENARIOS, evaluate, summarize

    outcomes = {}
    for horizon in (0.0, 0.6):
        params = {"checkpoint": str(DATA / "ppo_psd_mixed_base.pt"), "shield_horizon": horizon}
        policy = get_registry().policy("ppo", params)
        summary = summarize(evaluate(policy, EVAL_SCENARIOS["random-orca"], episodes=40, seed=3, batch=20))
        outcomes[horizon] = {key: summary.mean(f"collision_{key}_rate") for key in ("obstacle", "robot", "pedestrian")}
    # On these 40 episodes: 0.075 obstacle, 0.05 robot and 0.175 pedestrian collisions without the
    # shield; 0, 0 and 0.075 with it (success 0.625 -> 0.775, time-outs 0.075 -> 0.15).
    assert outcomes[0.0]["obstacle"] > 0.05 and outcomes[0.0]["robot"] > 0.0
    assert outcomes[0.6]["obstacle"] == 0.0 and outcomes[0.6]["robot"] == 0.0
    assert outcomes[0.6]["pedestrian"] < outcomes[0.0]["pedestrian"]


def test_the_shielded_policy_as_a_teacher_scores_actions_by_its_remaining_probabilities():
    """``observed_action_costs``: -log of the policy's probabilities with the vetoed actions removed
    and the rest renormalised; its argmin is the action ``act`` takes (a teacher's hard label), and
    softmax(-costs) is the distribution a student learns with soft_label_temperature 1."""
    from pedsimkit.core.plugins import get_registry
    from pedsimkit.envs.batched import CrowdNavVecEnv
    from pedsimkit.envs.config import EnvConfig
    from pedsimkit.policies.pretrain import collect_demonstrations
    from pedsimkit.policies.shield import VETOED_COST

    teacher = get_registry().policy("ppo", {"checkpoint": str(DATA / "ppo_psd_mixed.pt"), "shield_horizon": 0.6})
    plain = get_registry().policy("ppo", {"checkpoint": str(DATA / "ppo_psd_mixed.pt")})
    env_config = EnvConfig.model_validate(teacher.loaded.config.env.model_dump())
    env_config.groups = env_config.groups[:1]  # random x ORCA: obstacles to veto
    env = CrowdNavVecEnv(env_config)
    observation = env.observe()
    slots = (env.config.num_envs, env.world.state.robots.count)
    seen = 0
    for _ in range(60):
        per_slot = {k: np.zeros((*slots, *v.shape[1:]), np.float32) for k, v in observation.items()}
        for k, v in observation.items():
            per_slot[k][env.agent_env, env.agent_robot] = v
        costs = teacher.observed_action_costs(per_slot)[env.agent_env, env.agent_robot]  # (A, 28)
        flat = dict(observation)
        vetoed = teacher.shield.effective_vetoes(flat["sensor_map"], flat["ped_map"])
        probabilities = np.where(vetoed, 0.0, plain.loaded.probabilities(flat))
        probabilities /= probabilities.sum(axis=1, keepdims=True)
        labels = np.exp(-costs)
        np.testing.assert_allclose(labels[~vetoed], probabilities[~vetoed], rtol=1e-6, atol=1e-12)
        assert (costs[vetoed] == VETOED_COST).all()
        np.testing.assert_array_equal(DISCRETE_ACTIONS[costs.argmin(axis=1)], teacher.act_per_agent(flat))
        seen += int(vetoed.any(axis=1).sum())
        observation, *_ = env.step(costs.argmin(axis=1))
    assert seen > 0  # some states had a veto to leave out
    # The pretraining records these costs as the demonstrations' soft labels.
    demos = collect_demonstrations(env, teacher, ["sensor_map", "ped_map", "goal"], 64, True, 0.99, 0.01)
    assert demos.action_costs is not None and demos.action_costs.shape == (len(demos.actions), 28)
    np.testing.assert_array_equal(demos.action_costs.argmin(axis=1), demos.actions)


def test_the_shield_refuses_policies_it_cannot_guard(cli):
    from pedsimkit.core.plugins import get_registry

    with pytest.raises(ConfigError, match="shield_horizon: the shield chooses among the 28 discrete actions"):
        get_registry().policy("ppo", {"checkpoint": str(DATA / "ppo_psc_mixed.pt"), "shield_horizon": 0.3})
    with pytest.raises(ConfigError, match="shield_horizon: the shield keeps the most probable safe action"):
        get_registry().policy(
            "ppo", {"checkpoint": str(DATA / "ppo_psd_mixed.pt"), "shield_horizon": 0.3, "stochastic": True}
        )
    shielded = f"ppo(checkpoint={DATA / 'ppo_psd_mixed.pt'}, shield_horizon=0.3)"
    assert cli("evaluate", shielded, "--episodes", "2", "--batch", "2").returncode == 0
    bad = cli("evaluate", f"ppo(checkpoint={DATA / 'ppo_psd_mixed.pt'}, shield_horizon=-1)", "--episodes", "1")
    assert bad.returncode == 2 and "shield_horizon: Input should be greater than or equal to 0" in bad.stderr
