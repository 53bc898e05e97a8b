"""Message definitions pedsimkit knows without ROS: SPENCER, pedsim and people_msgs, plus tf2_msgs.

Bags normally carry their own definitions and are decoded from those. These texts serve two
purposes: writing SPENCER-format bags exactly as ``rosbag record`` does (the genmsg "full text"
with the right md5), and decoding bags whose definitions are missing or empty (some recorders and
rosbridge write none).

The top-level SPENCER texts are the files of spencer-project/spencer_people_tracking
(``messages/spencer_tracking_msgs/msg``, BSD) character for character, comments included; the
dependency texts are those of ROS Noetic's std_msgs / geometry_msgs. The md5 of a ROS1 type depends
only on its fields and constants, never on comments or spacing.
"""

from __future__ import annotations

import functools
import re

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

__all__ = [
    "DEFINITIONS",
    "GENMSG_MD5",
    "PEDSIM_AGENT_STATES",
    "PEOPLE",
    "TF_MESSAGE",
    "TRACKED_PERSONS",
    "builtin_typestore",
    "genmsg_full_text",
]

TRACKED_PERSONS = "spencer_tracking_msgs/msg/TrackedPersons"
TRACKED_PERSON = "spencer_tracking_msgs/msg/TrackedPerson"
PEDSIM_AGENT_STATES = "pedsim_msgs/msg/AgentStates"
PEOPLE = "people_msgs/msg/People"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"

_TRACKED_PERSON = """# Message defining a tracked person
#

uint64      track_id        # unique identifier of the target, consistent over time
bool        is_occluded     # if the track is currently not observable in a physical way
bool        is_matched      # if the track is currently matched by a detection
uint64      detection_id    # id of the corresponding detection in the current cycle (undefined if occluded)
duration    age             # age of the track

# The following fields are extracted from the Kalman state x and its covariance C

geometry_msgs/PoseWithCovariance       pose   # pose of the track (z value and orientation might not be set, \
check if corresponding variance on diagonal is > 99999)

geometry_msgs/TwistWithCovariance   twist     # velocity of the track (z value and rotational velocities \
might not be set, check if corresponding variance on diagonal is > 99999)
"""

# The upstream file has a trailing space on the first line and no final newline.
_TRACKED_PERSONS = (
    "# Message with all currently tracked persons \n"
    "#\n"
    "\n"
    "Header              header      # Header containing timestamp etc. of this message\n"
    "TrackedPerson[]     tracks      # All persons that are currently being tracked"
)

_HEADER = """# Standard metadata for higher-level stamped data types.
# This is generally used to communicate timestamped data 
# in a particular coordinate frame.
# 
# sequence ID: consecutively increasing ID 
uint32 seq
#Two-integer timestamp that is expressed as:
# * stamp.sec: seconds (stamp_secs) since epoch (in Python the variable is called 'secs')
# * stamp.nsec: nanoseconds since stamp_secs (in Python the variable is called 'nsecs')
# time-handling sugar is provided by the client library
time stamp
#Frame this data is associated with
string frame_id
"""  # noqa: W291 - the trailing spaces are part of the upstream text

_COVARIANCE_COMMENT = """# Row-major representation of the 6x6 covariance matrix
# The orientation parameters use a fixed-axis representation.
# In order, the parameters are:
# (x, y, z, rotation about X axis, rotation about Y axis, rotation about Z axis)
float64[36] covariance
"""

_POSE_WITH_COVARIANCE = (
    "# This represents a pose in free space with uncertainty.\n\nPose pose\n\n" + _COVARIANCE_COMMENT
)
_TWIST_WITH_COVARIANCE = (
    "# This expresses velocity in free space with uncertainty.\n\nTwist twist\n\n" + _COVARIANCE_COMMENT
)
_POSE = (
    "# A representation of pose in free space, composed of position and orientation. \n"
    "Point position\nQuaternion orientation\n"
)
_POINT = "# This contains the position of a point in free space\nfloat64 x\nfloat64 y\nfloat64 z\n"
_QUATERNION = (
    "# This represents an orientation in free space in quaternion form.\n\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
)
_TWIST = (
    "# This expresses velocity in free space broken into its linear and angular parts.\n"
    "Vector3  linear\nVector3  angular\n"
)
_VECTOR3 = """# This represents a vector in free space. 
# It is only meant to represent a direction. Therefore, it does not
# make sense to apply a translation to it (e.g., when applying a 
# generic rigid transformation to a Vector3, tf2 will only apply the
# rotation). If you want your data to be translatable too, use the
# geometry_msgs/Point message instead.

float64 x
float64 y
float64 z
"""  # noqa: W291 - the trailing spaces are part of the upstream text

# pedsim_ros (srl-freiburg/pedsim_ros master). Older pedsim versions lack `forces`; bags of those
# versions carry their own definitions, which take precedence.
_AGENT_FORCE = """# Forces acting on an agent.

# Basic SFM forces.
geometry_msgs/Vector3 desired_force
geometry_msgs/Vector3 obstacle_force
geometry_msgs/Vector3 social_force

# Additional Group Forces
geometry_msgs/Vector3 group_coherence_force
geometry_msgs/Vector3 group_gaze_force
geometry_msgs/Vector3 group_repulsion_force

# Extra stabilization/custom forces.
geometry_msgs/Vector3 random_force

"""
_AGENT_STATE = """Header header
uint64 id
uint16 type
string social_state
geometry_msgs/Pose pose
geometry_msgs/Twist twist
pedsim_msgs/AgentForce forces

# Use sensors package to control observability

# Social State string constants
string      TYPE_STANDING = "standing"
string      TYPE_INDIVIDUAL_MOVING = "individual_moving"
string      TYPE_WAITING_IN_QUEUE = "waiting_in_queue"
string      TYPE_GROUP_MOVING = "group_moving"


# Agent types
# 0, 1 -> ordinary agents
# 2 -> Robot
# 3 -> standing/elderly agents
"""
_AGENT_STATES = "Header header\npedsim_msgs/AgentState[] agent_states\n"

# people_msgs (wg-perception/people).
_PERSON = """string              name
geometry_msgs/Point position
geometry_msgs/Point velocity
float64             reliability
string[]            tagnames
string[]            tags
"""
_PEOPLE = "std_msgs/Header header\npeople_msgs/Person[] people\n"

_TF = "geometry_msgs/TransformStamped[] transforms\n"

DEFINITIONS: dict[str, str] = {
    TRACKED_PERSONS: _TRACKED_PERSONS,
    TRACKED_PERSON: _TRACKED_PERSON,
    "pedsim_msgs/msg/AgentForce": _AGENT_FORCE,
    "pedsim_msgs/msg/AgentState": _AGENT_STATE,
    PEDSIM_AGENT_STATES: _AGENT_STATES,
    "people_msgs/msg/Person": _PERSON,
    PEOPLE: _PEOPLE,
    TF_MESSAGE: _TF,
}
"""The custom definitions pedsimkit ships: msgtype (``pkg/msg/Name``) -> .msg text."""

_DEPENDENCY_TEXTS: dict[str, str] = {
    **DEFINITIONS,
    "std_msgs/msg/Header": _HEADER,
    "geometry_msgs/msg/PoseWithCovariance": _POSE_WITH_COVARIANCE,
    "geometry_msgs/msg/TwistWithCovariance": _TWIST_WITH_COVARIANCE,
    "geometry_msgs/msg/Pose": _POSE,
    "geometry_msgs/msg/Point": _POINT,
    "geometry_msgs/msg/Quaternion": _QUATERNION,
    "geometry_msgs/msg/Twist": _TWIST,
    "geometry_msgs/msg/Vector3": _VECTOR3,
}

GENMSG_MD5: dict[str, str] = {
    TRACKED_PERSONS: "21c0b1a57c4933e68f39aa3802861828",
    TRACKED_PERSON: "28bdd0d6d6551c668e4fde8aecdf1885",
    # genmsg hashes string constants with their quotes; rosbags strips them, so for these two
    # types rosbags' generate_msgdef gives c5d702b6... / eead9692... instead.
    "pedsim_msgs/msg/AgentState": "b47b93bd58ccba0e6f058fd6a71a4915",
    PEDSIM_AGENT_STATES: "aa81ea94344df8d81e135b65d4d499b1",
    PEOPLE: "18722f4b8db20cc2369740732357847b",
    TF_MESSAGE: "94810edda583a504dfda3829e70d7eec",
}
"""md5 sums real ROS1 (genmsg) gives these types; tests check them against rosbags where they agree."""

_SEPARATOR = "=" * 80 + "\n"
_FIELD_TYPE = re.compile(r"^\s*([A-Za-z_][\w/]*)(?:\[\d*\])?\s+[A-Za-z_]\w*\s*(?:#.*)?$")
_BUILTIN = {
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64",
    "float32", "float64", "string", "time", "duration",
}  # fmt: skip


def _direct_dependencies(msgtype: str) -> list[str]:
    """Non-builtin field types of ``msgtype``'s text, in field order, as ``pkg/msg/Name``."""
    package = msgtype.split("/")[0]
    found: list[str] = []
    for line in _DEPENDENCY_TEXTS[msgtype].splitlines():
        match = _FIELD_TYPE.match(line)
        if not match or "=" in line.split("#")[0]:
            continue
        name = match.group(1)
        if name in _BUILTIN:
            continue
        if name == "Header":
            full = "std_msgs/msg/Header"
        elif "/" in name:
            pkg, short = name.split("/")[0], name.split("/")[-1]
            full = f"{pkg}/msg/{short}"
        else:
            full = f"{package}/msg/{name}"
        if full not in found:
            found.append(full)
    return found


def _all_dependencies(msgtype: str, seen: list[str]) -> list[str]:
    """Depth-first, first-seen order: genmsg's ``get_all_depends``."""
    for dep in _direct_dependencies(msgtype):
        if dep not in seen:
            seen.append(dep)
            _all_dependencies(dep, seen)
    return seen


def genmsg_full_text(msgtype: str) -> str:
    """The definition ``rosbag record`` stores for ``msgtype``: its text, then every dependency.

    Each dependency, depth first, follows a line of 80 ``=`` and ``MSG: pkg/Name``; the last newline
    is dropped, as genmsg's ``compute_full_text`` does.

    Raises:
        KeyError: ``msgtype`` (or one of its dependencies) is not among the shipped texts.
    """
    parts = [_DEPENDENCY_TEXTS[msgtype], "\n"]
    for dep in _all_dependencies(msgtype, []):
        pkg, _, name = dep.split("/")
        parts += [_SEPARATOR, f"MSG: {pkg}/{name}\n", _DEPENDENCY_TEXTS[dep], "\n"]
    return "".join(parts)[:-1]


@functools.lru_cache(maxsize=2)
def builtin_typestore(ros2: bool) -> Typestore:
    """A typestore with the standard ROS types plus the shipped custom ones (read-only by convention).

    Args:
        ros2: ROS 2 Humble types (Header without ``seq``) instead of ROS 1 Noetic.
    """
    store = get_typestore(Stores.ROS2_HUMBLE if ros2 else Stores.ROS1_NOETIC)
    for msgtype, text in DEFINITIONS.items():
        if msgtype not in store.fielddefs:
            store.register(get_types_from_msg(text, msgtype))
    return store
