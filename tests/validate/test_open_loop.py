"""Open-loop validation: rollouts, predicted collisions against recorded futures, agreement, policy checks."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from testsupport.tracks import line_track, make_dataset, straight_robot

from pedsimkit.core.scene import RobotSpec, Scene
from pedsimkit.core.world import World, WorldConfig
from pedsimkit.envs.actions import nearest_discrete_action
from pedsimkit.errors import ConfigError
from pedsimkit.eval._replay_open_loop import motion_summary, predicted_collisions
from pedsimkit.eval.validate import OpenLoopConfig, check_observations, open_loop, unicycle_rollout, validate
from pedsimkit.policies.ppo_plugin import PPOPolicy
from pedsimkit.policies.ppo_policy import load_policy

T = 40


def test_rollout_matches_the_worlds_unicycle_integration() -> None:
    commands = np.array([[0.5, 0.0], [0.4, 0.6], [0.2, -0.9], [0.0, 0.3]])
    pose = np.array([[1.0, 2.0, 0.3], [0.0, 0.0, -2.0], [5.0, -1.0, 3.0], [0.0, 0.0, 1.0]])
    scenes = [Scene(robots=[RobotSpec(tuple(p[:2]), (9.0, 9.0), heading=float(p[2]))]) for p in pose]
    world = World(scenes, WorldConfig(dt=0.1))
    times = 0.1 * np.arange(1, 16)
    predicted = unicycle_rollout(pose, commands, times)
    for j in range(len(times)):
        world.step(commands[:, None, :])
        np.testing.assert_allclose(world.state.robots.position[:, 0], predicted[:, j], atol=1e-9)


def _standing_ahead(heading: float) -> object:
    """A robot at the origin driving 0.5 m/s along ``heading``; a pedestrian standing 0.9 m ahead on +x."""
    robot = np.tile([0.0, 0.0, heading], (T, 1))  # the pose is held: each frame rolls out from the origin
    ped = np.tile([0.9, 0.0], (T, 1))
    return make_dataset(robot, {4: ped}, cmd_vel=np.tile([0.5, 0.0], (T, 1)))


def test_pedestrian_ahead_is_a_predicted_collision_and_none_when_driving_away() -> None:
    cfg = OpenLoopConfig(horizon=1.5)
    toward, away = _standing_ahead(0.0), _standing_ahead(np.pi)
    hit, gap = predicted_collisions(toward, toward.cmd_vel, cfg)
    assert hit.all()  # 0.9 m ahead, discs touch at 0.47 m: reached after 0.86 s < 1.5 s
    np.testing.assert_allclose(gap, 0.9 - 0.75 - 0.47)  # closest at the end of the horizon: 0.75 m driven
    hit, gap = predicted_collisions(away, away.cmd_vel, cfg)
    assert not hit.any()
    np.testing.assert_allclose(gap, 0.9 + 0.05 - 0.47)  # closest at the first rollout time, 0.1 s
    short = predicted_collisions(toward, toward.cmd_vel, OpenLoopConfig(horizon=0.5))[0]
    assert not short.any()  # 0.25 m driven in 0.5 s: still 0.18 m apart


def test_recorded_future_is_used_where_known_and_constant_velocity_elsewhere() -> None:
    # The robot stands at the origin; a pedestrian 2 m to the left walks across at 1 m/s (through
    # the robot at 2 s). Its recorded velocity is zeroed: only its recorded future shows it coming.
    robot = np.zeros((T, 3))
    crossing = line_track(T, (0.0, 2.0), (0.0, -1.0))
    standing = {"cmd_vel": np.zeros((T, 2))}
    d = make_dataset(robot, {1: crossing}, **standing)
    d.track_velocities[:] = 0.0
    cfg = OpenLoopConfig(horizon=2.0)
    hit, _ = predicted_collisions(d, d.cmd_vel, cfg)
    assert hit[0] and hit[10]  # its future reaches the robot within 2 s (at 1.53 s from frame 0)
    # Once the track stops being recorded after frame 0, the constant (zero) velocity says it stands.
    ended = make_dataset(robot, {1: line_track(T, (0.0, 2.0), (0.0, -1.0), last=0)}, **standing)
    ended.track_velocities[:] = 0.0
    assert not predicted_collisions(ended, ended.cmd_vel, cfg)[0][0]
    ended.track_velocities[0, 0] = [0.0, -1.0]  # with its velocity, constant velocity predicts the crossing
    assert predicted_collisions(ended, ended.cmd_vel, cfg)[0][0]


def test_motion_summary_agreement_metrics() -> None:
    reference = np.stack([np.linspace(0.0, 0.6, 50), np.linspace(-0.9, 0.9, 50)], axis=-1)
    same = motion_summary(reference, np.zeros(50, bool), np.ones(50), reference)
    assert same["mae_v"][0] == 0.0 and same["within_tolerance"][0] == 1.0 and same["same_discrete_action"][0] == 1.0
    assert same["corr_v"][0] == pytest.approx(1.0) and same["corr_w"][0] == pytest.approx(1.0)
    shifted = reference + np.array([0.15, 0.0])
    row = motion_summary(shifted, np.zeros(50, bool), np.ones(50), reference)
    assert row["mae_v"][0] == pytest.approx(0.15) and row["within_tolerance"][0] == 0.0
    assert row["corr_v"][0] == pytest.approx(1.0)  # a constant offset keeps the correlation
    assert math.isnan(motion_summary(np.zeros((50, 2)), np.zeros(50, bool), np.ones(50), reference)["corr_v"][0])
    assert nearest_discrete_action(np.array([[0.0, 0.0], [0.61, 0.95], [0.29, -0.31]])).tolist() == [3, 27, 9]


@pytest.fixture(scope="module")
def known(tmp_path_factory: pytest.TempPathFactory, psd_policy: Path) -> tuple[Path, np.ndarray]:
    """A recording whose cmd_vel is the policy's own command plus a known offset (NaN on the last 10 frames)."""
    robot = straight_robot(T, 0.4, heading=0.5)
    base = make_dataset(robot, {2: line_track(T, (3.0, 3.0), (-0.5, -0.5))})
    loaded = load_policy(psd_policy)
    obs = {g: getattr(base, g) for g in loaded.groups}
    commands = loaded.commands(loaded.actions(obs))
    offset = np.where(np.arange(T) % 2 == 0, 0.05, 0.3)
    cmd = np.stack([commands[:, 0] + offset, commands[:, 1]], axis=-1)
    cmd[-10:] = np.nan
    d = make_dataset(robot, {2: line_track(T, (3.0, 3.0), (-0.5, -0.5))}, cmd_vel=cmd)
    return d.save(tmp_path_factory.mktemp("known") / "known.npz"), commands


def test_known_commands_give_known_agreement(known, psd_policy: Path) -> None:
    path, commands = known
    result = validate(str(psd_policy), path, "open-loop")
    ol = result.open_loop
    assert ol is not None and result.replay is None
    np.testing.assert_allclose(ol.commands, commands)
    assert ol.from_cmd_vel.tolist() == [True] * (T - 10) + [False] * 10
    row = ol.rows["policy"]
    # Frames with cmd_vel: |dv| alternates 0.05 / 0.3; the last 10 compare with the measured velocity.
    measured = load_dataset_of(path).robot_velocity[-10:]
    dv = np.concatenate([np.where(np.arange(T - 10) % 2 == 0, 0.05, 0.3), np.abs(commands[-10:, 0] - measured[:, 0])])
    dw = np.concatenate([np.zeros(T - 10), np.abs(commands[-10:, 1] - measured[:, 1])])
    assert row["mae_v"][0] == pytest.approx(dv.mean())
    assert row["mae_w"][0] == pytest.approx(dw.mean())
    assert row["within_tolerance"][0] == pytest.approx(np.mean((dv <= 0.1) & (dw <= 0.15)))
    assert ol.actions is not None
    assert ol.distribution["policy_action_counts"] == np.bincount(ol.actions, minlength=28).tolist()
    assert sum(ol.distribution["recorded_v_counts"]) == T
    # The same rollout code rates both rows: the recorded row rolls out the recorded motion.
    np.testing.assert_array_equal(
        ol.collision["recorded"], predicted_collisions(load_dataset_of(path), ol.recorded, OpenLoopConfig())[0]
    )


def load_dataset_of(path: Path):
    from pedsimkit.io import load_dataset

    return load_dataset(path)


def test_observation_checks(tmp_path: Path, psd_policy: Path, sd_policy: Path) -> None:
    robot = straight_robot(T, 0.4)
    plain = make_dataset(robot, {})
    psd, sd = PPOPolicy({"checkpoint": str(psd_policy)}), PPOPolicy({"checkpoint": str(sd_policy)})
    assert check_observations(psd, plain, "d.npz") == [
        "the recording has no laser scans: its sensor maps hold only the robot footprint (no obstacles)"
    ]
    with pytest.raises(ConfigError, match=re.escape("d.npz: no frame has a laser scan and the policy")):
        check_observations(sd, plain, "d.npz")
    assert check_observations(sd, make_dataset(robot, {}, has_laser=True), "d.npz") == []
    with pytest.raises(ConfigError, match=re.escape("d.npz: sensor_map has shape (1, 32, 32) per frame")):
        check_observations(psd, make_dataset(robot, {}, map_size=32), "d.npz")
    coarse = make_dataset(robot, {})
    coarse.meta["map"]["resolution"] = 0.25
    with pytest.raises(
        ConfigError,
        match=re.escape(
            "the maps have resolution 0.25, the policy was trained on 0.125 (re-import with --map-resolution 0.125)"
        ),
    ):
        check_observations(psd, coarse, "d.npz")
    relative = make_dataset(robot, {}, meta={"options": {"relative_velocity": True}})
    with pytest.raises(ConfigError, match=re.escape("pedestrian velocities are relative, the policy reads absolute")):
        check_observations(psd, relative, "d.npz")
    scaled = make_dataset(robot, {}, meta={"velocity_scale": 1.1})
    with pytest.raises(ConfigError, match=re.escape("re-import with --velocity-scale 0.5")):
        check_observations(psd, scaled, "d.npz")


def test_world_state_policies_have_no_open_loop(tmp_path: Path) -> None:
    path = make_dataset(straight_robot(80, 0.5), {}).save(tmp_path / "d.npz")
    with pytest.raises(ConfigError, match=re.escape("policy 'straight' reads the world state, not observations")):
        validate("straight", path, "open-loop")
    result = validate("straight", path, "both")
    assert result.open_loop is None and result.replay is not None
    assert result.notes[0].startswith("open loop skipped: policy 'straight' reads the world state")


def test_open_loop_is_batched_the_same_at_any_chunk_size(known, psd_policy: Path) -> None:
    path, _ = known
    d = load_dataset_of(path)
    policy = PPOPolicy({"checkpoint": str(psd_policy)})
    a = open_loop(policy, d, OpenLoopConfig(batch=7))
    b = open_loop(policy, d, OpenLoopConfig(batch=512))
    np.testing.assert_array_equal(a.commands, b.commands)
    for row in ("policy", "recorded"):
        np.testing.assert_array_equal(a.collision[row], b.collision[row])
        np.testing.assert_allclose(a.min_distance[row], b.min_distance[row])
