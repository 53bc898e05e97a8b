"""Which topics of a recording feed the importer: found by message type, overridable by name."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

from pedsimkit.errors import DataError, did_you_mean
from pedsimkit.io._bagreader import Bag
from pedsimkit.io._bagwriter import SPENCER_TRACKS_TOPIC
from pedsimkit.io._extract import CMD_TYPES, LASER_TYPE, ODOM_TYPE, TF_TYPE, TRACK_TYPES

__all__ = ["TopicSelection", "select_topics"]

_OTHER_ECHO = re.compile(r"/echo[1-9]$")  # SPENCER's SICK scanners: echo0 is the first return
_PREFERRED_ODOM = ("/spencer/sensors/odom", "/odom")


@dataclass(frozen=True)
class TopicSelection:
    """The topics an import reads, each with its message type.

    Attributes:
        tracks: (topic, msgtype) of the tracks, or None (laser-only recording).
        lasers: LaserScan topics.
        odom: nav_msgs/Odometry topic or None.
        cmd_vel: geometry_msgs/Twist or TwistStamped topic or None.
        tf: every tf2_msgs/TFMessage topic, with whether it holds static transforms.
    """

    tracks: tuple[str, str] | None
    lasers: tuple[str, ...]
    odom: str | None
    cmd_vel: tuple[str, str] | None
    tf: tuple[tuple[str, bool], ...]

    @property
    def topics(self) -> list[str]:
        """Every selected topic name."""
        names = [t for t, _ in self.tf] + list(self.lasers)
        names += [x[0] for x in (self.tracks, self.cmd_vel) if x is not None]
        return names + ([self.odom] if self.odom else [])


def _type_of(bag: Bag, topic: str) -> str:
    return bag.topics[topic].msgtype


def _explicit(bag: Bag, topic: str, flag: str, types: Sequence[str]) -> str:
    """Check a topic named on the command line: it exists and has one of ``types``."""
    topics = bag.topics
    if topic not in topics:
        raise DataError(
            f"{bag.label}: {flag}: no topic {topic!r}{did_you_mean(topic, topics)}; "
            f"the bag has: {bag.describe_topics()}"
        )
    if topics[topic].msgtype not in types:
        raise DataError(f"{bag.label}: {flag}: {topic} is {topics[topic].msgtype}, expected {' or '.join(types)}")
    bag.require_decodable(topic)
    return topic


def _pick_tracks(bag: Bag, warnings: list[str]) -> tuple[str, str] | None:
    topics = bag.topics
    if SPENCER_TRACKS_TOPIC in topics and topics[SPENCER_TRACKS_TOPIC].msgtype in TRACK_TYPES:
        return SPENCER_TRACKS_TOPIC, topics[SPENCER_TRACKS_TOPIC].msgtype
    candidates = [t for t in topics.values() if t.msgtype in TRACK_TYPES and t.count > 0]
    if not candidates:
        return None
    # SPENCER layout first, then pedsim, then people_msgs; among equals the shortest name.
    candidates.sort(key=lambda t: (TRACK_TYPES.index(t.msgtype), len(t.name), t.name))
    chosen = candidates[0]
    if len(candidates) > 1:
        others = ", ".join(t.name for t in candidates[1:])
        warnings.append(
            f"{bag.label}: several track topics; using {chosen.name} (others: {others}; pick one with --tracks-topic)"
        )
    return chosen.name, chosen.msgtype


def _pick_single(bag: Bag, types: Sequence[str], preferred: Sequence[str], pattern: str) -> str | None:
    topics = [t for t in bag.topics.values() if t.msgtype in types and t.count > 0]
    for name in preferred:
        if any(t.name == name for t in topics):
            return name
    matching = [t.name for t in topics if re.search(pattern, t.name)]
    return matching[0] if len(matching) == 1 else None


def _tf_topics(bag: Bag) -> tuple[tuple[str, bool], ...]:
    """Every TFMessage topic with whether it is static (named ``*tf_static`` or recorded latched)."""
    latched = {c.topic for c in bag.connections if getattr(c.ext, "latching", None)}
    return tuple(
        (t.name, t.name.endswith("tf_static") or t.name in latched) for t in bag.topics.values() if t.msgtype == TF_TYPE
    )


def select_topics(
    bag: Bag,
    warnings: list[str],
    tracks_topic: str | None = None,
    laser_topics: Sequence[str] = (),
    odom_topic: str | None = None,
    cmd_vel_topic: str | None = None,
    use_laser: bool = True,
) -> TopicSelection:
    """Find the topics to import (named ones are checked, the others found by type).

    Raises:
        DataError: a named topic is missing or of the wrong type, or the bag has neither tracks nor
            laser scans (the message lists the topics it has, with their types and counts).
    """
    topics = bag.topics
    if tracks_topic:
        tracks: tuple[str, str] | None = (
            t := _explicit(bag, tracks_topic, "--tracks-topic", TRACK_TYPES),
            _type_of(bag, t),
        )
    else:
        tracks = _pick_tracks(bag, warnings)
    if laser_topics:
        lasers = tuple(_explicit(bag, t, "--laser-topic", (LASER_TYPE,)) for t in laser_topics)
    elif use_laser:
        lasers = tuple(
            t.name
            for t in topics.values()
            if t.msgtype == LASER_TYPE and t.count > 0 and not _OTHER_ECHO.search(t.name)
        )
    else:
        lasers = ()
    odom = (
        _explicit(bag, odom_topic, "--odom-topic", (ODOM_TYPE,))
        if odom_topic
        else _pick_single(bag, (ODOM_TYPE,), _PREFERRED_ODOM, r"odom")
    )
    if cmd_vel_topic:
        cmd: tuple[str, str] | None = (
            c := _explicit(bag, cmd_vel_topic, "--cmd-vel-topic", CMD_TYPES),
            _type_of(bag, c),
        )
    else:
        name = _pick_single(bag, CMD_TYPES, ("/cmd_vel",), r"cmd_vel")
        cmd = (name, _type_of(bag, name)) if name else None
    tf = _tf_topics(bag)
    if tracks is None and not lasers:
        raise DataError(
            f"{bag.label}: no track topic ({', '.join(TRACK_TYPES)}) and no {LASER_TYPE} topic; "
            f"the bag has: {bag.describe_topics()}"
        )
    selection = TopicSelection(tracks, lasers, odom, cmd, tf)
    for name in selection.topics:
        bag.require_decodable(name)
    return selection
