"""The shipped definitions: exact SPENCER texts, genmsg full text and md5 sums."""

from __future__ import annotations

from pathlib import Path

import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from pedsimkit.io._msgdefs import (
    DEFINITIONS,
    GENMSG_MD5,
    PEDSIM_AGENT_STATES,
    PEOPLE,
    TF_MESSAGE,
    TRACKED_PERSON,
    TRACKED_PERSONS,
    builtin_typestore,
    genmsg_full_text,
)


@pytest.mark.parametrize("name", ["TrackedPerson", "TrackedPersons"])
def test_spencer_texts_match_the_upstream_files(shared_data: Path, name: str) -> None:
    upstream = (shared_data / "spencer_tracking_msgs" / f"{name}.msg").read_text()
    assert DEFINITIONS[f"spencer_tracking_msgs/msg/{name}"] == upstream


@pytest.mark.parametrize("msgtype", [TRACKED_PERSONS, TRACKED_PERSON, PEOPLE, TF_MESSAGE])
def test_md5_of_the_builtin_store_is_the_real_one(msgtype: str) -> None:
    assert builtin_typestore(False).generate_msgdef(msgtype)[1] == GENMSG_MD5[msgtype]


def test_spencer_md5_from_the_upstream_files(shared_data: Path) -> None:
    store = get_typestore(Stores.ROS1_NOETIC)
    for name in ("TrackedPerson", "TrackedPersons"):
        text = (shared_data / "spencer_tracking_msgs" / f"{name}.msg").read_text()
        store.register(get_types_from_msg(text, f"spencer_tracking_msgs/msg/{name}"))
    assert store.generate_msgdef(TRACKED_PERSONS)[1] == "21c0b1a57c4933e68f39aa3802861828"


def test_genmsg_full_text_parses_back_with_the_same_md5() -> None:
    text = genmsg_full_text(TRACKED_PERSONS)
    sections = [line for line in text.splitlines() if line.startswith("MSG: ")]
    order = "std_msgs/Header spencer_tracking_msgs/TrackedPerson geometry_msgs/PoseWithCovariance " + (
        "geometry_msgs/Pose geometry_msgs/Point geometry_msgs/Quaternion geometry_msgs/TwistWithCovariance "
        "geometry_msgs/Twist geometry_msgs/Vector3"
    )
    assert sections == [f"MSG: {name}" for name in order.split()]  # genmsg's depth-first order
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(text, TRACKED_PERSONS))
    assert store.generate_msgdef(TRACKED_PERSONS)[1] == GENMSG_MD5[TRACKED_PERSONS]


def test_pedsim_quoted_string_constants_hash_differently_in_rosbags() -> None:
    # genmsg keeps the quotes of string constants in the md5 text, rosbags strips them: a real
    # pedsim bag (aa81ea94...) fails rosbags' AnyReader hash check, which pedsimkit tolerates.
    ours = builtin_typestore(False).generate_msgdef(PEDSIM_AGENT_STATES)[1]
    assert ours == "eead969240d40fbfdaccf59fea3988a3" != GENMSG_MD5[PEDSIM_AGENT_STATES]
