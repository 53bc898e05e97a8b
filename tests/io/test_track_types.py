"""pedsim AgentStates and people_msgs People as track sources; odometry as the pose and velocity source."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Writer as Writer1

from pedsimkit.io import ImportOptions, SpencerBagWriter, import_bag
from pedsimkit.io._msgdefs import GENMSG_MD5, PEDSIM_AGENT_STATES, PEOPLE, builtin_typestore, genmsg_full_text

STORE = builtin_typestore(False)
T = STORE.types
T0 = 1_500_000_000 * 10**9


def _header(t_ns: int, frame: str = "odom") -> object:
    stamp = T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    return T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)


def _v3(x: float, y: float) -> object:
    return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0)


def _agent(t_ns: int, ident: int, kind: int, x: float, y: float, vx: float) -> object:
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    forces = T["pedsim_msgs/msg/AgentForce"](**{f: _v3(0, 0) for f in (
        "desired_force", "obstacle_force", "social_force", "group_coherence_force", "group_gaze_force",
        "group_repulsion_force", "random_force")})  # fmt: skip
    return T["pedsim_msgs/msg/AgentState"](
        header=_header(t_ns),
        id=ident,
        type=kind,
        social_state="individual_moving",
        pose=pose,
        twist=T["geometry_msgs/msg/Twist"](linear=_v3(vx, 0.0), angular=_v3(0.0, 0.0)),
        forces=forces,
    )


def test_pedsim_bag_as_rosbag_record_writes_it(tmp_path: Path) -> None:
    path = tmp_path / "pedsim.bag"
    with Writer1(path) as w:  # genmsg full text and the real md5 (which rosbags computes differently)
        conn = w.add_connection(
            "/pedsim_simulator/simulated_agents",
            PEDSIM_AGENT_STATES,
            msgdef=genmsg_full_text(PEDSIM_AGENT_STATES),
            md5sum=GENMSG_MD5[PEDSIM_AGENT_STATES],
        )
        for k in range(10):
            t = T0 + k * 10**8
            agents = [
                _agent(t, 1, 0, 1.0 + 0.1 * k, 0.5, 1.0),
                _agent(t, 2, 2, 0.0, 0.0, 0.0),
            ]  # 2: the robot
            msg = T[PEDSIM_AGENT_STATES](header=_header(t), agent_states=agents)
            w.write(conn, t, STORE.serialize_ros1(msg, PEDSIM_AGENT_STATES))
    result = import_bag([path], ImportOptions(rate_hz=0))
    d = result.dataset
    assert not any("hash" in w for w in result.warnings)  # the quoted-constant difference is expected
    assert d.meta["topics"]["track_type"] == PEDSIM_AGENT_STATES
    assert np.all(d.track_ids[:, 0] == 1) and d.track_ids.shape[1] == 1  # the robot agent is left out
    np.testing.assert_allclose(d.track_positions[:, 0, 0], 1.0 + 0.1 * np.arange(10))


def test_people_msgs_with_string_names_and_odometry(tmp_path: Path) -> None:
    path = tmp_path / "people.bag"
    with SpencerBagWriter(path) as w:
        for k in range(21):
            t = T0 + k * 10**8
            x = 0.05 * k  # the robot drives along x at 0.5 m/s, reported by odometry only
            w.odometry("/odom", t, "odom", "base_footprint", (x, 0.0, 0.0), 0.5, 0.0)
            people = [
                T["people_msgs/msg/Person"](
                    name=name,
                    position=T["geometry_msgs/msg/Point"](x=px, y=py, z=0.0),
                    velocity=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                    reliability=1.0,
                    tagnames=[],
                    tags=[],
                )
                for name, px, py in (("alice", 2.0, 1.0), ("17", 1.0, -1.0))
            ]
            w.write("/people", PEOPLE, t, T[PEOPLE](header=_header(t), people=people))
    d = import_bag([path], ImportOptions(rate_hz=0)).dataset
    assert d.meta["robot_pose_source"] == "odometry" and d.meta["robot_velocity_source"] == "odometry twist"
    np.testing.assert_allclose(d.robot_pose[:, 0], 0.05 * np.arange(21))
    np.testing.assert_allclose(d.robot_velocity, [[0.5, 0.0]] * 21)
    ids = d.track_ids[0]
    assert 17 in ids and len(set(ids)) == 2  # numeric names keep their number, others get a stable id
    assert np.all(d.track_ids == d.track_ids[0])


def test_odometry_in_another_frame_becomes_the_world(tmp_path: Path) -> None:
    path = tmp_path / "odom_combined.bag"
    with SpencerBagWriter(path) as w:
        for k in range(5):
            t = T0 + k * 10**8
            w.odometry("/robot/odom", t, "odom_combined", "base_footprint", (0.1 * k, 0.0, 0.0), 1.0, 0.0)
            w.tracked_persons(t, [1], [[1.0, 2.0]], [[0.0, 0.0]], frame_id="odom_combined")
    result = import_bag([path], ImportOptions(rate_hz=0))
    assert f"{path}: odometry is in 'odom_combined', not 'odom': using 'odom_combined' as the world frame" in (
        result.warnings
    )
    d = result.dataset
    assert d.meta["frames"]["world"] == "odom_combined" and d.meta["topics"]["odom"] == "/robot/odom"
    np.testing.assert_allclose(d.robot_pose[:, 0], 0.1 * np.arange(5))
    np.testing.assert_allclose(d.track_positions[:, 0], [[1.0, 2.0]] * 5)
